import tomllib
from pathlib import Path

import pytest

from wheatnav.sim import scenario as S
from wheatnav.sim.scenario import ScenarioError, load_scenario

ROOT = Path(__file__).resolve().parents[2]


def test_defaults_and_attributes():
    scn = load_scenario()
    assert scn.field.length_m == 20.0 and scn.field.width_m == 12.0
    assert scn.sun.time == "10:30" and scn.seed == 1
    cam = scn.camera_model()
    assert (cam.height_m, cam.pitch_deg, cam.yaw_deg, cam.hfov_deg) == (1.4, 30.0, 0.0, 70.0)
    assert (cam.width, cam.height, cam.forward_m, cam.left_m) == (640, 480, 0.5, 0.0)
    for sec in ("field", "crop", "soil", "weeds", "stubble", "sun", "camera", "effects", "vehicle", "nav", "gps"):
        assert isinstance(scn.to_dict()[sec], dict)
    assert scn.vehicle.length_m > 0 and scn.vehicle.width_m > 0


def test_overrides_and_with_overrides_are_validated_copies():
    scn = load_scenario(overrides={"sun.time": "12:00", "seed": 3})
    assert scn.sun.time == "12:00" and scn.seed == 3
    s2 = scn.with_overrides({"field.gap_m": 3.5})
    assert s2.field.gap_m == 3.5 and scn.field.gap_m == 2.0
    assert load_scenario(overrides={"seed": 3, "sun.time": "12:00"}) == scn
    with pytest.raises(ScenarioError):
        scn.with_overrides({"field.gap_m": 99})


@pytest.mark.parametrize("text,key,must", [
    ("[field]\nlenght_m = 3\n", "field.lenght_m", "unknown"),
    ("[field]\nlength_m = 1000\n", "field.length_m", "[2.0, 400.0]"),
    ("[field]\nlength_m = 'long'\n", "field.length_m", "float in"),
    ("[sun]\ntime = '9am'\n", "sun.time", "HH:MM"),
    ("[field]\nneighbour_north = 'forest'\n", "field.neighbour_north", "one of"),
    ("[camera]\nwidth = 640.5\n", "camera.width", "int in"),
    ("[effects]\nauto_exposure = 1\n", "effects.auto_exposure", "bool"),
    ("seed = -1\n", "seed", "[0, 2147483647]"),
    ("[cropp]\nx = 1\n", "cropp", "unknown scenario section"),
])
def test_bad_file_gives_one_line_naming_key_and_range(tmp_path, text, key, must):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ScenarioError) as ei:
        load_scenario(p)
    msg = str(ei.value)
    assert "\n" not in msg
    assert key in msg and must in msg


def test_cross_key_range():
    with pytest.raises(ScenarioError, match="crop.height_min_m"):
        load_scenario(overrides={"crop.height_min_m": 1.2, "crop.height_max_m": 1.0})


def test_not_toml(tmp_path):
    p = tmp_path / "x.toml"
    p.write_text("[field\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(p)


def test_packaged_default_file_and_docs_match_schema():
    packaged = ROOT / "src" / "wheatnav" / "data" / "scenario_default.toml"
    assert packaged.read_text() == S.default_toml_text(), "run: python -m wheatnav.sim.scenario"
    doc = (ROOT / "docs" / "scenario.md").read_text()
    assert doc == S.docs_markdown(), "run: python -m wheatnav.sim.scenario"
    flat = {}
    for k, v in tomllib.loads(packaged.read_text()).items():
        if isinstance(v, dict):
            flat.update({f"{k}.{k2}": v2 for k2, v2 in v.items()})
        else:
            flat[k] = v
    assert set(flat) == {(k.section + "." if k.section else "") + k.name for k in S.SCHEMA}
    for k in S.SCHEMA:  # every default is itself valid
        S._check((k.section + "." if k.section else "") + k.name, k.default)
        assert k.doc and (k.type not in ("float", "int") or k.range[0] <= k.default <= k.range[1])


def test_parse_override():
    assert S.parse_override("soil.similarity=0.9") == ("soil.similarity", 0.9)
    assert S.parse_override("sun.time=12:30") == ("sun.time", "12:30")
    assert S.parse_override("stubble.windrows=false") == ("stubble.windrows", False)
    with pytest.raises(ScenarioError, match="key=value"):
        S.parse_override("soil.similarity")
    with pytest.raises(ScenarioError, match="unknown"):
        S.parse_override("soil.colour=3")
