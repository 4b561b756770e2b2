"""Navigation config: packaged defaults, user files, one-line errors."""

import pytest

from wheatnav.nav.config import NavConfigError, load_nav_config


def test_packaged_defaults():
    cfg = load_nav_config()
    assert cfg.steering.controller == "edge"
    assert cfg.drive.overlap_m == pytest.approx(0.10)
    assert cfg.eof.confirm_frames >= 1


def test_user_file_and_overrides(tmp_path):
    p = tmp_path / "nav.toml"
    p.write_text('[steering]\ncontroller = "centroid"\n[drive]\nspeed_mps = 0.4\n')
    cfg = load_nav_config(p, {"edge.lookahead_m": 2.0})
    assert cfg.steering.controller == "centroid"
    assert cfg.drive.speed_mps == pytest.approx(0.4)
    assert cfg.edge.lookahead_m == pytest.approx(2.0)
    assert cfg.to_dict()["drive"]["speed_mps"] == pytest.approx(0.4)


@pytest.mark.parametrize("text,needle", [
    ("[drive]\nspeedy = 1\n", "drive.speedy"),
    ("[nope]\nx = 1\n", "[nope]"),
    ('[drive]\nspeed_mps = "fast"\n', "drive.speed_mps"),
    ('[steering]\ncontroller = "pid"\n', "steering.controller"),
    ("[drive]\nspeed_mps = 9.0\n", "drive.speed_mps"),
    ("not toml [", "not a valid TOML"),
    ("[edge]\nfilter_alpha = 7.0\n", "edge.filter_alpha = 7.0: must be in (0, 1]"),
    ("[edge]\nrelock_frames = -3\n", "edge.relock_frames = -3: must be >= 0"),
    ("[map]\nedge_gate_m = -0.25\n", "map.edge_gate_m = -0.25: must be >= 0"),
    ("[safety]\nno_crop_timeout_s = -6.0\n", "safety.no_crop_timeout_s = -6.0: must be >= 0"),
])
def test_errors_name_the_key(tmp_path, text, needle):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(NavConfigError) as exc:
        load_nav_config(p)
    # one line that names the file, then the key and what is wrong (range checks included)
    assert needle in str(exc.value) and "\n" not in str(exc.value)
    assert str(exc.value).startswith(f"{p}: ")


def test_signed_keys_may_be_negative(tmp_path):
    p = tmp_path / "nav.toml"
    p.write_text("[centroid]\nsetpoint = -0.2\n[eof]\nleftover_margin_m = -1.0\n")
    cfg = load_nav_config(p)
    assert (cfg.centroid.setpoint, cfg.eof.leftover_margin_m) == (-0.2, -1.0)
    with pytest.raises(NavConfigError, match="override: nav config edge.hold_s = -1.5: must be >= 0"):
        load_nav_config(None, {"edge.hold_s": -1.5})


def test_dataclass_defaults_are_the_packaged_profile():
    """NavConfig() built in code and the packaged nav_default.toml are one default, not two."""
    from dataclasses import asdict

    from wheatnav.nav.config import NavConfig, load_nav_config

    built, packaged = asdict(NavConfig()), asdict(load_nav_config())
    diff = {(s, k): (v, packaged[s][k]) for s, sec in built.items() for k, v in sec.items() if packaged[s][k] != v}
    assert diff == {}
