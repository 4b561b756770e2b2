"""NMEA 0183 sentence framing, checksums, decoding and encoding.

Two layers:

* `parse_sentence` checks the framing (``$``/``!`` start, address, printable ASCII,
  ``*hh`` checksum) and splits the fields, for any talker (GP, GN, GL, GA, BD, GB, QZ,
  GI, proprietary ``P...``) and any sentence type.
* `decode` turns a framed sentence of a supported type (GGA, RMC, GSA, GST, VTG, GLL,
  GNS, ZDA) into a typed, frozen record in natural units; it raises `FieldError` for a
  field that cannot be read (``"12a.5"`` as a latitude) and returns ``None`` for types
  it does not decode.

Every error is a `NmeaError` (a ``ValueError``) that keeps the raw bytes.
"""

from __future__ import annotations

import datetime as dt
import functools
import math
import operator
import re
from dataclasses import dataclass

_NONPRINTABLE = re.compile(rb"[^\x20-\x7e]")

MAX_SENTENCE_BYTES = 1024
"""Longest line accepted. NMEA says 82 characters; real receivers (u-blox PUBX,
Septentrio, 24-PRN GSA) exceed it, so be generous but bounded."""


class NmeaError(ValueError):
    """A sentence that cannot be used. ``raw`` keeps the offending bytes."""

    def __init__(self, message: str, raw: bytes = b""):
        super().__init__(message)
        self.raw = bytes(raw)


class FormatError(NmeaError):
    """Broken framing: no start character, bad address, non-printable bytes, too long."""


class ChecksumError(NmeaError):
    """The ``*hh`` checksum is missing (when required), malformed or wrong."""


class FieldError(NmeaError):
    """A field of a known sentence type holds a value that cannot be decoded."""


@dataclass(frozen=True)
class Sentence:
    """A framed NMEA sentence.

    Attributes
    ----------
    talker : str
        Two-character talker ID (``"GP"``, ``"GN"``...), ``"P"`` for proprietary sentences.
    kind : str
        Sentence type (``"GGA"``); for proprietary sentences the rest of the address.
    fields : tuple of str
        Data fields after the address, checksum removed.
    raw : bytes
        The sentence as received, without line ending.
    has_checksum : bool
        False when the sentence carried no ``*hh`` (accepted only when not required).
    """

    talker: str
    kind: str
    fields: tuple[str, ...]
    raw: bytes
    has_checksum: bool = True


def checksum(body: bytes | str) -> int:
    """XOR of the bytes between ``$`` and ``*``."""
    if isinstance(body, str):
        body = body.encode("ascii")
    return functools.reduce(operator.xor, body, 0)


def encode_sentence(talker: str, kind: str, fields: list[str] | tuple[str, ...]) -> bytes:
    """Build ``$<talker><kind>,f1,f2*hh\\r\\n``; inverse of `parse_sentence`.

    Raises ValueError for characters not allowed in a sentence (``$ * , ! \\r \\n``).
    """
    address = ("P" + kind) if talker == "P" else talker + kind
    for text in (address, *fields):
        bad = set(text) & set("$*!\r\n") or (set(text) & set(",") if text is address else set())
        if bad or not all(32 <= ord(c) < 127 for c in text):
            raise ValueError(f"NMEA field {text!r} holds a character not allowed in a sentence")
    body = ",".join((address, *fields)).encode("ascii")
    return b"$" + body + b"*%02X\r\n" % checksum(body)


def parse_sentence(raw: bytes | str, *, require_checksum: bool = False) -> Sentence:
    """Check the framing of one sentence and split it.

    Parameters
    ----------
    raw : bytes or str
        One line, with or without the trailing CR/LF.
    require_checksum : bool
        Reject sentences without ``*hh`` (NMEA 0183 makes it optional for some types;
        many receivers and apps omit it).

    Raises
    ------
    FormatError, ChecksumError
    """
    if isinstance(raw, str):
        raw = raw.encode("latin-1", "replace")
    line = raw.rstrip(b"\r\n")
    if len(line) > MAX_SENTENCE_BYTES:
        raise FormatError(f"sentence longer than {MAX_SENTENCE_BYTES} bytes", line[:80])
    if not line or line[0] not in b"$!":
        raise FormatError("sentence does not start with '$' or '!'", line)
    if _NONPRINTABLE.search(line):
        raise FormatError("sentence holds non-printable bytes", line)
    body = line[1:]
    star = body.rfind(b"*")
    has_checksum = star >= 0
    if has_checksum:
        given = body[star + 1 :]
        body = body[:star]
        if len(given) != 2 or any(c not in b"0123456789ABCDEFabcdef" for c in given):
            raise ChecksumError(f"malformed checksum {given[:8]!r}", line)
        if int(given, 16) != checksum(body):
            raise ChecksumError(
                f"checksum mismatch: sentence says {given.decode()}, computed {checksum(body):02X}",
                line,
            )
    elif require_checksum:
        raise ChecksumError("sentence has no checksum", line)
    if b"*" in body or b"$" in body or b"!" in body:
        # Two sentences run together (a dropped line ending): not one sentence.
        raise FormatError("sentence holds a second start or checksum marker", line)
    parts = body.decode("ascii").split(",")
    address = parts[0]
    if not (2 <= len(address) <= 10) or not address.isalnum() or not address.isascii():
        raise FormatError(f"bad address field {address[:12]!r}", line)
    if address[0] == "P":
        talker, kind = "P", address[1:]
    else:
        if len(address) < 5 or not all(c.isupper() or c.isdigit() for c in address[:2]):
            raise FormatError(f"bad talker in address field {address!r}", line)
        talker, kind = address[:2], address[2:]
    if not kind.isupper() and talker != "P":
        raise FormatError(f"bad sentence type in address {address!r}", line)
    return Sentence(talker, kind, tuple(parts[1:]), line, has_checksum)


