"""Hand-built test scenes with exact geometry (ray-cast boxes), shared by the vision tests."""

from __future__ import annotations

import numpy as np

from wheatnav.camera import CameraModel


def box_mask(cam: CameraModel, boxes) -> np.ndarray:
    """Mask (H, W) uint8: 255 where the line of sight meets one of the boxes before the ground.

    boxes: iterable of (x0, x1, y0, y1, height_m) in the vehicle frame (x forward, y left).
    """
    d = cam.pixel_rays(None).astype(np.float64)
    c = cam.position_world(None)
    hit = np.zeros(d.shape[:2], bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for x0, x1, y0, y1, h in boxes:
            lo = np.array([x0, y0, 0.0])
            hi = np.array([x1, y1, h])
            t1 = (lo - c) / d
            t2 = (hi - c) / d
            tn = np.nanmax(np.minimum(t1, t2), axis=-1)
            tf = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit |= (tn <= tf) & (tf > 0)
    return np.where(hit, 255, 0).astype(np.uint8)


def stand_image(cam: CameraModel, boxes, seed: int = 0, soil=(95, 125, 160), straw=True, stubble=True):
    """A BGR frame: soil, sky, the boxes filled with vertical stalk stripes, optional straw/stubble."""
    rng = np.random.default_rng(seed)
    H, W = cam.height, cam.width
    img = np.empty((H, W, 3), np.uint8)
    img[:] = soil
    img = np.clip(img + rng.normal(0, 6, img.shape), 0, 255).astype(np.uint8)
    hz = int(max(0, min(H, np.floor(cam.horizon_row()))))
    img[:hz] = (225, 200, 170)
    m = box_mask(cam, boxes)
    cols = np.arange(W)
    stripe = np.where((cols % 3) < 2, 1.0, 0.55)[None, :, None]
    wheat = np.array([55, 175, 220], float)[None, None, :] * stripe
    img = np.where(m[..., None] > 0, wheat.astype(np.uint8).repeat(H, 0), img)
    gt = m.copy()
    if straw:
        for r in range(H - 90, H - 40, 7):
            img[r : r + 2, 20 : W // 3] = (60, 170, 215)
    if stubble:
        for c in range(10, W // 3, 6):
            img[H - 30 : H - 24, c] = (60, 170, 215)
    return img, gt


def iou(a: np.ndarray, b: np.ndarray) -> float:
    a, b = a > 0, b > 0
    u = (a | b).sum()
    return float((a & b).sum() / u) if u else 1.0
