"""Shared helpers for navigator tests: synthetic observations and an ideal platform."""

from __future__ import annotations

from dataclasses import dataclass

from wheatnav.camera.model import CameraModel
from wheatnav.interfaces import ActuatorState, Odometry
from wheatnav.nav.config import load_nav_config
from wheatnav.nav.navigator import Navigator, NavState
from wheatnav.nav.planner import RectSpiralPlanner
from wheatnav.sim.vehicle import VehicleParams


@dataclass(frozen=True)
class Obs:
    """CropObservation-like test value (crop straight ahead, edge on target)."""

    crop_seen: bool = True
    crop_fraction: float = 0.5
    steering_error: float = 0.0
    centroid_x: float | None = 0.0
    apparent_height_px: float | None = 300.0
    crop_distance_m: float | None = 0.89
    edge_offset_m: float | None = 0.0  # the edge right under the camera: on target
    edge_angle_deg: float | None = 0.0
    end_of_field: bool = False


NO_CROP = Obs(crop_seen=False, crop_fraction=0.0, centroid_x=None, apparent_height_px=None,
              crop_distance_m=None, edge_offset_m=None, edge_angle_deg=None)
FIELD_END = Obs(crop_distance_m=3.2, apparent_height_px=90.0)


class Bench:
    """Drives a navigator at 20 Hz with ideal odometry (the platform does what it is told)."""

    def __init__(self, length_m=6.0, width_m=4.0, spread=False, gap_m=2.0, **overrides):
        self.vp = VehicleParams()
        self.cfg = load_nav_config(None, overrides)
        # The fixed-swath plan unless ``spread`` (the synthetic observations put the edge where
        # the configured overlap does; a 12 x 8 m field's plan spreads its remainder).
        self.planner = RectSpiralPlanner(length_m, width_m, gap_m, self.vp, self.cfg.drive.overlap_m,
                                         self.cfg.turn.margin_m, self.cfg.turn.clearance_m,
                                         spread_remainder=spread)
        self.nav = Navigator(self.planner, self.vp, self.cfg, CameraModel(forward_m=0.5))
        self.t = 0.0
        self.cmd = None
        self.frame = 0
        self.gps = None  # GPS position sent on every step (field metres) or None

    def step(self, obs=Obs(), actuator=ActuatorState.READY, gps_xy=None, frames_every=1, digest=None):
        odo = None
        if self.cmd is not None:
            odo = Odometry(self.t, 0.0 if self.cmd.stop else self.cmd.speed_mps, self.cmd.steering_deg)
        send = obs if self.frame % frames_every == 0 else None
        self.frame += 1
        gps_xy = gps_xy if gps_xy is not None else self.gps
        self.cmd = self.nav.step(self.t, send, self.t if send is not None else None, odo, actuator, gps_xy,
                                 frame_digest=digest if send is not None else None)
        self.t += 0.05
        return self.cmd

    def until(self, state: NavState, obs=Obs(), max_steps=20000, **kw):
        for _ in range(max_steps):
            if self.nav.state is state:
                return True
            self.step(obs, **kw)
        return self.nav.state is state

    # Reach each state through the real events.
    def to_follow(self):
        self.step(Obs())
        assert self.nav.state is NavState.FOLLOW
        return self

    def drive_to_end(self, obs=Obs(), extra_m: float = 0.0):
        """Follow until just past the planned end of the current run (plus ``extra_m``: the
        real cue fires with the bar ``eof.fire_offset_m`` past the end line)."""
        target = self.nav.expected_run_m() + extra_m
        while self.nav.travelled_m < target and self.nav.state is NavState.FOLLOW:
            self.step(obs)
        return self

    def to_end_of_field(self):
        self.to_follow().drive_to_end()
        assert self.until(NavState.END_OF_FIELD, FIELD_END, max_steps=40)
        return self

    def to_turn(self):
        self.to_end_of_field()
        assert self.until(NavState.TURN_RIGHT, FIELD_END, max_steps=400)
        return self


def follow_to_line(b: Bench, line_m: float, obs=Obs(), every: int = 4) -> None:
    """Follow with ``obs`` until the bar is at ``line_m`` (distance driven) on a frame step
    (a frame every ``every``-th 20 Hz step)."""
    while b.nav.travelled_m < line_m - 1e-9:
        b.step(obs, frames_every=every)
    while b.frame % every:
        b.step(obs, frames_every=every)


def neighbour_ahead(b: Bench, end_line_m: float) -> Obs:
    """The straight-ahead crop front: the neighbouring field where the plan puts it for an end
    line at ``end_line_m`` (distance driven), seen from the camera."""
    nav = b.nav
    ahead_of_bar = (end_line_m - nav.travelled_m) / nav.odo_scale + nav._beyond_end_m()
    return Obs(crop_distance_m=ahead_of_bar + b.vp.cutter_forward_m - nav.camera.forward_m,
               apparent_height_px=90.0)


def step_to_end(b: Bench, frame_for, every: int = 4, max_steps: int = 400) -> dict:
    """Step with ``frame_for(b)`` until END_OF_FIELD; returns its end-of-field event."""
    for _ in range(max_steps):
        if b.nav.state is NavState.END_OF_FIELD:
            return b.nav.log.eof_events[-1]
        b.step(frame_for(b), frames_every=every)
    raise AssertionError("no end of field")


def default_follower():
    """An `EdgeFollower` with the packaged config, the camera 0.5 m ahead of the rear axle."""
    from wheatnav.nav.control import EdgeFollower

    cfg = load_nav_config()
    return EdgeFollower(VehicleParams(), cfg.edge, cfg.drive.overlap_m, 0.5)