# --------------------------------------------------------------------------- typed records


@dataclass(frozen=True)
class GGA:
    """Fix data. ``time_s``: seconds of the UTC day; ``quality``: 0 invalid, 1 GPS,
    2 DGPS, 3 PPS, 4 RTK fixed, 5 RTK float, 6 dead reckoning, 7 manual, 8 simulator."""

    time_s: float | None
    time_text: str
    lat_deg: float | None
    lon_deg: float | None
    quality: int
    satellites: int | None
    hdop: float | None
    alt_m: float | None
    geoid_sep_m: float | None
    dgps_age_s: float | None
    dgps_station: str


@dataclass(frozen=True)
class RMC:
    """Recommended minimum data. ``status`` ``"A"`` valid, ``"V"`` void; ``faa_mode``
    (NMEA 2.3+) ``A D E F M N P R S`` or ``""``; speed in knots, track in degrees true."""

    time_s: float | None
    time_text: str
    status: str
    lat_deg: float | None
    lon_deg: float | None
    speed_knots: float | None
    track_deg: float | None
    date: dt.date | None
    magvar_deg: float | None
    faa_mode: str


@dataclass(frozen=True)
class GSA:
    """DOP and satellites used. ``fix_type`` 1 none, 2 2D, 3 3D (None when empty)."""

    selection: str
    fix_type: int | None
    prns: tuple[int, ...]
    pdop: float | None
    hdop: float | None
    vdop: float | None
    complete: bool = True  # False: fewer than the 17 standard fields (i.Trek "$GPGSA,A,1,,,,")


@dataclass(frozen=True)
class GST:
    """Pseudorange noise statistics: 1-sigma errors in metres, orientation degrees true."""

    time_s: float | None
    time_text: str
    rms_m: float | None
    semi_major_m: float | None
    semi_minor_m: float | None
    orientation_deg: float | None
    lat_err_m: float | None
    lon_err_m: float | None
    alt_err_m: float | None


@dataclass(frozen=True)
class VTG:
    """Course and speed over ground: degrees, knots and km/h."""

    track_true_deg: float | None
    track_mag_deg: float | None
    speed_knots: float | None
    speed_kmh: float | None
    faa_mode: str


@dataclass(frozen=True)
class GLL:
    """Geographic position. ``status`` ``"A"``/``"V"``."""

    lat_deg: float | None
    lon_deg: float | None
    time_s: float | None
    time_text: str
    status: str
    faa_mode: str


@dataclass(frozen=True)
class GNS:
    """Multi-constellation fix data; ``modes`` one character per constellation."""

    time_s: float | None
    time_text: str
    lat_deg: float | None
    lon_deg: float | None
    modes: str
    satellites: int | None
    hdop: float | None
    alt_m: float | None
    geoid_sep_m: float | None


@dataclass(frozen=True)
class ZDA:
    """UTC time and date."""

    time_s: float | None
    time_text: str
    date: dt.date | None


Record = GGA | RMC | GSA | GST | VTG | GLL | GNS | ZDA


def _float(s: Sentence, i: int, name: str) -> float | None:
    text = s.fields[i].strip() if i < len(s.fields) else ""
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        raise FieldError(f"{s.kind} {name} {text[:16]!r} is not a number", s.raw) from None
    if not math.isfinite(value):
        raise FieldError(f"{s.kind} {name} {text[:16]!r} is not finite", s.raw)
    return value


def _int(s: Sentence, i: int, name: str) -> int | None:
    value = _float(s, i, name)
    if value is None:
        return None
    if value != int(value):
        raise FieldError(f"{s.kind} {name} {s.fields[i]!r} is not an integer", s.raw)
    return int(value)


def _text(s: Sentence, i: int) -> str:
    return s.fields[i].strip() if i < len(s.fields) else ""


