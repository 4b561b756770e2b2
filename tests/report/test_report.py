"""Report writer: coverage classes with exact counts, plots, a full report folder."""

import json

import numpy as np
import pytest

from wheatnav.report.html import (
    COLOURS,
    coverage_classes,
    coverage_image,
    line_plot_png,
    three_panel,
    write_report,
)
from wheatnav.sim.world import GridGeometry


def test_coverage_classes_exact_counts():
    init = np.zeros((4, 5), bool)
    init[1:3, 1:4] = True  # 6 crop cells
    standing = np.zeros_like(init)
    standing[1, 1] = True  # one missed
    cut = np.zeros((4, 5), np.uint8)
    cut[1:3, 2:4] = 1
    cut[2, 3] = 2  # one cut twice
    cut[2, 1] = 1
    field = np.zeros_like(init)
    field[0:4, 0:5] = True
    cls = coverage_classes(init, standing, cut, field)
    assert (cls == 4).sum() == 1 and (cls == 3).sum() == 1 and (cls == 2).sum() == 4
    assert (cls == 1).sum() == 20 - 6
    with pytest.raises(ValueError):
        coverage_classes(init, standing, cut[:3], field)


def test_coverage_image_colours_and_orientation():
    cls = np.zeros((100, 200), np.uint8)
    cls[:50] = 2  # southern half harvested
    cls[50:] = 4  # northern half missed
    geo = GridGeometry(0.0, 0.0, 0.1, 100, 200)
    img = coverage_image(cls, geo, px_per_m=10.0)
    assert img.shape == (100, 200, 3)
    assert tuple(img[10, 100]) == COLOURS["missed"]  # north is up
    assert tuple(img[90, 100]) == COLOURS["harvested"]


def test_line_plot_draws_the_series():
    x = np.linspace(0, 10, 50)
    img = line_plot_png([(x, np.sin(x), (255, 0, 0), "sin")], title="t", xlabel="s", ylabel="v",
                        size=(400, 200))
    assert img.shape == (200, 400, 3)
    blue = (img[:, :, 0] > 200) & (img[:, :, 1] < 120) & (img[:, :, 2] < 120)
    assert blue.sum() > 100
    empty = line_plot_png([], title="t", xlabel="s", ylabel="v", size=(200, 100))
    assert empty.shape == (100, 200, 3)


def test_three_panel_layout():
    a = np.zeros((60, 80, 3), np.uint8)
    m = np.full((60, 80), 255, np.uint8)
    img = three_panel(a, m, None, caption="x")
    assert img.shape == (60 + 22, 3 * 80 + 8, 3)


def test_report_folder_from_a_short_run(tmp_path):
    from wheatnav.sim.harness import simulate
    from wheatnav.sim.scenario import load_scenario

    scn = load_scenario(None, {"field.length_m": 6.0, "field.width_m": 4.0, "field.neighbour_depth_m": 2.0})
    res = simulate(scn, observer="truth", stop_after_runs=2)
    index = write_report(tmp_path / "rep", res)
    html = index.read_text()
    for name in ("coverage.png", "steering.png", "lateral_error.png"):
        assert (tmp_path / "rep" / name).stat().st_size > 1000
        assert name in html
    m = json.loads((tmp_path / "rep" / "metrics.json").read_text())
    for key in ("harvested_fraction", "missed_area_m2", "double_cut_fraction", "lateral_error_rms_cm",
                "lateral_error_max_cm", "end_of_field_errors_m", "false_end_of_field", "boundary_violations",
                "laps", "turns", "sim_time_s", "wall_time_s"):
        assert key in m
    assert m["turns"] == 2 and len(m["end_of_field_errors_m"]) == 2
    ev = json.loads((tmp_path / "rep" / "events.json").read_text())
    assert [t["to"] for t in ev["transitions"][:4]] == ["follow", "end_of_field", "turn_right", "follow"]
    assert not list((tmp_path / "rep").glob(".*.tmp"))  # atomic writes leave no temp files
