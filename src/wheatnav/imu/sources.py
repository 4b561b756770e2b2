"""`YawRateSource` implementations for a real phone: a GnssLogger log file and a live TCP stream.

`open_yaw_source(spec)` understands:

=====================  ==================================================================
``path/to/log.txt``    a GnssLogger log (``Gyro``/``Accel``... lines): replayed
``tcp://HOST:PORT``    connect to a phone app that serves GnssLogger-format sensor lines
``tcp://:PORT``        listen; the phone app connects and sends the lines
=====================  ==================================================================

What ``read()`` returns: ``YawRate(t_s, yaw_rate_dps)`` where ``t_s`` is the newest gyro
sample's time on the caller's clock and ``yaw_rate_dps`` the time-weighted mean rate (about
the vertical, CCW positive) over the interval since the previous returned sample. So
``heading += yaw_rate_dps * (t_s - t_prev)`` integrates every gyro sample, however rarely the
navigator reads. A gap of over 0.5 s between samples (a lost link) is not bridged: the mean
covers the intervals that have samples, and the gap shows as a jump in ``t_s``. ``None`` when nothing new has arrived (or the link is down: see ``link``).

`ZeroRateSource` wraps any of them with the standstill bias estimator.
"""

from __future__ import annotations

import enum
import errno
import math
import os
import select
import socket
import time
import urllib.parse
from collections.abc import Callable
from pathlib import Path

from wheatnav.imu.bias import BiasParams, ZeroRateBias
from wheatnav.imu.gnsslogger import SensorLogReader, SensorLogStats
from wheatnav.imu.yaw import YawParams, YawRateEstimator
from wheatnav.interfaces import YawRate
from wheatnav.textlog import host_port, open_log

CHUNK = 65536


class _Mean:
    """Trapezoidal mean of yaw-rate samples between two returned samples.

    Intervals longer than ``max_gap_s`` (a lost link, a stalled phone) are not bridged: the
    mean covers only the intervals that have samples at both ends.
    """

    def __init__(self, max_gap_s: float = 0.5) -> None:
        self.max_gap_s = max_gap_s
        self._last: YawRate | None = None  # newest sample seen (None after a break)
        self._newest: YawRate | None = None
        self._area = 0.0  # deg over the covered intervals since the last take
        self._covered = 0.0  # s
        self._fresh = False
        self.gaps = 0

    def add(self, s: YawRate) -> None:
        last = self._last
        if self._newest is not None and s.t_s <= self._newest.t_s:
            return  # duplicate or out of order: no interval to integrate
        if last is not None:
            dt = s.t_s - last.t_s
            if dt <= self.max_gap_s:
                self._area += 0.5 * (s.yaw_rate_dps + last.yaw_rate_dps) * dt
                self._covered += dt
            else:
                self.gaps += 1
        self._last = self._newest = s
        self._fresh = True

    def brk(self) -> None:
        """The stream broke (reconnection): do not integrate from the last sample."""
        self._last = None

    def take(self) -> YawRate | None:
        if not self._fresh or self._newest is None:
            return None
        self._fresh = False
        newest = self._newest
        out = newest if self._covered <= 0 else YawRate(newest.t_s, self._area / self._covered)
        self._area = self._covered = 0.0
        return out


class _Pipeline:
    """Bytes -> records -> yaw-rate samples on the phone's clock."""

    def __init__(self, params: YawParams | None):
        self.reader = SensorLogReader()
        self.estimator = YawRateEstimator(params)

    def feed(self, data: bytes) -> list[YawRate]:
        return self._run(self.reader.feed(data))

    def finish(self) -> list[YawRate]:
        return self._run(self.reader.finish())

    def _run(self, records) -> list[YawRate]:
        out = []
        for r in records:
            s = self.estimator.update(r)
            if s is not None:
                out.append(s)
        return out


