"""Procedural noise and texture helpers (seeded, float32, cv2-based for speed)."""

from __future__ import annotations

import cv2
import numpy as np


def value_noise(rng: np.random.Generator, shape: tuple[int, int], scale_px: float) -> np.ndarray:
    """Smooth noise in [0, 1] with features about ``scale_px`` cells across, shape ``shape``, float32."""
    h, w = shape
    gh = max(2, int(np.ceil(h / max(scale_px, 1.0))) + 2)
    gw = max(2, int(np.ceil(w / max(scale_px, 1.0))) + 2)
    small = rng.random((gh, gw), dtype=np.float32)
    big = cv2.resize(small, (int(gw * scale_px), int(gh * scale_px)), interpolation=cv2.INTER_CUBIC)
    oy = int(rng.integers(0, max(1, big.shape[0] - h + 1)))
    ox = int(rng.integers(0, max(1, big.shape[1] - w + 1)))
    out = big[oy:oy + h, ox:ox + w]
    if out.shape != (h, w):
        out = cv2.resize(big, (w, h), interpolation=cv2.INTER_LINEAR)
    return np.clip(out, 0.0, 1.0).astype(np.float32)


def fbm(rng: np.random.Generator, shape: tuple[int, int], scale_px: float, octaves: int = 4,
        gain: float = 0.5) -> np.ndarray:
    """Fractal sum of `value_noise` octaves, normalised to mean 0, std 1, float32."""
    acc = np.zeros(shape, np.float32)
    amp = 1.0
    s = scale_px
    for _ in range(octaves):
        acc += amp * (value_noise(rng, shape, s) - 0.5)
        amp *= gain
        s = max(1.0, s / 2.0)
        if s <= 1.0:
            break
    acc -= acc.mean()
    std = float(acc.std()) or 1.0
    return acc / std


def hsv_to_bgr(h_deg: float, s: float, v: float) -> np.ndarray:
    """One HSV colour (hue degrees, s, v in [0, 1]) as BGR float32 in [0, 1], shape (3,)."""
    px = np.array([[[h_deg / 2.0, s * 255.0, v * 255.0]]], np.float32)
    px = np.clip(px, 0, [179.9, 255, 255]).astype(np.uint8)
    return cv2.cvtColor(px, cv2.COLOR_HSV2BGR)[0, 0].astype(np.float32) / 255.0


