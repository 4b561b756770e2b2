"""Draw a boundary: a text summary (area, sides) and a PNG (OpenCV)."""

from __future__ import annotations

import math

import cv2
import numpy as np

from wheatnav.field.boundary import Boundary


def summary(boundary: Boundary) -> str:
    """Multi-line text: origin, vertices, side lengths, area, fitted rectangle."""
    o = boundary.origin
    lines = [f"origin: {o.lat_deg:.7f}, {o.lon_deg:.7f} (ENU metres below are about it)",
             f"area: {boundary.area_m2:.1f} m2 ({boundary.area_m2 / 10000:.4f} ha)"]
    xy = np.asarray(boundary.polygon.exterior.coords)[:-1]
    sides = boundary.side_lengths_m()
    for i, (p, s) in enumerate(zip(xy, sides, strict=False)):
        lines.append(f"  corner {i + 1}: E {p[0]:9.2f} N {p[1]:9.2f}   side {i + 1}->{(i + 1) % len(xy) + 1}: {s:8.2f} m")
    r = boundary.rectangle
    if r is not None:
        lines.append(f"rectangle: {r.length_m:.2f} m x {r.width_m:.2f} m, long side at "
                     f"{math.degrees(r.angle_rad):.1f} deg CCW from east, fit RMS {r.rms_m:.2f} m")
    lines.append(ascii_plot(boundary))
    return "\n".join(lines)


def ascii_plot(boundary: Boundary, cols: int = 48, rows: int = 20) -> str:
    """The outline as characters ('#' edge, '.' inside), north up."""
    import shapely

    poly = boundary.polygon
    x0, y0, x1, y1 = poly.bounds
    w, h_m = max(x1 - x0, 1e-6), max(y1 - y0, 1e-6)
    # Characters are about twice as tall as wide.
    scale = min((cols - 1) / w, 2 * (rows - 1) / h_m)
    ncols = max(2, int(round(w * scale)) + 1)
    nrows = max(2, int(round(h_m * scale / 2)) + 1)
    ring = poly.exterior
    tol = 0.6 / scale  # about half a character cell
    out = []
    for r in range(nrows):
        y = y1 - r * h_m / (nrows - 1)
        line = []
        for c in range(ncols):
            x = x0 + c * w / (ncols - 1)
            if shapely.distance(ring, shapely.Point(x, y)) < tol:
                line.append("#")
            elif shapely.contains_xy(poly, x, y):
                line.append(".")
            else:
                line.append(" ")
        out.append("".join(line).rstrip())
    return "\n".join(out)


def render_png(boundary: Boundary, size_px: int = 800, track_xy=None) -> np.ndarray:
    """(H, W, 3) uint8 BGR image of the boundary (and an optional (N, 2) track), north up."""
    xy = np.asarray(boundary.polygon.exterior.coords)
    pts = xy if track_xy is None else np.vstack([xy, np.asarray(track_xy, float)])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(np.max(hi - lo)) or 1.0
    margin = 40
    scale = (size_px - 2 * margin) / span
    img = np.full((size_px, size_px, 3), 255, np.uint8)
    # Centre the drawing in the square image.
    off = (size_px - 2 * margin - (hi - lo) * scale) / 2

    def px(p):
        p = np.asarray(p, float)
        return np.column_stack([margin + off[0] + (p[:, 0] - lo[0]) * scale,
                                size_px - margin - off[1] - (p[:, 1] - lo[1]) * scale]).round().astype(np.int32)

    poly_px = px(xy)
    overlay = img.copy()
    cv2.fillPoly(overlay, [poly_px], (120, 200, 230))
    img = cv2.addWeighted(overlay, 0.5, img, 0.5, 0)
    cv2.polylines(img, [poly_px], True, (0, 90, 160), 2, cv2.LINE_AA)
    if track_xy is not None:
        cv2.polylines(img, [px(track_xy)], False, (60, 60, 60), 1, cv2.LINE_AA)
    for i, p in enumerate(poly_px[:-1]):
        cv2.circle(img, tuple(int(v) for v in p), 5, (0, 0, 200), -1)
        cv2.putText(img, str(i + 1), (int(p[0]) + 6, int(p[1]) - 6), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    # Scale bar: a round number of metres near a quarter of the image.
    target = span / 4
    k = 10 ** math.floor(math.log10(target))
    bar_m = max(m * k for m in (1, 2, 5) if m * k <= target)
    cv2.line(img, (margin, size_px - 15), (int(margin + bar_m * scale), size_px - 15), (0, 0, 0), 2)
    cv2.putText(img, f"{bar_m:g} m   area {boundary.area_m2:.0f} m2", (margin, size_px - 22),
                cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1)
    cv2.putText(img, "N", (size_px - 30, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 2)
    return img
