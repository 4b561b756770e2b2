"""Position fixes and 'no fix' states as the navigator sees them."""

from __future__ import annotations

import datetime as dt
import enum
import math
from dataclasses import asdict, dataclass, replace

# Horizontal 1-sigma user range error per GGA quality, metres: what one unit of HDOP is
# worth. Rough, receiver-independent figures (autonomous ~2.5 m CEP-ish for modern
# chips, RTK fixed ~2 cm); used only where the receiver gives no GST error estimate.
_UERE_M = {1: 2.5, 2: 1.0, 3: 2.5, 4: 0.02, 5: 0.3, 6: 10.0, 7: 5.0, 8: 5.0, 9: 1.0}


@dataclass(frozen=True)
class Fix:
    """One epoch's position solution.

    Attributes
    ----------
    time : datetime or None
        UTC time of the fix (timezone-aware). None when the receiver gave only a time of
        day and no date has been seen yet (GGA-only streams).
    lat_deg, lon_deg : float
        WGS84 latitude and longitude, degrees.
    alt_m : float or None
        Altitude above mean sea level, metres.
    mode : int
        As gpsd reports it: 2 = 2D fix, 3 = 3D fix (1 = no fix is a `NoFix`).
    quality : int or None
        GGA fix quality (1 GPS, 2 DGPS, 4 RTK fixed, 5 RTK float, 6 dead reckoning...).
    satellites : int or None
        Satellites used.
    hdop, pdop, vdop : float or None
        Dilutions of precision.
    std_lat_m, std_lon_m, std_alt_m : float or None
        1-sigma errors from GST, metres.
    eph_m, epv_m : float or None
        Estimated horizontal / vertical error (about 95 %), metres: from GST when given,
        else from the DOP and a per-quality range error.
    speed_mps, track_deg : float or None
        Speed over ground, m/s, and course over ground, degrees true.
    geoid_sep_m : float or None
        Geoid separation, metres.
    time_jump_s : float
        Non-zero when this epoch's time jumped from the previous one by more than expected
        (negative = backwards), seconds.
    received_s : float or None
        Monotonic clock of the reader when the epoch was completed, seconds.
    """

    time: dt.datetime | None
    lat_deg: float
    lon_deg: float
    alt_m: float | None = None
    mode: int = 2
    quality: int | None = None
    satellites: int | None = None
    hdop: float | None = None
    pdop: float | None = None
    vdop: float | None = None
    std_lat_m: float | None = None
    std_lon_m: float | None = None
    std_alt_m: float | None = None
    eph_m: float | None = None
    epv_m: float | None = None
    speed_mps: float | None = None
    track_deg: float | None = None
    geoid_sep_m: float | None = None
    time_jump_s: float = 0.0
    received_s: float | None = None

    has_fix = True

    def __post_init__(self):
        if self.mode not in (2, 3):
            raise ValueError(f"Fix mode {self.mode!r} is not 2 or 3 (mode 1 is a NoFix)")
        if not (-90.0 <= self.lat_deg <= 90.0 and -180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"Fix position {self.lat_deg}, {self.lon_deg} out of range")

    def horizontal_sigma_m(self) -> float:
        """1-sigma horizontal position error per axis, metres, for a filter."""
        if self.std_lat_m is not None and self.std_lon_m is not None:
            return max(0.005, math.hypot(self.std_lat_m, self.std_lon_m) / math.sqrt(2.0))
        uere = _UERE_M.get(self.quality or 1, 2.5)
        return max(0.005, uere * (self.hdop if self.hdop else 2.0))

    def with_received(self, received_s: float) -> Fix:
        return replace(self, received_s=received_s)

    def to_json_dict(self) -> dict:
        """gpsd-like names: time (ISO 8601 UTC), lat, lon, alt, mode, quality, sats, hdop,
        eph, epv, speed, track, std_lat, std_lon, std_alt."""
        d = asdict(self)
        out = {
            "class": "FIX",
            "time": iso_time(self.time),
            "lat": self.lat_deg,
            "lon": self.lon_deg,
            "alt": self.alt_m,
            "mode": self.mode,
            "quality": self.quality,
            "sats": self.satellites,
            "hdop": self.hdop,
            "pdop": self.pdop,
            "vdop": self.vdop,
            "eph": self.eph_m,
            "epv": self.epv_m,
            "std_lat": self.std_lat_m,
            "std_lon": self.std_lon_m,
            "std_alt": self.std_alt_m,
            "speed": self.speed_mps,
            "track": self.track_deg,
        }
        if d["time_jump_s"]:
            out["time_jump"] = self.time_jump_s
        return {k: v for k, v in out.items() if v is not None}


class NoFixReason(enum.Enum):
    """Why there is no usable position."""

    NO_DATA = "no data from the source yet"
    NO_FIX = "receiver reports no fix"
    QUALITY_ZERO = "fix quality 0 (invalid)"
    STALE = "last fix is too old"
    TIME_JUMP = "receiver time jumped backwards"
    SOURCE_CLOSED = "source closed"


@dataclass(frozen=True)
class NoFix:
    """The 'no fix' state: an expected outcome, not an error.

    Attributes
    ----------
    reason : NoFixReason
    time : datetime or None
        Receiver time of the epoch, when it had one.
    satellites : int or None
    age_s : float or None
        For STALE: seconds since the last fix.
    """

    reason: NoFixReason
    time: dt.datetime | None = None
    satellites: int | None = None
    age_s: float | None = None
    received_s: float | None = None

    has_fix = False
    mode = 1

    def to_json_dict(self) -> dict:
        out = {"class": "NOFIX", "mode": 1, "reason": self.reason.name.lower(),
               "time": iso_time(self.time), "sats": self.satellites, "age": self.age_s}
        return {k: v for k, v in out.items() if v is not None}


PositionState = Fix | NoFix


def iso_time(t: dt.datetime | None) -> str | None:
    """ISO 8601 UTC with milliseconds and a Z, as gpsd writes it."""
    if t is None:
        return None
    t = t.astimezone(dt.UTC)
    return t.strftime("%Y-%m-%dT%H:%M:%S.") + f"{t.microsecond // 1000:03d}Z"


class FixMonitor:
    """Latest position for the navigator, with stale detection.

    Feed it every state from a source (`update`); ask `state(now_s)` with the same
    monotonic clock for a `Fix` no older than ``max_age_s`` or a `NoFix`.
    """

    def __init__(self, max_age_s: float = 3.0):
        if not max_age_s > 0:
            raise ValueError(f"max_age_s {max_age_s!r} must be > 0")
        self.max_age_s = float(max_age_s)
        self._last: PositionState = NoFix(NoFixReason.NO_DATA)
        self._last_fix_s: float | None = None

    def update(self, state: PositionState, now_s: float) -> None:
        self._last = state
        if state.has_fix:
            self._last_fix_s = now_s

    def state(self, now_s: float) -> PositionState:
        last = self._last
        if last.has_fix:
            assert self._last_fix_s is not None
            age = now_s - self._last_fix_s
            if age > self.max_age_s:
                return NoFix(NoFixReason.STALE, last.time, last.satellites, age_s=age)
            if last.time_jump_s < 0:
                return NoFix(NoFixReason.TIME_JUMP, last.time, last.satellites)
        return last
