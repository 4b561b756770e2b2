"""Navigation configuration: one TOML file of gains and thresholds (natural units).

The packaged default ``wheatnav/data/nav_default.toml`` is the ONE profile used for every
scenario. A user file overrides any subset of its keys; unknown keys and wrong types are
reported in one line naming the key.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from wheatnav.schema import check_table, spec_of_default


class NavConfigError(ValueError):
    """A navigation config key is unknown or has a bad value."""


@dataclass(frozen=True)
class DriveConfig:
    speed_mps: float = 0.6
    turn_speed_mps: float = 0.4
    eof_speed_mps: float = 0.3
    overlap_m: float = 0.10


@dataclass(frozen=True)
class SteeringConfig:
    controller: str = "edge"


@dataclass(frozen=True)
class EdgeConfig:
    lookahead_m: float = 1.6
    k_i_deg_per_m_s: float = 6.0
    i_limit_deg: float = 8.0
    i_band_m: float = 0.05
    filter_alpha: float = 0.5
    angle_alpha: float = 0.5
    max_jump_m: float = 0.2
    relock_frames: int = 5
    relock_spread_m: float = 0.1
    distrust_on_no_crop: bool = True
    distrust_s: float = 3.0
    max_angle_deg: float = 25.0
    max_angle_change_deg: float = 8.0
    hold_s: float = 1.5
    min_edge_length_m: float = 1.0
    max_initial_offset_m: float = 0.4
    max_initial_angle_deg: float = 10.0
    on_target_over_prior: bool = True
    crab_gain: float = 0.0
    crab_band_m: float = 0.1
    crab_settle_m: float = 1.0
    crab_max_deg: float = 7.0
    crab_odometry: bool = True
    crab_pursuit: bool = True
    crab_detect_deg: float = 1.0
    crop_height_m: float = 0.7
    top_view_band_m: float = 0.1
    top_view_far: bool = False
    top_view_far_height_m: float = 0.9
    top_view_over_plan: bool = True
    max_approach_deg: float = 12.0
    relock_over_prior: bool = False
    first_lock_over_prior: bool = False
    restart_max_angle_deg: float = 0.0
    first_lock_travel_m: float = 0.0
    first_lock_spread_deg: float = 3.0
    first_lock_parallel_deg: float = 0.0
    retrack_after_distrust: bool = True


@dataclass(frozen=True)
class CentroidConfig:
    k_deg: float = 25.0
    setpoint: float = 0.0
    filter_alpha: float = 0.5


@dataclass(frozen=True)
class EofConfig:
    jump_m: float = 0.8
    height_drop: float = 0.35
    confirm_frames: int = 3
    baseline_frames: int = 8
    min_run_m: float = 1.5
    plan_window_m: float = 0.5
    plan_overrun_m: float = 1.0
    plan_overrun_frac: float = 0.12
    overrun_m: float = 0.15
    fire_offset_m: float = 0.27
    cut_during_overrun: bool = True
    learn_slip: bool = True
    slip_deadband: float = 1.0
    scale_without_latency: bool = True
    slip_from_confirmed_ends: bool = True
    ahead_needs_bar: bool = True
    predict_line: bool = True
    predict_frames: int = 2
    far_agree_m: float = 0.2
    far_tol_m: float = 0.5
    vision_flag: bool = False
    patch_to_expected: bool = False
    consistent_window_m: float = 0.0
    leftover_margin_m: float = -1.0
    map_end_near_plan: bool = True
    front_min_height_m: float = 0.0
    held_line_to_window: bool = True
    map_end_turn: bool = True
    held_before_plan_window: bool = True
    held_end_at_expected: bool = True
    held_far_line: bool = True
    late_far_line: bool = True
    held_ahead_cue: bool = True
    far_from_distance: bool = True


@dataclass(frozen=True)
class TurnConfig:
    margin_m: float = 0.15
    clearance_m: float = 0.3
    steer_tolerance_deg: float = 1.0
    cutter_lead_m: float = 0.05
    max_heading_offset_deg: float = 6.0
    align_iterations: int = 2
    align_min_deg: float = 4.0
    align_max_deg: float = 8.0
    align_max_offset_m: float = 0.3
    align_agree_deg: float = 3.0
    align_wait_s: float = 2.0
    align_agree_m: float = 0.05
    shift_iterations: int = 0
    shift_min_m: float = 0.04
    shift_max_m: float = 1.0
    shift_clearance_m: float = 0.1
    reanchor: bool = False


@dataclass(frozen=True)
class MapConfig:
    enabled: bool = True
    cell_m: float = 0.025
    min_window_m: float = 0.15
    sigma_k: float = 2.0
    cue_sigma_m: float = 0.12
    history_runs: int = 6
    min_runs: int = 3
    edge_prior: bool = True
    edge_gate_m: float = 0.25
    trust_sigma_m: float = 0.15
    max_spread_m: float = 0.35
    max_edge_diff_m: float = 0.06
    cutter_by_map: bool = True
    cutter_lead_m: float = 0.1
    end_window_untrusted: bool = True


@dataclass(frozen=True)
class LocaliseConfig:
    """Keeping the odometry frame on the field with what vision sees (see nav_default.toml)."""

    enabled: bool = True
    lateral_gain: float = 0.2
    heading_gain: float = 0.05
    settle_m: float = 1.0
    max_offset_m: float = 0.5
    persistent_offset_m: float = 1.2
    on_target_offset_m: float = 1.5
    max_angle_deg: float = 20.0
    along_gain: float = 0.7
    along_max_m: float = 1.0
    along_border_confirmed: bool = False
    along_deadband_m: float = 0.25
    along_cue_sigma_m: float = 0.0
    plan_gate_m: float = 0.6
    field_margin_m: float = 1.0
    lateral_deadband_m: float = 0.02
    heading_deadband_deg: float = 1.0
    scale_deadband: float = 0.01
    end_margin_m: float = 1.5
    turn_snap_min_m: float = 0.8
    turn_snap_max_m: float = 0.0


@dataclass(frozen=True)
class GyroConfig:
    """The phone gyroscope's yaw rate in the dead reckoning (see nav_default.toml [gyro])."""

    enabled: bool = True
    follow: bool = True
    bias_learn: bool = True
    bias_tau_s: float = 20.0
    turn_by_heading: bool = True
    turn_overrun: float = 1.5
    reanchor_heading: bool = True


