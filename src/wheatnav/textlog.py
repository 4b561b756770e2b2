"""Helpers shared by the line-oriented log readers (`wheatnav.gps` NMEA, `wheatnav.imu` sensor lines)."""

from __future__ import annotations

import urllib.parse
from typing import BinaryIO


def next_eol(buf: bytearray, start: int) -> int:
    """Index of the next line end in ``buf`` at or after ``start``, or -1.

    LF, CR LF or a bare CR (some receivers and streaming apps) all end a line; CR LF gives an
    empty line after the CR, which readers skip.
    """
    a = buf.find(b"\n", start)
    b = buf.find(b"\r", start)
    if a < 0:
        return b
    if b < 0:
        return a
    return min(a, b)


def open_log(path, what: str) -> BinaryIO:
    """Open a log file for binary reading; a missing file or a folder is one line naming it.

    Parameters
    ----------
    path : str or os.PathLike
    what : str
        What the file should be, for the error ("a log file", "a sensor log").
    """
    try:
        return open(path, "rb")  # noqa: SIM115 - the caller closes it
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise IsADirectoryError(f"{path}: is a directory, not {what}") from None


def host_port(spec: str, default_port: int | None = None, example_port: int = 10110) -> tuple[str, int]:
    """``(host, port)`` of a ``scheme://HOST:PORT`` spec (host "" for ``scheme://:PORT``, listen).

    Raises
    ------
    ValueError
        One line naming the spec: a port that is not a number in 0-65535, or no port and no
        ``default_port`` (the message shows ``example_port``).
    """
    parsed = urllib.parse.urlsplit(spec)
    try:
        port = parsed.port
    except ValueError:
        raise ValueError(f"{spec}: port is not a number in 0-65535") from None
    if port is None:
        if default_port is None:
            raise ValueError(f"{spec}: needs a port, e.g. {parsed.scheme}://{parsed.hostname or ''}:{example_port}")
        port = default_port
    return parsed.hostname or "", port
