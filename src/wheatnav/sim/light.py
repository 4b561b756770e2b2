"""Sun position, daylight and camera effects (exposure, noise, motion blur, JPEG).

Sun position: NOAA solar-position equations (accurate to well under 0.1 deg for 1950-2100),
from the local clock time, UTC offset, date, latitude and longitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import cv2
import numpy as np


@dataclass(frozen=True)
class SunState:
    """Sun and daylight for one scenario.

    Attributes
    ----------
    elevation_deg : float
        Elevation above the horizon, degrees (negative = below).
    azimuth_deg : float
        Azimuth from true north, clockwise, degrees.
    direction : tuple of 3 floats
        Unit vector toward the sun in the world frame (x east, y north, z up), after the
        field's ``north_deg`` rotation.
    sun_rgb : tuple of 3 floats
        Direct-light colour (relative, BGR order), from the colour temperature.
    sky_bgr : tuple of 3 floats
        Diffuse skylight colour, BGR.
    direct : float
        Direct irradiance on a surface facing the sun, relative (1 = high sun, clear sky).
    ambient : float
        Diffuse irradiance on a horizontal surface, relative.
    colour_temp_k : float
        Correlated colour temperature of the direct light, kelvin.
    """

    elevation_deg: float
    azimuth_deg: float
    direction: tuple
    sun_bgr: tuple
    sky_bgr: tuple
    direct: float
    ambient: float
    colour_temp_k: float


def sun_position(when_utc: datetime, latitude_deg: float, longitude_deg: float) -> tuple[float, float]:
    """Solar elevation and azimuth (from north, clockwise), degrees, NOAA algorithm.

    Parameters
    ----------
    when_utc : datetime
        Time (timezone-aware, or naive taken as UTC).
    latitude_deg, longitude_deg : float
        Observer, degrees (east positive).
    """
    if when_utc.tzinfo is not None:
        when_utc = when_utc.astimezone(UTC).replace(tzinfo=None)
    jd = (when_utc - datetime(2000, 1, 1, 12)).total_seconds() / 86400.0 + 2451545.0
    t = (jd - 2451545.0) / 36525.0
    l0 = (280.46646 + t * (36000.76983 + 0.0003032 * t)) % 360
    m = 357.52911 + t * (35999.05029 - 0.0001537 * t)
    e = 0.016708634 - t * (0.000042037 + 0.0000001267 * t)
    mr = math.radians(m)
    c = (math.sin(mr) * (1.914602 - t * (0.004817 + 0.000014 * t)) + math.sin(2 * mr) * (0.019993 - 0.000101 * t)
         + math.sin(3 * mr) * 0.000289)
    true_long = l0 + c
    omega = 125.04 - 1934.136 * t
    app_long = true_long - 0.00569 - 0.00478 * math.sin(math.radians(omega))
    eps0 = 23 + (26 + (21.448 - t * (46.815 + t * (0.00059 - t * 0.001813))) / 60) / 60
    eps = eps0 + 0.00256 * math.cos(math.radians(omega))
    decl = math.asin(math.sin(math.radians(eps)) * math.sin(math.radians(app_long)))
    y = math.tan(math.radians(eps / 2)) ** 2
    l0r = math.radians(l0)
    eq_time = 4 * math.degrees(y * math.sin(2 * l0r) - 2 * e * math.sin(mr) + 4 * e * y * math.sin(mr) * math.cos(2 * l0r)
                               - 0.5 * y * y * math.sin(4 * l0r) - 1.25 * e * e * math.sin(2 * mr))
    minutes = when_utc.hour * 60 + when_utc.minute + when_utc.second / 60.0
    tst = (minutes + eq_time + 4 * longitude_deg) % 1440
    ha = math.radians(tst / 4 - 180)
    lat = math.radians(latitude_deg)
    cos_zen = math.sin(lat) * math.sin(decl) + math.cos(lat) * math.cos(decl) * math.cos(ha)
    zen = math.acos(max(-1.0, min(1.0, cos_zen)))
    elev = 90 - math.degrees(zen)
    az = math.degrees(math.atan2(math.sin(ha), math.cos(ha) * math.sin(lat) - math.tan(decl) * math.cos(lat))) + 180
    return elev, az % 360


def _kelvin_to_bgr(k: float) -> np.ndarray:
    """Approximate white-point colour of black-body light (Tanner Helland fit), BGR normalised to G=1."""
    t = k / 100.0
    r = 255.0 if t <= 66 else 329.7 * (t - 60) ** -0.1332
    g = 99.47 * math.log(t) - 161.1 if t <= 66 else 288.1 * (t - 60) ** -0.0755
    b = 255.0 if t >= 66 else (0.0 if t <= 19 else 138.5 * math.log(t - 10) - 305.0)
    v = np.array([b, g, r], np.float64) / max(g, 1.0)
    return np.clip(v, 0.2, 2.0)


def sun_state(scn) -> SunState:
    """Sun position and daylight for a scenario's ``[sun]`` section."""
    s = scn.sun
    month, day = (int(v) for v in s.date.split("-"))
    hh, mm = (int(v) for v in s.time.split(":"))
    try:
        local = datetime(int(s.year), month, day, hh, mm)
    except ValueError:
        raise ValueError(f"scenario key 'sun.date' = {s.date!r}: not a valid day of {s.year}") from None
    utc = local - timedelta(hours=float(s.utc_offset_h))
    elev, az = sun_position(utc, s.latitude_deg, s.longitude_deg)
    # world direction: azimuth from north clockwise; field +y is rotated north_deg from north
    a = math.radians(az - s.north_deg)
    ce = math.cos(math.radians(max(elev, 0.5)))
    direction = (ce * math.sin(a), ce * math.cos(a), math.sin(math.radians(max(elev, 0.5))))
    # air mass -> direct light strength and warmth; haze and clouds move light to the diffuse part
    e = max(elev, 0.5)
    am = 1.0 / (math.sin(math.radians(e)) + 0.50572 * (e + 6.07995) ** -1.6364)
    clear = 0.7 ** (am ** 0.678) / 0.7 ** 1.0
    direct = clear * (1.0 - 0.75 * s.clouds) * (1.0 - 0.25 * s.haze)
    ambient = (0.22 + 0.25 * s.clouds + 0.08 * s.haze) * (0.5 + 0.5 * math.sin(math.radians(e)))
    temp = 5600.0 - 2600.0 * math.exp(-e / 12.0) + 600 * s.clouds
    sun_bgr = _kelvin_to_bgr(temp)
    sky = _kelvin_to_bgr(9000.0 - 2000 * s.haze) * np.array([1.0, 1.0, 1.0])
    return SunState(elev, az, tuple(float(v) for v in direction), tuple(float(v) for v in sun_bgr),
                    tuple(float(v) for v in sky), float(direct), float(ambient), float(temp))