def _time(s: Sentence, i: int) -> tuple[float | None, str]:
    text = _text(s, i)
    if not text:
        return None, ""
    try:
        if len(text) < 6 or not text[:6].isdigit():
            raise ValueError
        hh, mm, ss = int(text[:2]), int(text[2:4]), float(text[4:])
    except ValueError:
        raise FieldError(f"{s.kind} time {text[:16]!r} is not hhmmss[.ss]", s.raw) from None
    # 60 s is a leap second; anything beyond is garbage.
    if hh > 23 or mm > 59 or not 0 <= ss < 61:
        raise FieldError(f"{s.kind} time {text!r} out of range", s.raw)
    return hh * 3600 + mm * 60 + ss, text


def _date_ddmmyy(s: Sentence, i: int) -> dt.date | None:
    text = _text(s, i)
    if not text:
        return None
    if len(text) != 6 or not text.isdigit():
        raise FieldError(f"{s.kind} date {text[:16]!r} is not ddmmyy", s.raw)
    day, month, yy = int(text[:2]), int(text[2:4]), int(text[4:])
    # NMEA two-digit years: the GPS era starts 1980, so 80-99 are 19xx.
    year = 1900 + yy if yy >= 80 else 2000 + yy
    try:
        return dt.date(year, month, day)
    except ValueError:
        raise FieldError(f"{s.kind} date {text!r} is not a calendar date", s.raw) from None


def _latlon(s: Sentence, i: int) -> tuple[float | None, float | None]:
    """Fields i..i+3: ddmm.mmmm, N/S, dddmm.mmmm, E/W. None, None when empty."""
    lat_t, ns, lon_t, ew = (_text(s, k) for k in range(i, i + 4))
    if not lat_t or not lon_t:
        return None, None
    lat_raw = _float(s, i, "latitude")
    lon_raw = _float(s, i + 2, "longitude")
    if ns not in ("N", "S") or ew not in ("E", "W"):
        raise FieldError(f"{s.kind} hemisphere {ns!r}/{ew!r} is not N/S and E/W", s.raw)
    assert lat_raw is not None and lon_raw is not None
    lat_deg = math.floor(lat_raw / 100.0)
    lon_deg = math.floor(lon_raw / 100.0)
    lat_min = lat_raw - 100.0 * lat_deg
    lon_min = lon_raw - 100.0 * lon_deg
    lat = lat_deg + lat_min / 60.0
    lon = lon_deg + lon_min / 60.0
    if not (0 <= lat_min < 60 and 0 <= lon_min < 60 and 0 <= lat <= 90 and 0 <= lon <= 180):
        raise FieldError(f"{s.kind} position {lat_t},{ns},{lon_t},{ew} out of range", s.raw)
    return (-lat if ns == "S" else lat), (-lon if ew == "W" else lon)


def _decode_gga(s: Sentence) -> GGA:
    if len(s.fields) < 9:
        raise FieldError(f"GGA has {len(s.fields)} fields, needs at least 9", s.raw)
    time_s, time_text = _time(s, 0)
    lat, lon = _latlon(s, 1)
    quality = _int(s, 5, "quality")
    return GGA(
        time_s,
        time_text,
        lat,
        lon,
        0 if quality is None else quality,
        _int(s, 6, "satellites"),
        _float(s, 7, "hdop"),
        _float(s, 8, "altitude"),
        _float(s, 10, "geoid separation"),
        _float(s, 12, "dgps age"),
        _text(s, 13),
    )


def _decode_rmc(s: Sentence) -> RMC:
    if len(s.fields) < 9:
        raise FieldError(f"RMC has {len(s.fields)} fields, needs at least 9", s.raw)
    time_s, time_text = _time(s, 0)
    lat, lon = _latlon(s, 2)
    magvar = _float(s, 9, "magnetic variation")
    if magvar is not None and _text(s, 10) == "W":
        magvar = -magvar
    return RMC(
        time_s,
        time_text,
        _text(s, 1),
        lat,
        lon,
        _float(s, 6, "speed"),
        _float(s, 7, "track"),
        _date_ddmmyy(s, 8),
        magvar,
        _text(s, 11)[:1],
    )


def _decode_gsa(s: Sentence) -> GSA:
    if len(s.fields) < 2:
        raise FieldError(f"GSA has {len(s.fields)} fields, needs at least 2", s.raw)
    fix_type = _int(s, 1, "fix type")
    if fix_type is not None and fix_type not in (1, 2, 3):
        raise FieldError(f"GSA fix type {fix_type} is not 1, 2 or 3", s.raw)
    n = len(s.fields)
    # 12 PRN slots, then PDOP/HDOP/VDOP; NMEA 4.1 appends a system ID (18 fields). Some
    # receivers (CH-4701) send 24 PRN slots: then the DOPs are the last three fields.
    dop_at = 14 if n in (17, 18) else n - 3
    prns = []
    for i in range(2, max(2, dop_at)):
        value = _int(s, i, "PRN")
        if value is not None:
            prns.append(value)
    if n < 17:
        return GSA(_text(s, 0), fix_type, tuple(prns), None, None, None, complete=False)
    return GSA(
        _text(s, 0),
        fix_type,
        tuple(prns),
        _float(s, dop_at, "pdop"),
        _float(s, dop_at + 1, "hdop"),
        _float(s, dop_at + 2, "vdop"),
    )


