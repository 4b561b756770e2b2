"""Scenario files: one declarative schema table, a TOML loader with one-line errors.

Every scenario key is one row of `SCHEMA` (section, key, type, default, range, unit, doc).
Adding a key is adding one row; then regenerate the packaged default file and the docs with
``python -m wheatnav.sim.scenario`` (a test checks both are in sync with the table).

Load order: packaged defaults (``wheatnav/data/scenario_default.toml``) <- user file <- overrides
(dotted keys such as ``{"sun.time": "12:00", "seed": 3}``).
"""

from __future__ import annotations

import sys
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

from wheatnav.schema import Spec, check_value, describe


class ScenarioError(ValueError):
    """A scenario key is unknown, has the wrong type or is out of range (one-line message)."""


class Key(NamedTuple):
    """One scenario key: where it lives, its type, default, allowed range, unit and meaning."""

    section: str  # "" for top-level keys
    name: str
    type: str  # float | int | bool | str | time (HH:MM) | date (MM-DD) | choice
    default: Any
    range: tuple | None  # (lo, hi) for numbers, tuple of choices for "choice"
    unit: str
    doc: str


NEIGHBOURS = ("wheat", "stubble", "bare", "none")

# fmt: off
SCHEMA: tuple[Key, ...] = (
    Key("", "seed", "int", 1, (0, 2**31 - 1), "", "Random seed: same seed + scenario + pose gives identical bytes."),
    # field geometry
    Key("field", "length_m", "float", 20.0, (2.0, 400.0), "m", "Field extent along x (east)."),
    Key("field", "width_m", "float", 12.0, (2.0, 400.0), "m", "Field extent along y (north)."),
    Key("field", "gap_m", "float", 2.0, (0.0, 10.0), "m", "Width of the path/bund between this field and its neighbours (issue: 1-4 m)."),
    Key("field", "gap_kind", "choice", "path", ("path", "bund"), "", "Bare flat path, or a raised earth bund along the middle of the gap."),
    Key("field", "bund_height_m", "float", 0.25, (0.0, 0.6), "m", "Height of the bund crest (gap_kind = bund)."),
    Key("field", "neighbour_north", "choice", "wheat", NEIGHBOURS, "", "What lies beyond the north gap: standing wheat, stubble, bare land or nothing (flat bare ground)."),
    Key("field", "neighbour_south", "choice", "wheat", NEIGHBOURS, "", "Beyond the south gap."),
    Key("field", "neighbour_east", "choice", "wheat", NEIGHBOURS, "", "Beyond the east gap."),
    Key("field", "neighbour_west", "choice", "wheat", NEIGHBOURS, "", "Beyond the west gap."),
    Key("field", "neighbour_depth_m", "float", 8.0, (1.0, 50.0), "m", "Depth of the neighbouring fields held in the raster; beyond it the outermost cells repeat to the horizon."),
    Key("field", "cell_m", "float", 0.02, (0.01, 0.1), "m", "Raster cell size of the world (crop volume, cut state, textures)."),
    Key("field", "treeline", "bool", True, None, "", "Distant tree line / village on the horizon."),
    # standing crop
    Key("crop", "height_min_m", "float", 0.8, (0.3, 1.5), "m", "Lowest plant height (ear tip) in the field."),
    Key("crop", "height_max_m", "float", 1.1, (0.3, 1.5), "m", "Tallest plant height in the field."),
    Key("crop", "stem_density_per_m2", "float", 450.0, (100.0, 1200.0), "1/m^2", "Stems (tillers) per square metre; sets stem spacing in the texture and stubble density."),
    Key("crop", "ripeness", "float", 1.0, (0.0, 1.0), "", "1 = fully ripe golden, 0 = still greenish; per-seed variation is added."),
    Key("crop", "hue_jitter", "float", 0.5, (0.0, 1.0), "", "How much crop colour varies with the seed (0 = fixed nominal colour)."),
    Key("crop", "lodging_fraction", "float", 0.0, (0.0, 0.5), "", "Fraction of the field with lodged (flattened, 0.3-0.5 m) crop patches."),
    Key("crop", "unripe_patch", "bool", True, None, "", "An unripe green patch near a field corner."),
    Key("crop", "unripe_radius_m", "float", 1.2, (0.2, 5.0), "m", "Radius of the unripe patch."),
    # soil
    Key("soil", "similarity", "float", 0.5, (0.0, 1.0), "", "How close the dry soil colour is to ripe wheat (1 = nearly the same hue and brightness)."),
    Key("soil", "moisture", "float", 0.3, (0.0, 1.0), "", "Amount of darker moist patches."),
    Key("soil", "clods", "float", 0.5, (0.0, 1.0), "", "Density of clods (lumps with a lit top and a shadowed side)."),
    Key("soil", "roughness", "float", 0.5, (0.0, 1.0), "", "Strength of fine soil texture."),
    # weeds
    Key("weeds", "patches", "int", 3, (0, 30), "", "Number of weed patches (mostly near field corners and edges)."),
    Key("weeds", "radius_m", "float", 0.8, (0.1, 4.0), "m", "Mean radius of a weed patch."),
    Key("weeds", "height_m", "float", 0.45, (0.05, 1.2), "m", "Mean weed height."),
    Key("weeds", "in_gap", "float", 0.3, (0.0, 1.0), "", "Cover of weeds and grass growing on the path/bund."),
    # stubble and lying straw in the harvested area
    Key("stubble", "height_min_m", "float", 0.05, (0.0, 0.3), "m", "Lowest residual stubble after cutting."),
    Key("stubble", "height_max_m", "float", 0.15, (0.0, 0.3), "m", "Highest residual stubble."),
    Key("stubble", "density", "float", 0.35, (0.0, 1.0), "", "Fraction of harvested cells holding a stubble tuft."),
    Key("stubble", "straw_cover", "float", 0.35, (0.0, 1.0), "", "Fraction of the harvested ground covered by lying straw."),
    Key("stubble", "heaps", "int", 6, (0, 200), "", "Number of straw heaps in the field (visible once cut)."),
    Key("stubble", "windrows", "bool", True, None, "", "Lying straw forms windrows (long strips) rather than only scattered straw."),
    Key("stubble", "precut_fraction", "float", 0.0, (0.0, 0.9), "", "Fraction of the field width already harvested along the south edge at start."),
    # sun and sky
    Key("sun", "date", "date", "04-25", None, "MM-DD", "Calendar date (harvest season mid-April to mid-May)."),
    Key("sun", "year", "int", 2026, (1950, 2100), "", "Year, for the solar ephemeris."),
    Key("sun", "time", "time", "10:30", None, "HH:MM", "Local clock time 00:00-23:59 (issue range 09:00-16:00)."),
    Key("sun", "utc_offset_h", "float", 5.0, (-12.0, 14.0), "h", "Local time minus UTC (Pakistan: +5)."),
    Key("sun", "latitude_deg", "float", 33.68, (-66.0, 66.0), "deg", "Latitude (default Islamabad)."),
    Key("sun", "longitude_deg", "float", 73.05, (-180.0, 180.0), "deg", "Longitude, east positive."),
    Key("sun", "haze", "float", 0.3, (0.0, 1.0), "", "Atmospheric haze: dims and whitens the sky and distant objects."),
    Key("sun", "clouds", "float", 0.0, (0.0, 1.0), "", "Cloud cover: softer shadows, less direct light."),
    Key("sun", "north_deg", "float", 0.0, (-180.0, 180.0), "deg", "Azimuth of the field's +y axis from true north, clockwise."),
    # camera
    Key("camera", "height_m", "float", 1.4, (0.2, 3.0), "m", "Mount height of the optical centre above ground."),
    Key("camera", "pitch_deg", "float", 30.0, (-10.0, 80.0), "deg", "Downward tilt of the optical axis."),
    Key("camera", "yaw_deg", "float", 0.0, (-90.0, 90.0), "deg", "Yaw relative to the vehicle heading, + left."),
    Key("camera", "hfov_deg", "float", 70.0, (20.0, 150.0), "deg", "Horizontal field of view."),
    Key("camera", "width", "int", 640, (32, 4096), "px", "Image width."),
    Key("camera", "height", "int", 480, (32, 4096), "px", "Image height."),
    Key("camera", "forward_m", "float", 0.5, (-5.0, 5.0), "m", "Mount position ahead of the vehicle reference point."),
    Key("camera", "left_m", "float", 0.0, (-3.0, 3.0), "m", "Mount position left of the centreline (negative = right)."),
    # camera effects
    Key("effects", "exposure_ev", "float", 0.0, (-3.0, 3.0), "EV", "Exposure bias on top of the camera's auto exposure."),
    Key("effects", "auto_exposure", "bool", True, None, "", "Phone-style auto exposure (bright ground near noon still clips)."),
    Key("effects", "noon_overexposure", "float", 0.6, (0.0, 1.0), "", "How strongly a high sun over-exposes bright soil and crop."),
    Key("effects", "noise", "float", 0.5, (0.0, 3.0), "", "Sensor noise strength (1 = typical phone in daylight)."),
    Key("effects", "exposure_time_ms", "float", 4.0, (0.0, 50.0), "ms", "Exposure time, for motion blur at speed."),
    Key("effects", "jpeg_quality", "int", 85, (0, 100), "", "JPEG round trip quality; 0 = no compression."),
    Key("effects", "vignetting", "float", 0.3, (0.0, 1.0), "", "Darkening toward the image corners."),
    Key("effects", "white_balance_error", "float", 0.3, (0.0, 1.0), "", "Per-seed white-balance error strength."),
    # vehicle (navigation helper extends)
    Key("vehicle", "length_m", "float", 1.6, (0.3, 6.0), "m", "Harvester body length (for its own shadow)."),
    Key("vehicle", "width_m", "float", 1.0, (0.3, 4.0), "m", "Harvester body width (for its own shadow)."),
    Key("vehicle", "body_height_m", "float", 1.5, (0.2, 3.0), "m", "Height of the body and camera mast casting the shadow."),
    Key("vehicle", "rear_m", "float", 0.3, (0.0, 6.0), "m", "Distance from the vehicle reference point (rear axle centre) back to the rear of the body."),
    Key("vehicle", "wheelbase_m", "float", 0.9, (0.2, 5.0), "m", "Rear (drive) axle to front (steered) axle."),
    Key("vehicle", "max_steer_deg", "float", 40.0, (5.0, 60.0), "deg", "Front-wheel steering limit, both sides."),
    Key("vehicle", "max_steer_rate_dps", "float", 90.0, (5.0, 720.0), "deg/s", "Steering motor slew rate."),
    Key("vehicle", "max_speed_mps", "float", 1.0, (0.1, 5.0), "m/s", "Drive speed limit."),
    Key("vehicle", "max_accel_mps2", "float", 1.0, (0.05, 10.0), "m/s^2", "Drive acceleration limit."),
    Key("vehicle", "delay_s", "float", 0.1, (0.0, 1.0), "s", "Actuator delay between a command and its effect."),
    Key("vehicle", "slip", "float", 0.0, (0.0, 0.1), "", "Wheel slip / side slip magnitude (fraction, seeded slowly varying): ground speed up to this much below wheel speed, lateral drift up to this times speed."),
    Key("vehicle", "cutter_width_m", "float", 1.2, (0.3, 6.0), "m", "Cutter bar width."),
    Key("vehicle", "cutter_forward_m", "float", 1.4, (0.0, 6.0), "m", "Cutter bar ahead of the rear axle."),
    Key("vehicle", "cutter_left_m", "float", -0.5, (-2.0, 2.0), "m", "Lateral offset of the cutter bar's centre, + left. Default: the bar reaches 0.6 m right of the body, so that the cut/uncut edge (bar's left end - overlap) runs right under the camera."),
    # nav and gps (navigation helper extends)
    Key("nav", "config", "str", "", None, "", "Navigation config TOML (gains, thresholds); empty = the packaged nav_default.toml."),
    Key("nav", "controller", "choice", "edge", ("edge", "centroid"), "", "Steering: cut-edge following, or the paper's crop-centroid controller."),
    Key("nav", "fps", "float", 5.0, (0.5, 60.0), "1/s", "Camera frames per second fed to vision in the closed loop."),
    Key("nav", "frame_width", "int", 320, (0, 4096), "px", "Closed-loop frame width: the camera is rendered at this size (intrinsics scaled); 0 = camera.width."),
    Key("nav", "frame_height", "int", 240, (0, 4096), "px", "Closed-loop frame height; 0 = camera.height."),
    Key("nav", "control_hz", "float", 20.0, (2.0, 200.0), "1/s", "Navigator and vehicle-model update rate."),
    Key("nav", "max_sim_s", "float", 3600.0, (1.0, 86400.0), "s", "Simulated time limit of one harvest."),
    Key("gps", "enabled", "bool", True, None, "", "Simulate the phone GPS (the geofence's input); false = no fixes at all (a phone without GPS)."),
    Key("gps", "error_m", "float", 3.0, (0.1, 20.0), "m", "Simulated GPS 95 % horizontal error (phone: ~5 m)."),
    Key("gps", "rate_hz", "float", 1.0, (0.1, 20.0), "1/s", "Simulated GPS fix rate."),
    Key("gyro", "enabled", "bool", True, None, "", "Simulate the phone's gyroscope (the navigator integrates turns from its yaw rate); false = no gyroscope (heading from the wheels and the steering angle)."),
    Key("gyro", "bias_dps", "float", 0.05, (0.0, 5.0), "deg/s", "1-sigma constant bias per run, drawn from the seed (Android's calibrated gyroscope: ~0.01-0.1 deg/s)."),
    Key("gyro", "bias_walk_dps", "float", 0.005, (0.0, 1.0), "deg/s", "1-sigma random-walk change of the bias per minute (grows with the square root of time)."),
    Key("gyro", "noise_dps", "float", 0.2, (0.0, 10.0), "deg/s", "1-sigma white noise per sample at the control rate (MEMS noise plus vibration)."),
    Key("gyro", "scale_error", "float", 0.005, (0.0, 0.1), "", "1-sigma scale-factor error (fraction), drawn from the seed."),
    # fault injection (none by default)
    Key("faults", "camera_stall_at_s", "float", -1.0, (-1.0, 86400.0), "s", "From this simulated time on the camera delivers no frame (a stalled USB / phone camera); -1 = never."),
    Key("faults", "camera_frozen_at_s", "float", -1.0, (-1.0, 86400.0), "s", "From this time on the camera re-delivers its last frame, bit-identical, with fresh time stamps (a hung camera app); -1 = never."),
    Key("faults", "actuator_lost_at_s", "float", -1.0, (-1.0, 86400.0), "s", "From this time on the motor controller link is lost: the actuator reports NOT_CONNECTED, commands and odometry are gone, and the firmware watchdog stops motors and cutter watchdog_s later; -1 = never."),
    Key("faults", "watchdog_s", "float", 0.25, (0.0, 5.0), "s", "Firmware command watchdog (firmware COMMAND_TIMEOUT_MS = 250): motors and cutter stop this long after the last command received."),
)
# fmt: on