# ---------------------------------------------------------------------------- camera effects

def tone_map(linear_bgr: np.ndarray, gain: float, shoulder: float) -> np.ndarray:
    """Exposure and a phone-like tone curve: scene-linear float32 -> display float32 in [0, 1].

    ``shoulder`` in [0, 1]: 0 = soft roll-off of highlights, 1 = hard clipping (over-exposure).
    The input is not modified.
    """
    x = linear_bgr * np.float32(gain)
    # filmic-ish curve: gamma 1/2.2 below the knee, compressed shoulder above it
    y = cv2.pow(np.maximum(x, 0.0), 1.0 / 2.2)
    knee = np.float32(0.75 + 0.2 * shoulder)
    over = np.maximum(y - knee, 0.0)
    y = np.minimum(y, knee) + over / (1.0 + over * np.float32(4.0 * (1.0 - shoulder) + 0.3))
    return np.clip(y, 0.0, 1.0)


def motion_blur(image: np.ndarray, length_px: float, angle_deg: float = 90.0) -> np.ndarray:
    """Linear motion blur of ``length_px`` along ``angle_deg`` (90 = vertical); returns a new image."""
    if length_px < 1.5:
        return image
    n = int(min(61, round(length_px)))
    if abs(angle_deg - 90.0) < 1e-6:
        return cv2.blur(image, (1, n))
    k = np.zeros((n, n), np.float32)
    c = (n - 1) / 2.0
    a = math.radians(angle_deg)
    cv2.line(k, (int(round(c - c * math.cos(a))), int(round(c - c * math.sin(a)))),
             (int(round(c + c * math.cos(a))), int(round(c + c * math.sin(a)))), 1.0, 1)
    k /= k.sum()
    return cv2.filter2D(image, -1, k)


def jpeg_round_trip(image_u8: np.ndarray, quality: int) -> np.ndarray:
    """Encode and decode with JPEG at ``quality`` (1-100); 0 returns the input unchanged."""
    if quality <= 0:
        return image_u8
    ok, buf = cv2.imencode(".jpg", image_u8, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:  # pragma: no cover - cv2 always encodes uint8 BGR
        raise ValueError("JPEG encoding failed")
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)