@dataclass(frozen=True)
class SafetyConfig:
    no_crop_timeout_s: float = 6.0
    done_no_crop_s: float = 2.0
    connect_timeout_s: float = 5.0
    geofence_margin_m: float = 8.0
    geofence_fixes: int = 3
    require_gps: bool = False
    gps_timeout_s: float = 10.0
    link_lost_s: float = 1.0
    camera_timeout_s: float = 1.0
    frozen_frames: int = 6


_SECTIONS = {
    "drive": DriveConfig, "steering": SteeringConfig, "edge": EdgeConfig,
    "centroid": CentroidConfig, "eof": EofConfig, "turn": TurnConfig, "map": MapConfig,
    "localise": LocaliseConfig, "gyro": GyroConfig, "safety": SafetyConfig,
}
CONTROLLERS = ("edge", "centroid")
# the keys that may be negative: centroid.setpoint (-1..1 across the image), eof.leftover_margin_m (< 0 = off)
_SIGNED = frozenset({"centroid.setpoint", "eof.leftover_margin_m"})


@dataclass(frozen=True)
class NavConfig:
    """All navigation parameters; see ``nav_default.toml`` for units and meaning."""

    drive: DriveConfig = DriveConfig()
    steering: SteeringConfig = SteeringConfig()
    edge: EdgeConfig = EdgeConfig()
    centroid: CentroidConfig = CentroidConfig()
    eof: EofConfig = EofConfig()
    turn: TurnConfig = TurnConfig()
    map: MapConfig = MapConfig()
    localise: LocaliseConfig = LocaliseConfig()
    gyro: GyroConfig = GyroConfig()
    safety: SafetyConfig = SafetyConfig()

    def __post_init__(self) -> None:
        for sec in _SECTIONS:
            for f in fields(getattr(self, sec)):
                v = getattr(getattr(self, sec), f.name)
                # every count, distance, time, gain and angle limit is >= 0; a negative one
                # (a typo's sign) would silently turn a gate or a wait into "always" / "never"
                if (isinstance(v, int | float) and not isinstance(v, bool) and v < 0
                        and f"{sec}.{f.name}" not in _SIGNED):
                    raise NavConfigError(f"{sec}.{f.name} = {v!r}: must be >= 0")
        if self.steering.controller not in CONTROLLERS:
            raise NavConfigError(
                f"steering.controller = {self.steering.controller!r}: must be one of {', '.join(CONTROLLERS)}")
        for name in ("speed_mps", "turn_speed_mps", "eof_speed_mps"):
            v = getattr(self.drive, name)
            if not (0.01 <= v <= 5.0):
                raise NavConfigError(f"drive.{name} = {v!r}: must be in [0.01, 5] m/s")
        if not (0.0 <= self.drive.overlap_m <= 0.5):
            raise NavConfigError(f"drive.overlap_m = {self.drive.overlap_m!r}: must be in [0, 0.5] m")
        for sec, name in (("edge", "filter_alpha"), ("centroid", "filter_alpha")):
            v = getattr(getattr(self, sec), name)
            if not (0.0 < v <= 1.0):
                raise NavConfigError(f"{sec}.{name} = {v!r}: must be in (0, 1]")
        if self.eof.confirm_frames < 1 or self.eof.baseline_frames < 2:
            raise NavConfigError("eof.confirm_frames must be >= 1 and eof.baseline_frames >= 2")
        if self.eof.predict_frames < 1:
            raise NavConfigError(f"eof.predict_frames = {self.eof.predict_frames!r}: must be >= 1")
        for name in ("far_agree_m", "far_tol_m", "consistent_window_m"):
            if getattr(self.eof, name) < 0:
                raise NavConfigError(f"eof.{name} = {getattr(self.eof, name)!r}: must be >= 0 m")
        if self.localise.along_cue_sigma_m < 0:
            raise NavConfigError(f"localise.along_cue_sigma_m = {self.localise.along_cue_sigma_m!r}: must be >= 0 m (0 = off)")
        sf = self.safety
        if sf.frozen_frames == 1 or sf.frozen_frames < 0:
            raise NavConfigError(f"safety.frozen_frames = {sf.frozen_frames!r}: must be 0 (off) or >= 2 frames")
        for name in ("camera_timeout_s", "link_lost_s"):
            if getattr(sf, name) < 0:
                raise NavConfigError(f"safety.{name} = {getattr(sf, name)!r}: must be >= 0 s")
        if self.edge.lookahead_m <= 0.1:
            raise NavConfigError(f"edge.lookahead_m = {self.edge.lookahead_m!r}: must be > 0.1 m")
        if not (0.0 <= self.edge.crop_height_m <= 3.0):
            raise NavConfigError(f"edge.crop_height_m = {self.edge.crop_height_m!r}: must be in [0, 3] m")
        if not (0.0 <= self.edge.top_view_far_height_m <= 3.0):
            raise NavConfigError(f"edge.top_view_far_height_m = {self.edge.top_view_far_height_m!r}: must be in [0, 3] m")
        if self.edge.top_view_band_m < 0.0:
            raise NavConfigError(f"edge.top_view_band_m = {self.edge.top_view_band_m!r}: must be >= 0 m")
        if not (0.1 <= self.gyro.bias_tau_s <= 3600.0):
            raise NavConfigError(f"gyro.bias_tau_s = {self.gyro.bias_tau_s!r}: must be in [0.1, 3600] s")
        if not (1.0 <= self.gyro.turn_overrun <= 5.0):
            raise NavConfigError(f"gyro.turn_overrun = {self.gyro.turn_overrun!r}: must be in [1, 5]")
        if not (0.0 <= self.edge.max_approach_deg < 80.0):
            raise NavConfigError(f"edge.max_approach_deg = {self.edge.max_approach_deg!r}: must be in [0, 80) deg (0 = off)")

    def with_values(self, values: dict[str, Any]) -> NavConfig:
        """A copy with dotted keys replaced, e.g. ``{"drive.speed_mps": 0.5}``."""
        cfg = self
        for path, v in values.items():
            sec, _, name = path.partition(".")
            cfg = _apply(cfg, sec, {name: v}, "override")
        return cfg

    def to_dict(self) -> dict[str, dict[str, Any]]:
        return {s: {f.name: getattr(getattr(self, s), f.name) for f in fields(getattr(self, s))}
                for s in _SECTIONS}


