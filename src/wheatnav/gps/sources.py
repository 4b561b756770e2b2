"""Where fixes come from: log files, stdin, serial ports, TCP, UDP, gpsd.

`open_source(spec)` understands:

==========================  ===============================================================
``path/to/log.nmea``        an NMEA log file (also Android GnssLogger ``NMEA,...`` lines)
``-``                       standard input
``/dev/ttyUSB0``, ``COM3``  a serial port (pyserial); ``serial:///dev/ttyACM0?baud=9600``
``tcp://HOST:PORT``         connect to a TCP server that sends NMEA (phone GPS-sharing apps)
``tcp://:PORT``             listen for a client that sends NMEA (apps that push to a server)
``udp://:PORT``             receive NMEA datagrams (``udp://HOST:PORT`` binds HOST)
``gpsd://HOST[:PORT]``      a gpsd daemon (JSON protocol, TPV reports); port 2947 default
==========================  ===============================================================

Every source yields `Fix` / `NoFix` states from ``states()`` and keeps reader
statistics in ``stats``. Opening problems (no such file, port missing, connection
refused) raise ``OSError`` with one line naming the source.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import select
import socket
import stat
import sys
import time
import urllib.parse
from collections.abc import Iterator
from pathlib import Path

from wheatnav.gps.fix import Fix, NoFix, NoFixReason, PositionState
from wheatnav.gps.reader import NmeaStream, ReaderStats
from wheatnav.textlog import host_port, open_log

CHUNK = 4096


class _Transport:
    """Byte transport: ``read(timeout_s)`` -> bytes, ``None`` (nothing yet) or ``b""`` (end)."""

    name = "?"

    def read(self, timeout_s: float) -> bytes | None:  # pragma: no cover - interface
        raise NotImplementedError

    def close(self) -> None:
        pass


class _FileTransport(_Transport):
    def __init__(self, path: Path):
        self.name = str(path)
        self._fh = open_log(path, "a log file")

    def read(self, timeout_s: float) -> bytes | None:
        return self._fh.read(65536)

    def close(self) -> None:
        self._fh.close()


class _StdinTransport(_Transport):
    name = "-"

    def __init__(self, stream=None):
        self._fh = stream if stream is not None else sys.stdin.buffer
        try:
            self._fd = self._fh.fileno()
            self._selectable = not stat.S_ISREG(os.fstat(self._fd).st_mode)
        except (OSError, ValueError, AttributeError):
            self._fd, self._selectable = None, False

    def read(self, timeout_s: float) -> bytes | None:
        if self._selectable:
            ready, _, _ = select.select([self._fd], [], [], timeout_s)
            if not ready:
                return None
            return os.read(self._fd, 65536)
        return self._fh.read(65536)


class _SerialTransport(_Transport):
    def __init__(self, port: str, baud: int):
        self.name = port
        try:
            import serial  # pyserial, optional extra
        except ImportError:
            raise OSError(f"{port}: serial ports need pyserial (pip install 'wheatnav[serial]')") from None
        try:
            self._ser = serial.Serial(port, baudrate=baud, timeout=0.2)
        except (serial.SerialException, OSError, ValueError) as exc:
            reason = "no such serial port" if not os.path.exists(port) else str(exc).split(":")[0]
            raise OSError(f"serial port {port}: cannot open ({reason})") from None

    def read(self, timeout_s: float) -> bytes | None:
        self._ser.timeout = timeout_s
        try:
            data = self._ser.read(max(1, self._ser.in_waiting or 1))
            if data and self._ser.in_waiting:
                data += self._ser.read(self._ser.in_waiting)
        except Exception as exc:  # serial.SerialException: unplugged
            raise OSError(f"serial port {self.name}: {exc}") from None
        return data or None

    def close(self) -> None:
        self._ser.close()


def _sock_error(name: str, exc: OSError) -> OSError:
    text = exc.strerror or str(exc) or type(exc).__name__
    if isinstance(exc, TimeoutError):
        text = "timed out"
    return OSError(f"{name}: {text.lower()}")


class _TcpClientTransport(_Transport):
    def __init__(self, host: str, port: int, connect_timeout_s: float = 5.0):
        self.name = f"tcp://{host}:{port}"
        try:
            self._sock = socket.create_connection((host, port), timeout=connect_timeout_s)
        except OSError as exc:
            raise _sock_error(self.name, exc) from None

    def read(self, timeout_s: float) -> bytes | None:
        self._sock.settimeout(timeout_s)
        try:
            return self._sock.recv(CHUNK)
        except TimeoutError:
            return None
        except OSError:
            return b""

    def close(self) -> None:
        self._sock.close()


class _TcpServerTransport(_Transport):
    """Listens; serves one client at a time; after a client leaves, waits for the next."""

    def __init__(self, host: str, port: int, once: bool = False):
        self.name = f"tcp://{host}:{port}"
        self.once = once
        self._srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._srv.bind((host or "0.0.0.0", port))
        except OSError as exc:
            self._srv.close()
            raise _sock_error(f"{self.name} (listen)", exc) from None
        self._srv.listen(1)
        self.port = self._srv.getsockname()[1]
        self._conn: socket.socket | None = None
        self._served = 0

    def read(self, timeout_s: float) -> bytes | None:
        if self._conn is None:
            if self.once and self._served:
                return b""
            self._srv.settimeout(timeout_s)
            try:
                self._conn, _ = self._srv.accept()
            except TimeoutError:
                return None
            self._served += 1
        self._conn.settimeout(timeout_s)
        try:
            data = self._conn.recv(CHUNK)
        except TimeoutError:
            return None
        except OSError:
            data = b""
        if not data:
            self._conn.close()
            self._conn = None
            return b"" if self.once else None
        return data

    def close(self) -> None:
        if self._conn is not None:
            self._conn.close()
        self._srv.close()


class _UdpTransport(_Transport):
    def __init__(self, host: str, port: int):
        self.name = f"udp://{host}:{port}"
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._sock.bind((host or "0.0.0.0", port))
        except OSError as exc:
            self._sock.close()
            raise _sock_error(self.name, exc) from None
        self.port = self._sock.getsockname()[1]

    def read(self, timeout_s: float) -> bytes | None:
        self._sock.settimeout(timeout_s)
        try:
            data, _ = self._sock.recvfrom(65536)
        except TimeoutError:
            return None
        # One datagram may hold one sentence without a line end: terminate it.
        return data if data.endswith(b"\n") else data + b"\r\n"

    def close(self) -> None:
        self._sock.close()


class NmeaSource:
    """NMEA over any byte transport."""

    def __init__(self, transport: _Transport, require_checksum: bool = False):
        self.transport = transport
        self.name = transport.name
        self.stream = NmeaStream(require_checksum=require_checksum)

    @property
    def stats(self) -> ReaderStats:
        return self.stream.stats

    @property
    def port(self) -> int | None:
        return getattr(self.transport, "port", None)

    def states(self, idle_flush_s: float = 0.3, timeout_s: float | None = None,
               clock=time.monotonic) -> Iterator[PositionState]:
        """Yield states as epochs complete.

        Parameters
        ----------
        idle_flush_s : float
            Close the open epoch when the link has been quiet this long (live sources
            send one burst per epoch), seconds.
        timeout_s : float or None
            Stop after this long without any data, seconds (None: wait forever).
        """
        last_data = clock()
        flushed = True
        while True:
            data = self.transport.read(idle_flush_s)
            now = clock()
            if data is None:
                if not flushed:
                    yield from self._stamp(self.stream.flush(), now)
                    flushed = True
                if timeout_s is not None and now - last_data > timeout_s:
                    return
                continue
            if data == b"":
                yield from self._stamp(self.stream.finish(), now)
                return
            last_data = now
            flushed = False
            yield from self._stamp(self.stream.feed(data), now)

    @staticmethod
    def _stamp(states, now):
        for s in states:
            yield s.with_received(now) if isinstance(s, Fix) else s

    def close(self) -> None:
        self.transport.close()


# gpsd TPV status -> GGA-style quality
_GPSD_STATUS_QUALITY = {1: 1, 2: 2, 3: 4, 4: 5, 5: 6, 6: 6, 7: 7, 8: 8}


def tpv_to_state(tpv: dict, sky: dict | None = None) -> PositionState:
    """A gpsd TPV report (dict) as a `Fix` or `NoFix`."""
    when = None
    if isinstance(tpv.get("time"), str):
        try:
            when = dt.datetime.fromisoformat(tpv["time"].replace("Z", "+00:00"))
        except ValueError:
            when = None
    mode = tpv.get("mode", 0)
    sats = (sky or {}).get("uSat")
    if mode not in (2, 3) or not isinstance(tpv.get("lat"), int | float) or not isinstance(
        tpv.get("lon"), int | float
    ):
        return NoFix(NoFixReason.NO_FIX, when, sats)

    def num(key):
        v = tpv.get(key)
        return float(v) if isinstance(v, int | float) else None

    epx, epy = num("epx"), num("epy")
    return Fix(
        time=when,
        lat_deg=float(tpv["lat"]),
        lon_deg=float(tpv["lon"]),
        alt_m=(num("altMSL") if num("altMSL") is not None else num("alt")) if mode == 3 else None,
        mode=mode,
        quality=_GPSD_STATUS_QUALITY.get(tpv.get("status", 1), 1),
        satellites=sats,
        hdop=(sky or {}).get("hdop"),
        pdop=(sky or {}).get("pdop"),
        vdop=(sky or {}).get("vdop"),
        # gpsd's epx/epy are 95 % confidence: halve for 1 sigma.
        std_lat_m=None if epy is None else epy / 2.0,
        std_lon_m=None if epx is None else epx / 2.0,
        eph_m=num("eph"),
        epv_m=num("epv"),
        speed_mps=num("speed"),
        track_deg=num("track"),
    )


class GpsdSource:
    """Client of a gpsd daemon: ``?WATCH={"enable":true,"json":true}``, TPV reports."""

    def __init__(self, host: str, port: int = 2947, connect_timeout_s: float = 5.0):
        self.name = f"gpsd://{host}:{port}"
        self.stats = ReaderStats()
        try:
            self._sock = socket.create_connection((host, port), timeout=connect_timeout_s)
            self._sock.sendall(b'?WATCH={"enable":true,"json":true}\n')
        except OSError as exc:
            raise _sock_error(self.name, exc) from None
        self._buf = bytearray()
        self._sky: dict | None = None
        self.devices: list[str] = []

    def states(self, idle_flush_s: float = 0.3, timeout_s: float | None = None,
               clock=time.monotonic) -> Iterator[PositionState]:
        last_data = clock()
        while True:
            self._sock.settimeout(idle_flush_s)
            try:
                data = self._sock.recv(CHUNK)
            except TimeoutError:
                if timeout_s is not None and clock() - last_data > timeout_s:
                    return
                continue
            except OSError:
                data = b""
            if not data:
                return
            last_data = now = clock()
            self._buf += data
            while True:
                nl = self._buf.find(b"\n")
                if nl < 0:
                    if len(self._buf) > 65536:
                        self.stats.reject("overflow", None, bytes(self._buf[:80]), 20)
                        self._buf.clear()
                    break
                line = bytes(self._buf[:nl]).strip()
                del self._buf[: nl + 1]
                state = self._report(line)
                if state is not None:
                    yield state.with_received(now) if isinstance(state, Fix) else state

    def _report(self, line: bytes) -> PositionState | None:
        if not line:
            return None
        try:
            report = json.loads(line)
        except ValueError as exc:
            self.stats.reject("format", exc, line, 20)
            return None
        if not isinstance(report, dict):
            self.stats.reject("format", None, line, 20)
            return None
        self.stats.sentences += 1
        cls = report.get("class")
        self.stats.by_type[str(cls)] += 1
        if cls == "SKY":
            self._sky = report
        elif cls == "DEVICES":
            self.devices = [d.get("path", "?") for d in report.get("devices", []) if isinstance(d, dict)]
        elif cls == "TPV":
            self.stats.decoded += 1
            try:
                return tpv_to_state(report, self._sky)
            except ValueError as exc:
                self.stats.reject("field", exc, line, 20)
        return None

    def close(self) -> None:
        self._sock.close()


Source = NmeaSource | GpsdSource


def open_source(spec: str, *, baud: int = 4800, require_checksum: bool = False,
                listen_once: bool = False) -> Source:
    """Open a fix source from its spec string (see the module docstring).

    Raises
    ------
    ValueError
        Spec not understood (bad scheme, missing port).
    OSError
        The source cannot be opened: one line naming it.
    """
    if not isinstance(spec, str) or not spec:
        raise ValueError(f"GPS source {spec!r} is empty")
    scheme = spec.split("://", 1)[0].lower() if "://" in spec else ""
    if scheme == "gpsd":
        host, port = host_port(spec, 2947)
        return GpsdSource(host or "127.0.0.1", port)
    if scheme == "tcp":
        host, port = host_port(spec)
        if not host:
            return NmeaSource(_TcpServerTransport("", port, once=listen_once), require_checksum)
        return NmeaSource(_TcpClientTransport(host, port), require_checksum)
    if scheme == "udp":
        host, port = host_port(spec)
        return NmeaSource(_UdpTransport(host, port), require_checksum)
    if scheme == "serial":
        parsed = urllib.parse.urlsplit(spec)
        query = urllib.parse.parse_qs(parsed.query)
        try:
            baud = int(query.get("baud", [baud])[0])
        except ValueError:
            raise ValueError(f"{spec}: baud {query['baud'][0]!r} is not an integer") from None
        return NmeaSource(_SerialTransport(parsed.path or parsed.netloc, baud), require_checksum)
    if scheme == "file":
        return NmeaSource(_FileTransport(Path(urllib.parse.urlsplit(spec).path)), require_checksum)
    if scheme:
        raise ValueError(f"GPS source {spec!r}: unknown scheme {scheme!r} (use a file, -, "
                         "tcp://, udp://, gpsd://, serial:// or a serial device)")
    if spec == "-":
        return NmeaSource(_StdinTransport(), require_checksum)
    path = Path(spec)
    is_serial_name = spec.startswith("/dev/") or spec.upper().startswith("COM") and spec[3:].isdigit()
    if path.exists() and (stat.S_ISCHR(path.stat().st_mode) or is_serial_name and not path.is_file()):
        return NmeaSource(_SerialTransport(spec, baud), require_checksum)
    if is_serial_name and not path.exists():
        raise OSError(f"serial port {spec}: cannot open (no such serial port)")
    return NmeaSource(_FileTransport(path), require_checksum)
