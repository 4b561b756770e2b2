"""Camera health (stale and frozen frames) and the lost actuator link: exact tick counts on
hand-built observation sequences (`Bench` steps at 20 Hz, 0.05 s a tick)."""

import pytest
from navhelpers import Bench, Obs

from wheatnav.interfaces import ActuatorState
from wheatnav.nav.config import NavConfigError, load_nav_config
from wheatnav.nav.navigator import NavState

# 0.975 s lies strictly between 19 and 20 ticks: the fault fires on the 20th frameless tick.
TIMEOUT = {"safety.camera_timeout_s": 0.975}


def _ticks_until_stopped(b: Bench, max_ticks: int, **step) -> int | None:
    for k in range(1, max_ticks + 1):
        b.step(**step)
        if b.nav.state is NavState.STOPPED:
            return k
    return None


def test_stale_camera_stops_after_the_timeout_in_follow():
    b = Bench(**TIMEOUT).to_follow()
    for _ in range(10):
        b.step(Obs())
    assert _ticks_until_stopped(b, 100, obs=None) == 20
    assert b.nav.stop_reason == "camera_fault" and b.cmd.stop and not b.cmd.cutter_on
    assert b.nav.log.transitions[-1]["camera"] == "stale"


def test_slow_frames_are_not_stale_but_a_longer_gap_is():
    b = Bench(**TIMEOUT).to_follow()
    # A frame every 0.5 s: never stale.
    assert _ticks_until_stopped(b, 60, obs=Obs(), frames_every=10) is None
    # A frame every 1.25 s: stale 20 ticks after a frame.
    b = Bench(**TIMEOUT).to_follow()
    b.frame = 1  # the next frame comes 25 ticks from now
    assert _ticks_until_stopped(b, 100, obs=Obs(), frames_every=25) == 20


def test_default_config_values():
    sc = load_nav_config().safety
    assert (sc.camera_timeout_s, sc.frozen_frames, sc.link_lost_s) == (1.0, 6, 1.0)


def test_frozen_camera_stops_on_the_nth_identical_frame():
    b = Bench().to_follow()
    n = b.cfg.safety.frozen_frames
    for d in (11, 12, 13):
        b.step(Obs(), digest=d)
    # The digest 14 on n frames in a row: STOPPED on the n-th.
    assert _ticks_until_stopped(b, 3 * n, obs=Obs(), digest=14) == n
    assert b.nav.stop_reason == "camera_fault"
    assert b.nav.log.transitions[-1]["camera"] == "frozen"
    assert b.nav.log.transitions[-1]["same_frames"] == n


def test_frozen_counts_frames_not_ticks_and_resets_on_change():
    b = Bench(**{"safety.frozen_frames": 4}).to_follow()
    # A frame every 3rd tick, all with one digest: the 4th frame is 9 ticks after the first.
    b.frame = 0
    assert _ticks_until_stopped(b, 40, obs=Obs(), digest=7, frames_every=3) == 10
    # Digests changing every 3 frames never reach 4 in a row.
    b = Bench(**{"safety.frozen_frames": 4}).to_follow()
    for k in range(60):
        b.step(Obs(), digest=k // 3)
    assert b.nav.state is NavState.FOLLOW


def test_no_digest_no_frozen_check_and_zero_disables():
    b = Bench().to_follow()
    for _ in range(60):
        b.step(Obs())  # identical observations, no digest: not judged
    assert b.nav.state is NavState.FOLLOW
    b = Bench(**{"safety.frozen_frames": 0, "safety.camera_timeout_s": 0.0}).to_follow()
    for _ in range(60):
        b.step(Obs(), digest=5)
    for _ in range(60):
        b.step(None)
    assert b.nav.state is NavState.FOLLOW


def test_turn_segments_need_no_frames_then_stale_counts_from_the_wait():
    b = Bench(**TIMEOUT).to_turn()
    blind = 0
    while not b.nav.wants_frames:
        b.step(None)
        blind += 1
        assert b.nav.state is NavState.TURN_RIGHT
    assert blind > 20  # longer than the timeout, and not a fault: nothing needs frames then
    # The stale clock starts on the first tick that wants frames: 20 ticks after it.
    assert _ticks_until_stopped(b, 100, obs=None) == 21
    assert b.nav.stop_reason == "camera_fault"


def test_lost_link_while_driving_stops_after_link_lost_s_not_connect_timeout():
    b = Bench(**{"safety.link_lost_s": 0.975}).to_follow()
    b.step(Obs())
    # Counted from the first NOT_CONNECTED tick: 20 ticks after it (5 s would be 100).
    assert _ticks_until_stopped(b, 200, obs=Obs(), actuator=ActuatorState.NOT_CONNECTED) == 21
    assert b.nav.stop_reason == "actuator_fault"
    # At the start the controller may take connect_timeout_s (5 s) to come up.
    b = Bench(**{"safety.link_lost_s": 0.975})
    for _ in range(60):
        b.step(Obs(), actuator=ActuatorState.NOT_CONNECTED)
    assert b.nav.state is NavState.START
    b.step(Obs())
    assert b.nav.state is NavState.FOLLOW


@pytest.mark.parametrize("bad", [1, -2])
def test_frozen_frames_one_or_negative_is_rejected(bad):
    with pytest.raises(NavConfigError, match="frozen_frames"):
        load_nav_config(None, {"safety.frozen_frames": bad})
