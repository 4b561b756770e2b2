"""Geodetic (WGS84 latitude, longitude, height) <-> local ENU metres about a field origin."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class Origin:
    """Local tangent-plane origin: WGS84 degrees and ellipsoidal/MSL height in metres."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self):
        if not (-90.0 <= self.lat_deg <= 90.0) or not (-180.0 <= self.lon_deg <= 180.0):
            raise ValueError(f"origin {self.lat_deg}, {self.lon_deg} is not a WGS84 position")


def geodetic_to_enu(lat_deg, lon_deg, alt_m, origin: Origin):
    """WGS84 position(s) to east, north, up metres about ``origin``.

    Parameters
    ----------
    lat_deg, lon_deg, alt_m : float or array_like, same shape
        Degrees, degrees, metres (``alt_m`` may be None: taken as the origin's height).
    origin : Origin

    Returns
    -------
    e, n, u : float or ndarray, same shape as the input, metres
    """
    if alt_m is None:
        alt_m = origin.alt_m
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    if np.any(np.abs(lat) > 90) or np.any(np.abs(lon) > 180):
        raise ValueError("latitude must be in [-90, 90] and longitude in [-180, 180] degrees")
    e, n, u = pymap3d.geodetic2enu(lat, lon, np.asarray(alt_m, dtype=float),
                                   origin.lat_deg, origin.lon_deg, origin.alt_m)
    return _out(e), _out(n), _out(u)


def enu_to_geodetic(e_m, n_m, u_m, origin: Origin):
    """East, north, up metres about ``origin`` back to WGS84 (degrees, degrees, metres)."""
    if u_m is None:
        u_m = 0.0
    lat, lon, alt = pymap3d.enu2geodetic(np.asarray(e_m, dtype=float), np.asarray(n_m, dtype=float),
                                         np.asarray(u_m, dtype=float),
                                         origin.lat_deg, origin.lon_deg, origin.alt_m)
    return _out(lat), _out(lon), _out(alt)


def _out(a):
    a = np.asarray(a, dtype=float)
    return float(a) if a.ndim == 0 else a
