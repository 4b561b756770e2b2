"""Synthesise NMEA from known positions (for simulators, replays and tests)."""

from __future__ import annotations

from wheatnav.gps import nmea


def epoch_sentences(t_s: float, lat_deg: float, lon_deg: float, *, date: str = "050621", alt_m: float = 30.5,
                    quality: int = 1, satellites: int = 12, hdop: float = 0.8, speed_knots: float = 1.5,
                    track_deg: float = 45.0, talker: str = "GN") -> bytes:
    """RMC + GGA + GSA for one epoch at ``t_s`` seconds of the UTC day ``date`` (ddmmyy)."""
    t = int(t_s)
    frac = round((t_s - t) * 100)
    hhmmss = f"{t // 3600 % 24:02d}{t // 60 % 60:02d}{t % 60:02d}.{frac:02d}"
    ll = nmea.format_latlon(lat_deg, lon_deg, digits=6)
    valid = quality > 0
    return b"".join([
        nmea.encode_sentence(talker, "RMC", [hhmmss, "A" if valid else "V", *ll, f"{speed_knots:.2f}",
                                             f"{track_deg:.1f}", date, "", "", "A" if valid else "N"]),
        nmea.encode_sentence(talker, "GGA", [hhmmss, *ll, str(quality), f"{satellites:02d}", f"{hdop:.1f}",
                                             f"{alt_m:.1f}", "M", "-5.0", "M", "", ""]),
        nmea.encode_sentence(talker, "GSA", ["A", "3" if valid else "1", "01", "02", "03", "04", "", "", "", "",
                                             "", "", "", "", "1.5", f"{hdop:.1f}", "1.2"]),
    ])


def walk(n: int, start_s: float = 12 * 3600, lat0: float = 33.1, lon0: float = 115.1,
         step_deg: float = 1e-5, **kw) -> tuple[bytes, list[tuple[float, float, float]]]:
    """``n`` 1-Hz epochs moving north-east; returns (log bytes, [(t_s, lat, lon)])."""
    out, truth = [], []
    for i in range(n):
        lat, lon = lat0 + i * step_deg, lon0 + i * step_deg
        out.append(epoch_sentences(start_s + i, lat, lon, **kw))
        truth.append((start_s + i, lat, lon))
    return b"".join(out), truth