class LogYawRateSource:
    """Replays a GnssLogger log file as a `YawRateSource`.

    Parameters
    ----------
    path : str or Path
        The log.
    realtime : bool
        False (default): every ``read()`` returns the next gyro sample, ``t_s`` = the log's
        time since its first gyro sample (+ ``t0_s``). True: replay at the log's own timing on
        ``clock``: ``read()`` returns the mean of the samples whose log time has come since the
        previous read (None when none has), ``t_s`` on ``clock``'s scale.
    clock : callable
        Seconds, monotonic (``time.monotonic``; `wheatnav run` passes its own run clock).
    t0_s : float
        Offset added to the log's times in non-realtime mode.
    params : YawParams, optional

    Raises
    ------
    OSError
        The file cannot be opened (one line naming it).
    """

    def __init__(self, path, *, realtime: bool = False, clock: Callable[[], float] = time.monotonic,
                 t0_s: float = 0.0, params: YawParams | None = None):
        self.name = str(path)
        self._fh = open_log(path, "a sensor log")
        self.realtime = realtime
        self.clock = clock
        self.t0_s = float(t0_s)
        self._pipe = _Pipeline(params)
        self._queue: list[YawRate] = []
        self._qi = 0
        self._eof = False
        self._log_t0: float | None = None  # first gyro sample's log time
        self._clock_t0: float | None = None  # clock at the first realtime read
        self._mean = _Mean()

    @property
    def stats(self) -> SensorLogStats:
        return self._pipe.reader.stats

    @property
    def estimator(self) -> YawRateEstimator:
        return self._pipe.estimator

    @property
    def finished(self) -> bool:
        """The whole log has been returned."""
        return self._eof and self._qi >= len(self._queue)

    def _peek(self) -> YawRate | None:
        while self._qi >= len(self._queue) and not self._eof:
            self._queue, self._qi = [], 0
            data = self._fh.read(CHUNK)
            if data:
                self._queue = self._pipe.feed(data)
            else:
                self._queue = self._pipe.finish()
                self._eof = True
        if self._qi >= len(self._queue):
            return None
        s = self._queue[self._qi]
        if self._log_t0 is None:
            self._log_t0 = s.t_s
        return s

    def read(self) -> YawRate | None:
        if not self.realtime:
            s = self._peek()
            if s is None:
                return None
            self._qi += 1
            return YawRate(s.t_s - self._log_t0 + self.t0_s, s.yaw_rate_dps)
        now = self.clock()
        if self._clock_t0 is None:
            self._clock_t0 = now
        while True:
            s = self._peek()
            if s is None or s.t_s - self._log_t0 > now - self._clock_t0:
                break
            self._qi += 1
            self._mean.add(YawRate(s.t_s - self._log_t0 + self._clock_t0, s.yaw_rate_dps))
        return self._mean.take()

    def close(self) -> None:
        self._fh.close()


class LinkState(enum.Enum):
    """State of a live sensor link."""

    CONNECTING = "connecting"  # connect or accept in progress
    UP = "up"
    DOWN = "down"  # refused, reset or closed; a retry follows after ``retry_s``


