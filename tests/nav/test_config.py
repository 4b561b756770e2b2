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
])
def test_errors_name_the_key(tmp_path, text, needle):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(NavConfigError) as exc:
        load_nav_config(p)
    assert needle in str(exc.value) and "\n" not in str(exc.value)


def test_dataclass_defaults_are_the_packaged_profile():
    """NavConfig() built in code and the packaged nav_default.toml are one default, not two."""
    from dataclasses import asdict

    from wheatnav.nav.config import NavConfig, load_nav_config

    built, packaged = asdict(NavConfig()), asdict(load_nav_config())
    diff = {(s, k): (v, packaged[s][k]) for s, sec in built.items() for k, v in sec.items() if packaged[s][k] != v}
    assert diff == {}