SECTIONS = ("field", "crop", "soil", "weeds", "stubble", "sun", "camera", "effects", "vehicle", "nav", "gps",
            "gyro", "faults")
_BY_PATH = {(k.section + "." + k.name if k.section else k.name): k for k in SCHEMA}
def _spec(k: Key) -> Spec:
    return Spec(k.type, k.range, k.unit)


def _range_text(k: Key) -> str:
    return describe(_spec(k))


def _check(path: str, value: Any) -> Any:
    k = _BY_PATH.get(path)
    if k is None:
        sec = path.split(".")[0] if "." in path else ""
        known = sorted(p for p in _BY_PATH if (p.split(".")[0] == sec if sec in SECTIONS else "." not in p))
        hint = f"; known keys here: {', '.join(known)}" if known else f"; sections: {', '.join(SECTIONS)}"
        raise ScenarioError(f"unknown scenario key {path!r}{hint}")
    return check_value(f"scenario key {path!r}", value, _spec(k), ScenarioError)


class Section:
    """Read-only attribute view of one scenario section (``scn.camera.height_m``)."""

    __slots__ = ("_name", "_values")

    def __init__(self, name: str, values: dict[str, Any]):
        object.__setattr__(self, "_name", name)
        object.__setattr__(self, "_values", dict(values))

    def __getattr__(self, item: str) -> Any:
        try:
            return self._values[item]
        except KeyError:
            raise AttributeError(f"scenario section [{self._name}] has no key {item!r}") from None

    def __setattr__(self, key, value):
        raise AttributeError("Scenario sections are read-only; use Scenario.with_overrides")

    def __eq__(self, other) -> bool:
        return isinstance(other, Section) and self._values == other._values

    def __hash__(self) -> int:
        return hash(tuple(sorted(self._values.items())))

    def __repr__(self) -> str:
        return f"Section({self._name}, {self._values})"

    def to_dict(self) -> dict[str, Any]:
        return dict(self._values)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario; sections are attributes (``scn.field.length_m``), plus ``scn.seed``."""

    values: tuple[tuple[str, Any], ...]  # sorted (dotted path, value) pairs, hashable

    def _get(self) -> dict[str, Any]:
        return dict(self.values)

    def __getattr__(self, item: str) -> Any:
        if item in SECTIONS:
            prefix = item + "."
            return Section(item, {p[len(prefix):]: v for p, v in self.values if p.startswith(prefix)})
        if item in _BY_PATH and "." not in item:
            return dict(self.values)[item]
        raise AttributeError(item)

    def to_dict(self) -> dict[str, Any]:
        """Nested JSON/TOML-ready dict: top-level keys plus one dict per section."""
        out: dict[str, Any] = {}
        for p, v in self.values:
            if "." in p:
                sec, name = p.split(".", 1)
                out.setdefault(sec, {})[name] = v
            else:
                out[p] = v
        return out

    def with_overrides(self, overrides: dict[str, object] | None) -> Scenario:
        """A copy with dotted-key overrides applied and validated (raises ScenarioError)."""
        vals = self._get()
        for path, value in (overrides or {}).items():
            vals[path] = _check(path, value)
        return _finish(vals)

    def camera_model(self):
        """The scenario's camera as a `wheatnav.camera.CameraModel`."""
        from wheatnav.camera.model import CameraModel

        c = self.camera
        return CameraModel(height_m=c.height_m, pitch_deg=c.pitch_deg, yaw_deg=c.yaw_deg,
                           hfov_deg=c.hfov_deg, width=c.width, height=c.height,
                           forward_m=c.forward_m, left_m=c.left_m)


