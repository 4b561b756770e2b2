import pytest

from wheatnav.vision import Profile, ProfileError, load_profile, profile_from_dict, profile_to_dict


def test_default_loads_and_round_trips():
    p = load_profile()
    assert p.lines.tilt_deg == 5.0
    assert profile_from_dict(profile_to_dict(p), name=p.name) == p


def test_dataclass_defaults_are_the_embedded_default_profile():
    # one source of truth: a profile file that sets nothing is the default profile
    assert Profile(name="default") == load_profile()


def test_partial_profile_takes_defaults(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("[colour]\nhue_min_deg = 350.0\nhue_max_deg = 40\n")
    p = load_profile(f)
    assert p.colour.hue_min_deg == 350.0 and p.colour.hue_max_deg == 40.0
    assert p.lines == load_profile().lines
    assert p.name == "p"


@pytest.mark.parametrize("text,match", [
    ("[colour]\nhue_min_deg = 400\n", r"colour\.hue_min_deg = 400: must be float in \[0.0, 360.0\] deg"),
    ("[colour]\nplane_side = 'left'\n", r"colour\.plane_side = 'left': must be one of"),
    ("[colour]\nadaptive = 1\n", r"colour\.adaptive = 1: must be bool \(true or false\)"),
    ("[lines]\nbands = 2.5\n", r"lines\.bands = 2\.5: must be int in \[1, 16\]"),
    ("[lines]\ntilt = 5\n", r"lines\.tilt: unknown key"),
    ("[nope]\nx = 1\n", r"nope: unknown section"),
    ("[lines]\nmin_length_px = 'ten'\n", r"lines\.min_length_px = 'ten': must be float in \[1.0, 1000.0\] px"),
    ("[lines]\nmin_length_px = 50\nmax_length_px = 20\n", r"lines\.max_length_px = 20\.0: must be >="),
    ("[lines\n", r"not valid TOML"),
])
def test_bad_profiles_give_one_line_naming_the_key(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ProfileError, match=match) as ei:
        load_profile(f)
    assert "\n" not in str(ei.value)
    assert str(f) in str(ei.value)


def test_missing_profile_names_it(tmp_path):
    with pytest.raises(ProfileError, match="nosuch"):
        load_profile("nosuch")
    with pytest.raises(ProfileError, match="cannot read"):
        load_profile(tmp_path / "missing.toml")
