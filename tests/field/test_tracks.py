"""Harvester tracks: classifier, field inference, filter replay (synthetic + real data)."""

from pathlib import Path

import numpy as np
import pytest

from wheatnav.field.tracks import Track, analyse_track, classify, infer_fields, scores

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "gnss-tracks" / "wheat-harvesters-2021"


def _synthetic():
    """Road 300 m east at 15 km/h, then a 60 x 40 m field combed in 2.5 m swaths at 4 km/h."""
    pts, lab, spd, hdg = [], [], [], []
    for x in np.arange(-300.0, 0.0, 8.3):
        pts.append((x, -20.0)); lab.append(0); spd.append(15.0); hdg.append(90.0)  # noqa: E702
    for k, y in enumerate(np.arange(0.0, 40.0, 2.5)):
        xs = np.arange(0.0, 60.0, 2.2)
        for x in xs if k % 2 == 0 else xs[::-1]:
            pts.append((x, y)); lab.append(1); spd.append(4.0); hdg.append(90.0 if k % 2 == 0 else 270.0)  # noqa: E702
    xy = np.asarray(pts)
    n = len(xy)
    t = np.arange(n) * 2.0
    return Track("synthetic", t, np.zeros(n), np.zeros(n), np.asarray(spd), np.asarray(hdg), np.asarray(lab), xy)


def test_synthetic_split_and_field():
    tr = _synthetic()
    pred = classify(tr)
    s = scores(pred, tr.label)
    assert s["accuracy"] > 0.95 and s["f1_road"] > 0.9
    fields = infer_fields(tr.xy, pred)
    assert len(fields) == 1
    # Track lines span 57.2 x 37.5 m; the cutter adds half a 2.5 m swath each side.
    assert fields[0].area_m2 == pytest.approx((57.2 + 2.5) * (37.5 + 2.5), rel=0.05)


def test_real_track_field_count_and_area_match_labels():
    if not DATA.is_dir():
        pytest.fail(f"real data missing at {DATA}")
    row = analyse_track(DATA / "wheat_2_harvestor_29.csv", replay_points=800)
    assert row["f1_field"] > 0.9
    assert row["fields"] == row["label_fields"] == 5
    assert row["worked_area_ha"] == pytest.approx(row["label_area_ha"], rel=0.15)
    assert row["outages"] >= 5 and row["outage_err_median_m"] < 15.0