def _apply(cfg: NavConfig, sec: str, values: dict[str, Any], source: str) -> NavConfig:
    cls = _SECTIONS.get(sec)
    if cls is None:
        raise NavConfigError(f"{source}: unknown nav config section [{sec}]; sections: {', '.join(_SECTIONS)}")
    current = getattr(cfg, sec)
    specs = {f.name: spec_of_default(getattr(current, f.name)) for f in fields(cls)}
    try:
        new = check_table(sec, values, specs, NavConfigError)
        # the range checks run in NavConfig.__post_init__: their line names the file too
        return replace(cfg, **{sec: replace(current, **new)})
    except NavConfigError as exc:
        raise NavConfigError(f"{source}: nav config {exc}") from None


def _from_doc(cfg: NavConfig, doc: dict[str, Any], source: str) -> NavConfig:
    for sec, values in doc.items():
        if not isinstance(values, dict):
            raise NavConfigError(f"{source}: top-level key {sec!r}: expected a [section]")
        cfg = _apply(cfg, sec, values, source)
    return cfg


def load_nav_config(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> NavConfig:
    """Packaged defaults <- optional user TOML file <- dotted overrides.

    Raises
    ------
    NavConfigError
        Unknown key, wrong type or out-of-range value (one line); OSError if unreadable.
    """
    text = resources.files("wheatnav").joinpath("data", "nav_default.toml").read_text("utf-8")
    cfg = _from_doc(NavConfig(), tomllib.loads(text), "nav_default.toml")
    if path is not None:
        p = Path(path)
        try:
            doc = tomllib.loads(p.read_bytes().decode("utf-8"))
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise NavConfigError(f"{p}: not a valid TOML file: {exc}") from None
        cfg = _from_doc(cfg, doc, str(p))
    if overrides:
        cfg = cfg.with_values(overrides)
    return cfg
