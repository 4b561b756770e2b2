import json

import cv2
import numpy as np
import pytest

from wheatnav.cli.main import main

SMALL_TOML = """
seed = 5
[field]
length_m = 6.0
width_m = 5.0
neighbour_depth_m = 1.5
[weeds]
patches = 1
[camera]
width = 320
height = 240
"""


@pytest.fixture()
def scenario_file(tmp_path):
    p = tmp_path / "small.toml"
    p.write_text(SMALL_TOML)
    return p


def test_render_writes_labelled_frames_deterministically(tmp_path, scenario_file, capsys):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        assert main(["render", "--scenario", str(scenario_file), "--out", str(out), "--count", "3",
                     "--quiet"]) == 0
    names = sorted(p.name for p in a.iterdir())
    assert names == sorted(p.name for p in b.iterdir())
    assert len([n for n in names if n.endswith("_mask.png")]) == 3
    for n in names:
        assert (a / n).read_bytes() == (b / n).read_bytes(), n
    js = sorted(a.glob("0*.json"))[0]
    lab = json.loads(js.read_text())
    for key in ("crop_front_distance_m", "field_end_distance_m", "edge_lateral_m", "camera", "pose", "time"):
        assert key in lab
    assert lab["camera"]["width"] == 320
    img = cv2.imread(str(js.with_suffix(".jpg")))
    mask = cv2.imread(str(a / (js.stem + "_mask.png")), cv2.IMREAD_UNCHANGED)
    assert img.shape == (240, 320, 3) and mask.shape == (240, 320)
    assert set(np.unique(mask)) <= {0, 255}
    assert abs((mask > 0).mean() - lab["crop_fraction"]) < 1e-9
    # another seed gives other pixels
    c = tmp_path / "c"
    assert main(["render", "--scenario", str(scenario_file), "--out", str(c), "--count", "1",
                 "--seed", "6", "--quiet"]) == 0
    first = sorted(c.glob("*.jpg"))[0].name
    assert (c / first).read_bytes() != (a / first).read_bytes()


@pytest.mark.parametrize("text,needle", [
    ("[field]\nwidht_m = 3\n", "field.widht_m"),
    ("[camera]\npitch_deg = 95\n", "[-10.0, 80.0]"),
    ("[sun]\ntime = 12\n", "sun.time"),
])
def test_bad_scenario_one_line_nothing_written(tmp_path, capsys, text, needle):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    out = tmp_path / "out"
    assert main(["render", "--scenario", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err
    assert not out.exists()


def test_bad_set_and_preset_nothing_written(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["render", "--out", str(out), "--set", "soil.similarity=7"]) == 2
    assert "soil.similarity" in capsys.readouterr().err
    assert main(["render", "--out", str(out), "--preset", "snow"]) == 2
    assert "snow" in capsys.readouterr().err
    assert main(["render", "--out", str(out), "--time", "25:61"]) == 2
    assert "sun.time" in capsys.readouterr().err
    assert not out.exists()
    assert main(["render", "--list-presets"]) == 0
    assert "similar-soil" in capsys.readouterr().out


def test_every_preset_is_a_valid_scenario_and_changes_it():
    from wheatnav.sim.dataset import PRESETS
    from wheatnav.sim.scenario import load_scenario

    base = load_scenario()
    for name, ov in PRESETS.items():
        scn = load_scenario(overrides=ov)
        assert scn != base, name


def test_jpg_frames_are_the_cameras_own_jpeg(tmp_path, scenario_file):
    out = tmp_path / "j"
    assert main(["render", "--scenario", str(scenario_file), "--out", str(out), "--count", "1",
                 "--quiet"]) == 0
    f = sorted(out.glob("*.jpg"))[0]
    # decoding the stored file gives the renderer's image exactly (no second compression)
    from wheatnav.sim.dataset import plan_frames
    from wheatnav.sim.render import Renderer
    from wheatnav.sim.scenario import load_scenario
    from wheatnav.sim.world import World

    scn = load_scenario(scenario_file)
    w = World.from_scenario(scn)
    fr = plan_frames(w, 1, scn.seed)[0]
    res = Renderer(w, scn).render(fr.pose, frame_index=0)
    assert f.read_bytes() == res.jpeg
    assert np.array_equal(cv2.imread(str(f)), res.image)
