"""`crop_green_sample` (opt-in; off in the default profile since session 8's matrix): `stages.green_among_crop` takes its
statistics from every 2nd row group and column, and still decides every pixel."""

from dataclasses import replace

import cv2
import numpy as np

from wheatnav.vision import fast, stages
from wheatnav.vision.profile import load_profile


def _stand(rows=96, cols=100):
    # a stand of ripe columns (hue 33 deg) with green ones (75 deg): every odd column, and
    # every 10th even one, i.e. 60 % of all columns but 20 % of the even (sampled) ones
    hue = np.full((rows, cols), round(33 * 256 / 360), np.uint8)
    x = np.arange(cols)
    green = (x % 2 == 1) | (x % 10 == 0)
    hue[:, green] = round(75 * 256 / 360)
    hsv = cv2.merge([hue, np.full_like(hue, 200), np.full_like(hue, 200)])
    return cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR_FULL), np.full((rows, cols), 255, np.uint8), green


def test_the_sample_step_where_the_green_statistics_are_sampled():
    params = replace(load_profile(None).colour, crop_green_sample=True)
    assert not load_profile(None).colour.crop_green_sample          # the default: every pixel
    assert stages.green_sample_step(240, 320, load_profile(None).colour) == 1
    assert stages.green_sample_step(240, 320, params) == 2
    assert stages.green_sample_step(80, 100, params) == 1          # small images: every pixel
    assert stages.green_sample_step(240, 320, replace(params, crop_green_sample=False)) == 1


def test_statistics_from_the_sample_decision_at_every_pixel():
    work, region, green = _stand()
    base = load_profile(None).colour
    # sampled: the even columns are 80 % ripe, so the band's median is the ripe hue and every
    # green column is dropped, the odd (unsampled) ones too
    on = replace(base, crop_green_sample=True)
    got = stages.green_among_crop(work, region, on)
    assert got is not None
    assert np.count_nonzero(got) == 96 * int(green.sum()) == 96 * 60
    assert np.array_equal(got[0] > 0, green)
    assert np.array_equal(fast.green_among_crop(work, region, on), got)
    assert np.array_equal(fast.drop_green_among_crop(work, region, on), stages.drop_green(region, got))
    # every pixel counted: 60 % of the stand is green, the median is green, nothing lies above it
    off = replace(base, crop_green_sample=False)
    assert stages.green_among_crop(work, region, off) is None
    assert fast.green_among_crop(work, region, off) is None