def _finish(vals: dict[str, Any]) -> Scenario:
    # Cross-key constraints, reported like single-key errors.
    for lo, hi in (("crop.height_min_m", "crop.height_max_m"), ("stubble.height_min_m", "stubble.height_max_m")):
        if vals[lo] > vals[hi]:
            raise ScenarioError(f"scenario key {lo!r} = {vals[lo]!r}: must be <= {hi} = {vals[hi]!r}")
    if vals["crop.height_max_m"] >= vals["camera.height_m"] + 0.5:
        raise ScenarioError(
            f"scenario key 'camera.height_m' = {vals['camera.height_m']!r}: must be > crop.height_max_m - 0.5 m")
    return Scenario(tuple(sorted(vals.items())))


def _flatten(doc: dict[str, Any], source: str) -> dict[str, Any]:
    flat: dict[str, Any] = {}
    for key, value in doc.items():
        if isinstance(value, dict):
            if key not in SECTIONS:
                raise ScenarioError(f"{source}: unknown scenario section [{key}]; sections: {', '.join(SECTIONS)}")
            for k2, v2 in value.items():
                if isinstance(v2, dict):
                    raise ScenarioError(f"{source}: unknown scenario key '{key}.{k2}' (nested table)")
                flat[f"{key}.{k2}"] = v2
        else:
            flat[key] = value
    return flat


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None


