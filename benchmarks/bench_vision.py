"""Vision pipeline speed benchmark: same as ``wheatnav bench vision`` (run: python benchmarks/bench_vision.py [--json])."""

import argparse
import sys

from wheatnav.vision import bench


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="bench_vision", description=bench.__doc__.splitlines()[0])
    bench.add_arguments(parser)
    return bench.run(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
