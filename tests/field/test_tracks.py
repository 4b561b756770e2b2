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


def test_load_track_skips_rows_that_are_no_position_and_names_a_binary_file(tmp_path):
    from wheatnav.field.tracks import load_track

    head = "lon,lat,time,speed_kmh,heading_deg,alt,device_id,label\n"
    good = [f"112.66{i:02d},33.1277,2021/06/06 00:27:{i:02d},4.0,90,,DEV,1\n" for i in range(10)]
    # a junk row with an infinite longitude and year 3 sorted first and became the track's origin:
    # the whole track failed with "origin 2.0, inf is not a WGS84 position"
    junk = ["inf,2,3,4,5,,DEV,1\n", "112.66,nan,2021/06/06 00:28:00,4,90,,DEV,1\n",
            "200.0,33.1,2021/06/06 00:28:01,4,90,,DEV,1\n", "112.66,33.1,2021/06/06 00:28:02,nan,90,,DEV,1\n"]
    p = tmp_path / "t.csv"
    p.write_text(head + "".join(good[:5] + junk + good[5:]))
    tr = load_track(p)
    assert len(tr.t_s) == 10 and tr.t_s[-1] == pytest.approx(9.0)
    assert np.isfinite(tr.xy).all() and np.abs(tr.xy[:, 1]).max() < 1.0  # same latitude: y ~ 0 m
    b = tmp_path / "bin.csv"
    b.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ValueError, match=r"bin\.csv: not a UTF-8 CSV track"):
        load_track(b)