def defaults() -> dict[str, Any]:
    """Default values from the schema table, by dotted path."""
    return {p: k.default for p, k in _BY_PATH.items()}


def load_scenario(path: str | Path | None = None, overrides: dict[str, object] | None = None) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    path : str or Path, optional
        User TOML file; missing keys take the packaged defaults. ``None``: defaults only.
    overrides : dict, optional
        Dotted keys applied last, e.g. ``{"sun.time": "12:00", "seed": 3}``.

    Raises
    ------
    ScenarioError
        One line naming the key and its allowed range/type; OSError if the file cannot be read.
    """
    vals = defaults()
    packaged = resources.files("wheatnav").joinpath("data", "scenario_default.toml")
    if packaged.is_file():
        for p, v in _flatten(_parse_toml(packaged.read_text("utf-8"), "scenario_default.toml"),
                             "scenario_default.toml").items():
            if p in _BY_PATH:  # a key removed from the table but left in the file is ignored
                vals[p] = _check(p, v)
    if path is not None:
        path = Path(path)
        try:
            text = path.read_bytes().decode("utf-8")
        except UnicodeDecodeError:
            raise ScenarioError(f"{path}: not a UTF-8 text file") from None
        for p, v in _flatten(_parse_toml(text, str(path)), str(path)).items():
            try:
                vals[p] = _check(p, v)
            except ScenarioError as exc:
                raise ScenarioError(f"{path}: {exc}") from None
    for p, v in (overrides or {}).items():
        vals[p] = _check(p, v)
    return _finish(vals)


def parse_override(text: str) -> tuple[str, Any]:
    """Parse ``key=value`` (value in TOML syntax, bare words taken as strings) for ``--set``."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: expected key=value")
    key, raw = (s.strip() for s in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    if key not in _BY_PATH:
        _check(key, value)
    return key, value


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


def default_toml_text() -> str:
    """The packaged default scenario file, generated from `SCHEMA` (every key documented)."""
    lines = ["# wheatnav default scenario. Generated from wheatnav.sim.scenario.SCHEMA by",
             "# `python -m wheatnav.sim.scenario`; copy it and change what you need.",
             "# Every key: value  # unit, allowed range: meaning", ""]
    for sec in ("",) + SECTIONS:
        keys = [k for k in SCHEMA if k.section == sec]
        if sec:
            lines.append(f"[{sec}]")
        for k in keys:
            lines.append(f"{k.name} = {_toml_value(k.default)}  # {_range_text(k)}: {k.doc}")
        lines.append("")
    return "\n".join(lines)


def docs_markdown() -> str:
    """docs/scenario.md, generated from `SCHEMA`."""
    out = ["# Scenario files", "",
           "A scenario is a TOML file; every key is optional (defaults below). Load with",
           "`wheatnav.sim.scenario.load_scenario(path, overrides)` or `wheatnav render --scenario FILE",
           "--set key=value`. An unknown key, a value of the wrong type or out of range is reported in one",
           "line naming the key and the allowed range, and nothing is written.", "",
           "This page is generated from `SCHEMA` in `src/wheatnav/sim/scenario.py`",
           "(`python -m wheatnav.sim.scenario`).", ""]
    for sec in ("",) + SECTIONS:
        keys = [k for k in SCHEMA if k.section == sec]
        out.append(f"## [{sec}]" if sec else "## top level")
        out.append("")
        out.append("| key | type / range | unit | default | meaning |")
        out.append("|---|---|---|---|---|")
        for k in keys:
            rng = _range_text(k).replace("|", "/")
            out.append(f"| `{k.section + '.' if k.section else ''}{k.name}` | {rng} | {k.unit} | "
                       f"`{_toml_value(k.default)}` | {k.doc} |")
        out.append("")
    return "\n".join(out)


def _main(argv: list[str]) -> int:
    from wheatnav.atomic import write_text_atomic

    root = Path(__file__).resolve().parents[3]
    write_text_atomic(Path(__file__).resolve().parents[1] / "data" / "scenario_default.toml", default_toml_text())
    if (root / "docs").is_dir() or "--docs" in argv:
        write_text_atomic(root / "docs" / "scenario.md", docs_markdown())
    return 0


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