def _decode_gst(s: Sentence) -> GST:
    if len(s.fields) < 8:
        raise FieldError(f"GST has {len(s.fields)} fields, needs 8", s.raw)
    time_s, time_text = _time(s, 0)
    names = ("rms", "semi-major", "semi-minor", "orientation", "lat error", "lon error", "alt error")
    values = [_float(s, i + 1, name) for i, name in enumerate(names)]
    return GST(time_s, time_text, *values)


def _decode_vtg(s: Sentence) -> VTG:
    if len(s.fields) < 4:
        raise FieldError(f"VTG has {len(s.fields)} fields, needs at least 4", s.raw)
    if len(s.fields) >= 7 and _text(s, 1) in ("T", "") and _text(s, 3) in ("M", ""):
        return VTG(
            _float(s, 0, "track"),
            _float(s, 2, "magnetic track"),
            _float(s, 4, "speed knots"),
            _float(s, 6, "speed km/h"),
            _text(s, 8)[:1],
        )
    # Pre-2.3 form: track true, track magnetic, knots, km/h without unit letters.
    return VTG(_float(s, 0, "track"), _float(s, 1, "magnetic track"), _float(s, 2, "speed"),
               _float(s, 3, "speed km/h"), "")


def _decode_gll(s: Sentence) -> GLL:
    if len(s.fields) < 4:
        raise FieldError(f"GLL has {len(s.fields)} fields, needs at least 4", s.raw)
    lat, lon = _latlon(s, 0)
    time_s, time_text = _time(s, 4)
    return GLL(lat, lon, time_s, time_text, _text(s, 5), _text(s, 6)[:1])


def _decode_gns(s: Sentence) -> GNS:
    if len(s.fields) < 9:
        raise FieldError(f"GNS has {len(s.fields)} fields, needs at least 9", s.raw)
    time_s, time_text = _time(s, 0)
    lat, lon = _latlon(s, 1)
    return GNS(time_s, time_text, lat, lon, _text(s, 5), _int(s, 6, "satellites"),
               _float(s, 7, "hdop"), _float(s, 8, "altitude"), _float(s, 9, "geoid separation"))


def _decode_zda(s: Sentence) -> ZDA:
    if len(s.fields) < 4:
        raise FieldError(f"ZDA has {len(s.fields)} fields, needs at least 4", s.raw)
    time_s, time_text = _time(s, 0)
    day, month, year = (_int(s, i, n) for i, n in ((1, "day"), (2, "month"), (3, "year")))
    date = None
    if day is not None and month is not None and year is not None:
        try:
            date = dt.date(year, month, day)
        except ValueError:
            raise FieldError(f"ZDA date {year}-{month}-{day} is not a calendar date", s.raw) from None
    return ZDA(time_s, time_text, date)


_DECODERS = {
    "GGA": _decode_gga,
    "RMC": _decode_rmc,
    "GSA": _decode_gsa,
    "GST": _decode_gst,
    "VTG": _decode_vtg,
    "GLL": _decode_gll,
    "GNS": _decode_gns,
    "ZDA": _decode_zda,
}

SUPPORTED_TYPES = tuple(_DECODERS)


def decode(sentence: Sentence) -> Record | None:
    """Typed record of a supported sentence type, ``None`` for other types.

    Raises
    ------
    FieldError
        When a field cannot be decoded.
    """
    if sentence.talker == "P":
        return None
    decoder = _DECODERS.get(sentence.kind)
    return None if decoder is None else decoder(sentence)


def format_latlon(lat_deg: float, lon_deg: float, digits: int = 7) -> list[str]:
    """NMEA fields ``ddmm.mmmm,N,dddmm.mmmm,E`` for a position (used by the encoder tests
    and simulators)."""
    out = []
    for value, width, pos, neg in ((lat_deg, 2, "N", "S"), (lon_deg, 3, "E", "W")):
        a = abs(value)
        d = int(a)
        m = (a - d) * 60.0
        text = f"{m:0{3 + digits}.{digits}f}"
        if text.startswith("60"):
            d, text = d + 1, f"{0.0:0{3 + digits}.{digits}f}"
        out += [f"{d:0{width}d}{text}", pos if value >= 0 else neg]
    return out
