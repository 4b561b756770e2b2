"""The shadow test: stalks are a texture in the picture, not only long runs in the colour mask.

A cast shadow on bare soil (the harvester's own, a tree's) is dark and, in the HSV plane, as
"deep gold" as shaded wheat: darkening a colour keeps its saturation and lowers its value, so
the crop-versus-soil score takes it for crop. A uniform patch of the colour mask holds vertical
runs of any length, so the vertical-line stage takes it for stalks too, and the stand region
grows over it. What a shadow lacks is the stand's texture: the side of a stand is lit stems with
dark gaps between them, horizontal brightness steps of tens of percent of the brightness at any
light level, while soil, lit or shaded, varies by a few percent from pixel to pixel (and in a
shadow lit only by the diffuse sky its crumbs cast no small shadows of their own). The test is
relative (steps divided by the local brightness), so it does not depend on exposure or on how
deep the shadow is.
"""

from __future__ import annotations

import cv2
import numpy as np


def relative_contrast(value: np.ndarray, window_px: int) -> np.ndarray:
    """Local horizontal contrast of vertical texture, the stalk texture's measure.

    The brightness is first averaged along each column over ``window_px`` rows (stalks are
    vertical: their steps survive, sensor noise and isotropic soil grain average out); then
    the mean step ``|u(c+1) - u(c)|`` of that column average ``u`` over a ``window_px`` x
    ``window_px`` box is divided by the box's mean ``v``: 0 on a uniform surface and on
    horizontal stripes, 0.2 for vertical stripes whose brightness alternates by 20 % of the
    mean from column to column (one-pixel stems at the working resolution). The last column
    takes its neighbour's step.

    Parameters
    ----------
    value : ndarray, (rows, cols) uint8
        Brightness (e.g. HSV value) of the working image.
    window_px : int
        Box side, working pixels (odd; even values are rounded up).

    Returns
    -------
    ndarray, (rows, cols) float32, >= 0; 0 where the box is black.
    """
    if value.ndim != 2 or value.dtype != np.uint8 or value.size == 0:
        raise ValueError(f"value: expected a non-empty (rows, cols) uint8 array, got {value.shape} {value.dtype}")
    if int(window_px) < 1:
        raise ValueError(f"window_px={window_px}: must be >= 1")
    num, den, k = _box_sums(value, window_px)
    out = np.zeros(value.shape, np.float32)
    np.divide(num, den * np.float32(k), out=out, where=den > 0)
    return out


def _box_sums(value: np.ndarray, window_px: int):
    # integer column sums (exact), their forward steps, then box sums of steps and of the
    # brightness: relative contrast = step_sum / (k * value_sum) (the column sum is k x the
    # column mean), so the gate is one multiply and compare, no division
    k = int(window_px) | 1
    col = cv2.boxFilter(value, cv2.CV_16U, (1, k), normalize=False, borderType=cv2.BORDER_REFLECT)
    step = np.empty_like(col)
    if col.shape[1] >= 2:
        # forward steps: a central difference is blind to one-pixel stems (period 2)
        step[:, :-1] = cv2.absdiff(col[:, 1:], col[:, :-1])
        step[:, -1] = step[:, -2]
    else:
        step[:] = 0
    num = cv2.boxFilter(step, cv2.CV_32F, (k, k), normalize=False, borderType=cv2.BORDER_REFLECT)
    den = cv2.boxFilter(value, cv2.CV_32F, (k, k), normalize=False, borderType=cv2.BORDER_REFLECT)
    return num, den, k


