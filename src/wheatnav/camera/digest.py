"""A cheap content digest of a camera frame, for the navigator's frozen-camera check.

A hung camera (a phone camera app that stopped, a driver re-delivering its last buffer) keeps
sending the same bytes; a working sensor never does: its noise changes some of the sampled
pixels on every frame. Comparing digests of consecutive frames tells the two apart without the
navigator doing image work. A uniform frame (lens covered, fully saturated) has no noise
either, and is equally a camera that cannot see.
"""

from __future__ import annotations

import hashlib

import numpy as np

SAMPLE_ROWS = 48
SAMPLE_COLS = 64


def frame_digest(image: np.ndarray) -> int:
    """64-bit digest of a strided sample of ``image`` (about 48 x 64 pixels, every channel).

    Parameters
    ----------
    image : ndarray, shape (rows, cols) or (rows, cols, channels), any dtype
        The frame as delivered (not modified).

    Returns
    -------
    int
        Equal for bit-identical frames; different frames collide with probability ~2**-64
        when they differ in a sampled pixel. About 10 us at 640x480.
    """
    a = np.asarray(image)
    if a.ndim < 2 or a.shape[0] == 0 or a.shape[1] == 0:
        raise ValueError(f"image shape {a.shape}: expected (rows, cols[, channels]) with rows, cols > 0")
    sr = max(1, a.shape[0] // SAMPLE_ROWS)
    sc = max(1, a.shape[1] // SAMPLE_COLS)
    sample = np.ascontiguousarray(a[::sr, ::sc])
    h = hashlib.blake2b(sample.tobytes(), digest_size=8)
    h.update(repr((a.shape, a.dtype.str)).encode())
    return int.from_bytes(h.digest(), "little")
