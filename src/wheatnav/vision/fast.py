"""Fast path of the pipeline: the same outputs as the stage-by-stage reference, fewer passes.

`observe()` runs these; each function here returns exactly (bit for bit) what the reference
chain of `wheatnav.vision.stages` calls returns for the same input, which
`tests/vision/test_equivalence.py` checks. Everything that depends only on the camera, the
image shape and the profile is built once and cached.
"""

from __future__ import annotations

from functools import lru_cache

import cv2
import numpy as np

from wheatnav.vision import _kernels, stages


@lru_cache(maxsize=64)
def _line_plan(limits_key: bytes, rows: int, tilt_deg: float):
    # bands of equal minimum length and the vertical segments of each band's line kernels
    limits = np.frombuffer(limits_key, np.int32)
    change = (np.flatnonzero(limits[1:] != limits[:-1]) + 1).tolist()
    starts, ends = [0, *change], [*change, rows]
    r0s, r1s, cs, band_k, kern_s, segs = [], [], [], [0], [0], []
    pad_r = pad_c = 0
    for r0, r1 in zip(starts, ends, strict=True):
        L = int(limits[r0])
        if L < 1:
            raise ValueError(f"length_px={L!r}: must be >= 1")
        if L == 1:
            kernels = (np.ones((1, 1), np.uint8),)
        else:
            kernels = stages.line_kernels(L | 1, float(tilt_deg))
        c = kernels[0].shape[0] // 2
        for k in kernels:
            half = k.shape[1] // 2
            for col in range(k.shape[1]):
                on = np.flatnonzero(k[:, col])
                if on.size == 0:
                    continue
                if on[-1] - on[0] + 1 != on.size:
                    raise AssertionError("line kernel column is not one run")
                segs.append((col - half, int(on[0]) - c, int(on[-1]) - c))
            kern_s.append(len(segs))
            pad_c = max(pad_c, half)
        band_k.append(len(kern_s) - 1)
        r0s.append(r0)
        r1s.append(r1)
        cs.append(c)
        pad_r = max(pad_r, 2 * c)
    i64 = np.int64
    plan = (max(pad_r, 1), max(pad_c, 1), np.asarray(r0s, i64), np.asarray(r1s, i64), np.asarray(cs, i64),
            np.asarray(band_k, i64), np.asarray(kern_s, i64), np.asarray(segs, i64).reshape(-1, 3))
    for a in plan[2:]:
        a.setflags(write=False)
    return plan


def banded_vertical_lines(binary: np.ndarray, limits_px: np.ndarray, tilt_deg: float,
                          gap_px: int = 0) -> np.ndarray:
    """`stages.banded_vertical_lines` of a {0, 255} mask: one compiled pass instead of one
    OpenCV opening per band and tilt (the reference itself where the kernel does not apply:
    bridged gaps, or runs of 255 rows and more)."""
    limits = np.ascontiguousarray(limits_px, dtype=np.int32)
    if gap_px >= 1 or limits.shape != (binary.shape[0],) or limits.size == 0 or limits.max() >= 255 \
            or limits.min() < 1 or binary.shape[1] < 1:
        return stages.banded_vertical_lines(binary, limits_px, tilt_deg, gap_px)
    pad_r, pad_c, r0, r1, c, band_k, kern_s, segs = _line_plan(limits.tobytes(), binary.shape[0], float(tilt_deg))
    mpad = cv2.copyMakeBorder(binary, pad_r, pad_r, pad_c, pad_c, cv2.BORDER_REPLICATE)
    out = np.empty_like(binary)
    _kernels.line_openings(mpad, pad_r, pad_c, r0, r1, c, band_k, kern_s, segs, out)
    return out
