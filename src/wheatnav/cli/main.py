"""Entry point of the ``wheatnav`` command.

Each command lives in its own module ``wheatnav.cli.<name>`` with a
``register(subparsers)`` function that adds its parser and sets ``func``;
``func(args)`` returns the exit status.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from wheatnav import __version__

# FFmpeg (behind cv2.VideoCapture) reads its log level once, when the first capture opens:
# set it before any command runs, so a corrupt video gives our one line, not FFmpeg's too.
# AV_LOG_QUIET = -8; a user's own setting wins.
os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")

COMMANDS = ("demo", "simulate", "matrix", "run", "render", "segment", "evaluate", "bench", "gps", "field", "motor",
            "imu")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wheatnav",
        description="Vision-based navigation for small wheat-harvesting robots.",
    )
    parser.add_argument("--version", action="version", version=f"wheatnav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            module = importlib.import_module(f"wheatnav.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"wheatnav.cli.{name}":
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except KeyboardInterrupt:
        print("wheatnav: interrupted", file=sys.stderr)
        return 130
    except (ValueError, OSError) as exc:
        # A user's mistake (bad file, bad value, unreachable device) gets one line.
        if os.environ.get("WHEATNAV_DEBUG"):
            raise
        print(f"wheatnav {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return 2


def _one_line(exc: Exception) -> str:
    """The error as one line that starts with the input it names."""
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        # "[Errno 2] No such file or directory: 'x'" -> "x: No such file or directory"
        return f"{exc.filename}: {exc.strerror}"
    return " ".join(str(exc).split())


if __name__ == "__main__":
    sys.exit(main())