def textured_stalks(stalks: np.ndarray, value: np.ndarray, min_contrast: float, window_px: int) -> np.ndarray:
    """Stalk pixels that lie in a stalk texture: `relative_contrast` >= ``min_contrast``.

    Parameters
    ----------
    stalks : ndarray, (rows, cols) uint8 {0, 255}
        The vertical-line stage's stalk pixels.
    value : ndarray, (rows, cols) uint8
        Brightness of the same working image.
    min_contrast : float
        Least relative contrast of a stalk pixel's neighbourhood, [0, 1]; 0 keeps every pixel.
    window_px : int
        Box side of `relative_contrast`, working pixels.

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255}: ``stalks`` itself when ``min_contrast`` is 0 or
    nothing is removed, else a new array.
    """
    if stalks.shape != value.shape:
        raise ValueError(f"stalks {stalks.shape} and value {value.shape} differ in shape")
    if not 0.0 <= float(min_contrast) <= 1.0:
        raise ValueError(f"min_contrast={min_contrast}: must be in [0, 1]")
    if min_contrast <= 0 or not cv2.countNonZero(stalks):
        return stalks
    if value.ndim != 2 or value.dtype != np.uint8:
        raise ValueError(f"value: expected a (rows, cols) uint8 array, got {value.shape} {value.dtype}")
    if int(window_px) < 1:
        raise ValueError(f"window_px={window_px}: must be >= 1")
    num, den, k = _box_sums(value, window_px)
    textured = cv2.compare(num, den * np.float32(min_contrast * k), cv2.CMP_GE)
    out = cv2.bitwise_and(stalks, textured)
    return stalks if cv2.countNonZero(out) == cv2.countNonZero(stalks) else out


def texture_map(value: np.ndarray, min_contrast: float, window_px: int) -> np.ndarray:
    """Where the frame has stalk texture: `relative_contrast` >= ``min_contrast``, every pixel.

    The gate of `textured_stalks` (the same integer box sums and float32 comparison) for the
    whole image: ``textured_stalks(stalks, value, c, w)`` equals
    ``cv2.bitwise_and(stalks, texture_map(value, c, w))`` for ``c > 0``.

    Parameters
    ----------
    value : ndarray, (rows, cols) uint8
        Brightness of the working image.
    min_contrast : float
        Least relative contrast, [0, 1].
    window_px : int
        Box side of `relative_contrast`, working pixels.

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255}.
    """
    if value.ndim != 2 or value.dtype != np.uint8 or value.size == 0:
        raise ValueError(f"value: expected a non-empty (rows, cols) uint8 array, got {value.shape} {value.dtype}")
    if not 0.0 <= float(min_contrast) <= 1.0:
        raise ValueError(f"min_contrast={min_contrast}: must be in [0, 1]")
    if int(window_px) < 1:
        raise ValueError(f"window_px={window_px}: must be >= 1")
    num, den, k = _box_sums(value, window_px)
    return cv2.compare(num, den * np.float32(min_contrast * k), cv2.CMP_GE)


def weak_region_stalks(labels: np.ndarray, seeds: np.ndarray, area: np.ndarray, stalks: np.ndarray,
                       keep: np.ndarray, min_fraction: float, min_area_px: float) -> np.ndarray | None:
    """The stalks of regions too poor in stalks to be a stand as a whole, or None.

    A region of the colour mask below the stand's share of stalk pixels (`stand_region`'s
    ``min_seed_fraction``) is mostly ground (a shadow, lit soil), but it may hold a thin
    strip of standing crop that the closing joined to it (a remnant left between two runs).
    Such a region keeps only its stalk pixels, widened by one pixel, when at least
    ``min_fraction`` of it are stalk pixels; the rest of it is dropped.

    Parameters
    ----------
    labels : ndarray, (rows, cols) int32
        Region labels (0 = background), as from ``cv2.connectedComponentsWithStats``.
    seeds, area : ndarray, (n,) float64
        Stalk pixels (counted in whole pixels) and area of each region.
    stalks : ndarray, (rows, cols) uint8
        Stalk coverage on the label grid (> 0 = stalk).
    keep : ndarray, (n,) bool
        Regions kept whole.
    min_fraction : float
        Least share of stalk pixels of a region whose stalks are kept, [0, 1].
    min_area_px : float
        Regions smaller than this are not kept at all.

    Returns
    -------
    ndarray, (rows, cols) uint8 {0, 255} or None when no region qualifies.
    """
    weak = (seeds >= np.maximum(1.0, min_fraction * area)) & (area >= min_area_px) & ~keep
    weak[0] = False
    if not weak.any():
        return None
    on = cv2.threshold(stalks, 0, 255, cv2.THRESH_BINARY)[1]
    on = cv2.dilate(on, cv2.getStructuringElement(cv2.MORPH_RECT, (3, 3)))
    return cv2.bitwise_and(np.take(np.where(weak, 255, 0).astype(np.uint8), labels), on)