class TcpYawRateSource:
    """Live GnssLogger-format sensor lines over TCP, read without blocking.

    ``read()`` drains what the socket holds, runs it through the parser and the estimator and
    returns the mean of the new samples (module docstring), or None. It never blocks and never
    raises on the link: a refused, reset or closed connection sets ``link`` to
    `LinkState.DOWN` (``error`` says why) and is retried every ``retry_s``.

    Clock: each sample's phone time (``elapsedRealtimeNanos``) is mapped to ``clock`` by the
    smallest (arrival - phone time) seen so far, i.e. the least-delayed sample; the offset may
    creep up by ``drift_per_s`` seconds per second so a phone clock running slow is followed.

    Parameters
    ----------
    host : str
        Phone address; ``""`` listens on ``port`` for the phone to connect instead.
    port : int
        TCP port (0 with ``host=""``: any free port, see ``port`` after construction).
    retry_s : float
        Seconds between reconnection attempts.
    clock : callable
        Seconds, monotonic.
    params : YawParams, optional
    """

    def __init__(self, host: str, port: int, *, retry_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic, params: YawParams | None = None,
                 drift_per_s: float = 1e-4):
        if not 0 <= int(port) <= 65535:
            raise ValueError(f"tcp port {port!r} is not in 0-65535")
        self.host = host
        self.port = int(port)
        self.name = f"tcp://{host}:{self.port}"
        self.retry_s = float(retry_s)
        self.clock = clock
        self.params = params
        self.drift_per_s = float(drift_per_s)
        self.link = LinkState.CONNECTING
        self.error: str | None = None
        self.connects = 0  # connections made (a reconnect counts again)
        self.last_data_t: float | None = None  # clock time of the last bytes received
        self._sock: socket.socket | None = None
        self._srv: socket.socket | None = None
        self._next_try = -math.inf  # the first read tries at once
        self._pipe = _Pipeline(params)
        self._mean = _Mean()
        self._offset: float | None = None
        self._offset_t: float | None = None
        if host == "":
            self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                self._srv.bind(("0.0.0.0", self.port))
            except OSError as exc:
                self._srv.close()
                raise OSError(f"{self.name} (listen): {(exc.strerror or str(exc)).lower()}") from None
            self._srv.listen(1)
            self._srv.setblocking(False)
            self.port = self._srv.getsockname()[1]
            self.name = f"tcp://:{self.port}"

    @property
    def stats(self) -> SensorLogStats:
        """Parser statistics of the current connection."""
        return self._pipe.reader.stats

    def _down(self, why: str) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        # Whatever partial line was in flight belongs to the dead connection.
        self._pipe = _Pipeline(self.params)
        self.link = LinkState.DOWN
        self.error = why
        self._next_try = self.clock() + self.retry_s

    def _connect(self) -> None:
        now = self.clock()
        if self._srv is not None:
            try:
                conn, _ = self._srv.accept()
            except (BlockingIOError, InterruptedError):
                return  # no phone yet: stay CONNECTING (or DOWN after one left)
            conn.setblocking(False)
            self._sock = conn
            self._up()
            return
        if self._sock is None:
            if now < self._next_try:
                return
            self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self._sock.setblocking(False)
            self.link = LinkState.CONNECTING
            try:
                addr = socket.getaddrinfo(self.host, self.port, socket.AF_INET, socket.SOCK_STREAM)[0][4]
            except OSError as exc:
                self._down(f"{self.host}: {(getattr(exc, 'strerror', None) or str(exc)).lower()}")
                return
            rc = self._sock.connect_ex(addr)
            if rc not in (0, errno.EINPROGRESS, errno.EWOULDBLOCK, errno.EALREADY):
                self._down(errno.errorcode.get(rc, str(rc)).lower())
                return
        _, writable, _ = select.select([], [self._sock], [], 0)
        if not writable:
            return
        rc = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_ERROR)
        if rc:
            self._down(os.strerror(rc).lower())
            return
        self._up()

    def _up(self) -> None:
        # A new connection may come from a rebooted phone (a new elapsedRealtime origin):
        # map its clock afresh and do not integrate across the outage.
        self._offset = self._offset_t = None
        self._mean.brk()
        self.link = LinkState.UP
        self.error = None
        self.connects += 1
        self.last_data_t = self.clock()

    def _add_batch(self, samples: list[YawRate], arrival: float) -> None:
        """Map one batch (arrived together) to our clock with one offset, so its spacing holds."""
        if not samples:
            return
        off = min(arrival - s.t_s for s in samples)
        if self._offset is None:
            self._offset = off
        else:
            creep = self.drift_per_s * max(0.0, arrival - self._offset_t)
            self._offset = min(self._offset + creep, off)
        self._offset_t = arrival
        for s in samples:
            self._mean.add(YawRate(s.t_s + self._offset, s.yaw_rate_dps))

    def read(self) -> YawRate | None:
        if self.link is not LinkState.UP:
            self._connect()
            if self.link is not LinkState.UP:
                return None
        while True:
            try:
                data = self._sock.recv(CHUNK)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                self._down((exc.strerror or str(exc)).lower())
                break
            if not data:
                self._add_batch(self._pipe.finish(), self.clock())
                self._down("closed by the phone")
                break
            now = self.clock()
            self.last_data_t = now
            self._add_batch(self._pipe.feed(data), now)
        return self._mean.take()

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None
        if self._srv is not None:
            self._srv.close()
            self._srv = None
        self.link = LinkState.DOWN
        self.error = "closed"


class ZeroRateSource:
    """A `YawRateSource` with the standstill bias removed (`wheatnav.imu.bias.ZeroRateBias`).

    Call ``set_stationary(True)`` while the platform stands still (wheel speed 0), False
    when it moves; ``read()`` returns the inner source's samples minus the bias estimate.
    """

    def __init__(self, inner, params: BiasParams | None = None, initial_dps: float = 0.0):
        self.inner = inner
        self.name = getattr(inner, "name", "?")
        self.bias = ZeroRateBias(params, initial_dps)
        self.stationary = False

    def set_stationary(self, stationary: bool) -> None:
        self.stationary = bool(stationary)

    def read(self) -> YawRate | None:
        s = self.inner.read()
        return None if s is None else self.bias.update(s, self.stationary)

    def close(self) -> None:
        close = getattr(self.inner, "close", None)
        if close is not None:
            close()


def open_yaw_source(spec: str, *, clock: Callable[[], float] = time.monotonic, realtime: bool = True,
                    params: YawParams | None = None):
    """A yaw-rate source from its spec (module docstring): a file path or ``tcp://[HOST]:PORT``.

    A file is replayed at its own timing on ``clock`` unless ``realtime`` is False.

    Raises
    ------
    ValueError
        Spec not understood (unknown scheme, no port).
    OSError
        The file cannot be opened / the port cannot be listened on.
    """
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"gyro source {spec!r} is empty")
    if "://" in spec:
        scheme = spec.split("://", 1)[0].lower()
        if scheme == "file":
            return LogYawRateSource(urllib.parse.urlsplit(spec).path, realtime=realtime, clock=clock,
                                    params=params)
        if scheme != "tcp":
            raise ValueError(f"gyro source {spec!r}: unknown scheme {scheme!r} (use a file or tcp://HOST:PORT)")
        host, port = host_port(spec, example_port=5000)
        return TcpYawRateSource(host, port, clock=clock, params=params)
    return LogYawRateSource(Path(spec), realtime=realtime, clock=clock, params=params)