def stalk_wall_texture(rng: np.random.Generator, width: int, height: int, stems_per_px: float,
                       ear_frac: float = 0.12) -> np.ndarray:
    """Luminance/colour pattern of a wall of wheat stalks seen from the side.

    Parameters
    ----------
    width, height : int
        Texture size; columns span the wall's horizontal coordinate (wrapping),
        rows the normalised plant height (row 0 = ear tips, last row = ground).
    stems_per_px : float
        Mean visible stems per texture column.
    ear_frac : float
        Fraction of the plant height taken by the ear.

    Returns
    -------
    ndarray, shape (height, width, 3), float32
        Multiplicative BGR factors around 1 (stems bright, gaps dark, ears golden).
    """
    tex = np.zeros((height, width, 3), np.float32)
    v = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None]  # 0 top, 1 ground
    # Interior seen between stems: dark, darker toward the ground (self-shadow of a dense stand).
    interior = (0.55 - 0.35 * v) * (1.0 + 0.25 * (value_noise(rng, (height, width), 6) - 0.5))
    tex[:] = interior[..., None] * np.array([0.8, 0.9, 1.0], np.float32)
    n = max(1, int(width * stems_per_px))
    xs = rng.random(n) * width
    tilt = rng.normal(0.0, 0.045, n)  # radians, natural lean (paper: +-5 deg)
    top = rng.uniform(0.0, 0.08, n)  # ear tips at slightly different heights
    bright = rng.uniform(0.85, 1.25, n)
    ear_len = ear_frac * rng.uniform(0.8, 1.2, n)
    layer = np.zeros((height, width, 3), np.float32)
    alpha = np.zeros((height, width), np.float32)
    for i in range(n):
        y0 = int(top[i] * height)
        x_top = xs[i]
        x_bot = xs[i] + tilt[i] * height * 0.6
        b = bright[i]
        # stem: thin pale straw line
        col = (0.78 * b, 0.95 * b, 1.05 * b)
        for dx in (-width, 0, width):
            p0 = (int(round((x_top + dx) * 16)), int(y0 * 16))
            p1 = (int(round((x_bot + dx) * 16)), int((height - 1) * 16))
            cv2.line(layer, p0, p1, col, 1, cv2.LINE_AA, 4)
            cv2.line(alpha, p0, p1, 1.0, 1, cv2.LINE_AA, 4)
        # ear: thicker golden segment with awns
        ye = y0 + int(ear_len[i] * height)
        ecol = (0.55 * b, 0.95 * b, 1.2 * b)
        for dx in (-width, 0, width):
            p0 = (int(round((x_top + dx) * 16)), int(y0 * 16))
            p1 = (int(round((x_top + dx + tilt[i] * (ye - y0) * 0.6) * 16)), int(ye * 16))
            cv2.line(layer, p0, p1, ecol, 2, cv2.LINE_AA, 4)
            cv2.line(alpha, p0, p1, 1.0, 2, cv2.LINE_AA, 4)
    # occasional dry leaves: short diagonal strokes
    for _ in range(n // 3):
        x = rng.random() * width
        y = rng.uniform(0.25, 0.9) * height
        ln = rng.uniform(0.03, 0.1) * height
        ang = rng.uniform(-1.2, 1.2)
        p0 = (int(x * 16), int(y * 16))
        p1 = (int((x + ln * np.sin(ang)) * 16), int((y + ln * np.cos(ang)) * 16))
        b = rng.uniform(0.7, 1.0)
        cv2.line(layer, p0, p1, (0.7 * b, 0.85 * b, 0.95 * b), 1, cv2.LINE_AA, 4)
        cv2.line(alpha, p0, p1, 0.8, 1, cv2.LINE_AA, 4)
    a = np.clip(alpha, 0, 1)[..., None]
    # stems lower down are partly shaded by the stand
    shade = (1.0 - 0.35 * v)[..., None]
    tex = tex * (1 - a) + layer * shade * a
    return tex.astype(np.float32)


def ear_top_texture(rng: np.random.Generator, shape: tuple[int, int], texel_m: float,
                    ears_per_m2: float) -> np.ndarray:
    """Ripe ears seen from above (tileable), shape ``shape + (3,)`` float32 factors around 1.

    Ears are 5-9 cm elongated golden blobs leaning every way, with awn strokes; the dark
    background is the shade between them.
    """
    H, W = shape
    tex = np.empty((H, W, 3), np.float32)
    bg = 0.5 + 0.3 * value_noise(rng, (H, W), 12)
    tex[:] = bg[..., None] * np.array([0.72, 0.88, 1.0], np.float32)
    area = H * W * texel_m**2
    n = int(ears_per_m2 * area)
    ln = rng.uniform(0.045, 0.09, n) / texel_m
    ang = rng.uniform(0, np.pi, n)
    fore = rng.uniform(0.3, 1.0, n)  # foreshortening: ears lean toward/away from the camera
    xs = rng.uniform(0, W, n)
    ys = rng.uniform(0, H, n)
    b = rng.uniform(0.8, 1.25, n)
    wid = max(1, int(round(0.011 / texel_m)))
    for i in range(n):
        dx = np.cos(ang[i]) * ln[i] * fore[i] / 2
        dy = np.sin(ang[i]) * ln[i] / 2
        col = (0.62 * b[i], 0.98 * b[i], 1.2 * b[i])
        acol = (0.7 * b[i], 1.0 * b[i], 1.15 * b[i])
        for ox in (-W, 0, W):  # draw the wrapped copies so the tile is seamless
            for oy in (-H, 0, H):
                x, y = xs[i] + ox, ys[i] + oy
                if not (-60 < x < W + 60 and -60 < y < H + 60):
                    continue
                p0 = (int((x - dx) * 16), int((y - dy) * 16))
                p1 = (int((x + dx) * 16), int((y + dy) * 16))
                cv2.line(tex, p0, p1, col, wid + 1, cv2.LINE_AA, 4)
                p2 = (int((x + dx * 1.6) * 16), int((y + dy * 1.6) * 16))
                cv2.line(tex, p1, p2, acol, 1, cv2.LINE_AA, 4)  # awns past the tip
    return tex


def ground_detail_texture(rng: np.random.Generator, shape: tuple[int, int], texel_m: float,
                          kind: str) -> np.ndarray:
    """Fine tileable detail multiplied onto ground colours: ``kind`` 'soil' (grain, crumbs,
    pebbles) or 'straw' (lying straws), shape ``shape + (3,)`` float32 around 1."""
    H, W = shape
    if kind == "soil":
        g = 1.0 + 0.10 * (value_noise(rng, (H, W), 1.2) - 0.5) + 0.12 * (value_noise(rng, (H, W), 4) - 0.5)
        g = g.astype(np.float32)
        n = int(H * W * texel_m**2 * 120)
        for _ in range(n):
            x, y = rng.integers(0, W), rng.integers(0, H)
            r = int(rng.integers(1, 4))
            c = float(rng.uniform(0.9, 1.08))
            cv2.circle(g, (int(x), int(y)), r, c, -1, cv2.LINE_AA)
            cv2.circle(g, (int(x) + 1, int(y) + 1), r, c * 0.8, 1, cv2.LINE_AA)
        return np.repeat(g[..., None], 3, axis=2)
    # straw: a mat of thin bright strokes over a darker base
    t = np.empty((H, W, 3), np.float32)
    t[:] = (0.55 + 0.2 * value_noise(rng, (H, W), 6))[..., None]
    n = int(H * W * texel_m**2 * 2500)
    for _ in range(n):
        x, y = rng.uniform(0, W), rng.uniform(0, H)
        ang = rng.normal(0.0, 0.6) + (np.pi / 2 if rng.random() < 0.5 else 0.0)
        ln = rng.uniform(0.08, 0.3) / texel_m
        b = float(rng.uniform(0.85, 1.35))
        p0 = (int((x - np.cos(ang) * ln / 2) * 16), int((y - np.sin(ang) * ln / 2) * 16))
        p1 = (int((x + np.cos(ang) * ln / 2) * 16), int((y + np.sin(ang) * ln / 2) * 16))
        cv2.line(t, p0, p1, (0.85 * b, 0.97 * b, 1.05 * b), 1, cv2.LINE_AA, 4)
    return t


def stubble_wall_texture(rng: np.random.Generator, width: int, height: int, stems_per_px: float) -> np.ndarray:
    """Cut stubble seen from the side: pale stems with dark gaps, no ears; (height, width, 3) float32."""
    tex = np.empty((height, width, 3), np.float32)
    v = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None]
    tex[:] = ((0.7 - 0.25 * v) * (1 + 0.2 * (value_noise(rng, (height, width), 4) - 0.5)))[..., None]
    n = max(1, int(width * stems_per_px))
    for _ in range(n):
        x = rng.random() * width
        b = float(rng.uniform(0.9, 1.35))
        t = rng.normal(0, 0.15) * height
        for dx in (-width, 0, width):
            cv2.line(tex, (int((x + dx) * 16), 0), (int((x + dx + t) * 16), int((height - 1) * 16)),
                     (0.8 * b, 0.95 * b, 1.05 * b), 1, cv2.LINE_AA, 4)
    return tex
