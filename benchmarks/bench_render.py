"""Renderer benchmark; same as ``wheatnav bench render`` (run: python benchmarks/bench_render.py)."""

import argparse
import sys

from wheatnav.sim import bench

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=bench.__doc__.splitlines()[0])
    bench.add_arguments(parser)
    sys.exit(bench.run(parser.parse_args()))
