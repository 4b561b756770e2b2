"""End-of-field detector on synthetic observation sequences."""

import numpy as np
import pytest

from wheatnav.nav.config import EofConfig
from wheatnav.nav.eof import CueTrack, EndOfFieldDetector

TWO = EofConfig(confirm_frames=2)


def run(dist, height=None, step_m=0.1, cfg=TWO):
    det = EndOfFieldDetector(cfg)
    for k, d in enumerate(dist):
        h = None if height is None else height[k]
        ev = det.update(d, h, travelled_m=k * step_m)
        if ev is not None:
            return k, ev
    return None, None


def test_noisy_continuous_field_never_fires():
    rng = np.random.default_rng(0)
    d = 0.89 + rng.normal(0, 0.05, 500)
    h = 300 + rng.normal(0, 15, 500)
    assert run(d, h) == (None, None)


def test_jump_to_the_neighbouring_field_fires_after_confirmation():
    rng = np.random.default_rng(1)
    d = np.r_[0.89 + rng.normal(0, 0.03, 150), 3.1 + rng.normal(0, 0.1, 20)]
    k, ev = run(d)
    assert k == 151  # second consecutive frame
    assert ev.reason == "distance_jump"
    assert ev.travelled_m == pytest.approx(15.1)
    assert ev.baseline_distance_m == pytest.approx(0.89, abs=0.03)


def test_single_spike_does_not_fire_nor_spoil_the_baseline():
    d = np.full(200, 0.89)
    d[[60, 90, 120]] = 3.0
    assert run(d) == (None, None)


def test_no_neighbouring_field_fires_on_no_crop_ahead():
    d = [0.89] * 50 + [None] * 5
    k, ev = run(d)
    assert k == 51 and ev.reason == "no_crop_ahead"


def test_height_drop_alone_fires():
    d = [0.89] * 60
    h = [300.0] * 40 + [120.0] * 20
    k, ev = run(d, h)
    assert k == 41 and ev.reason == "height_drop"


def test_no_fire_while_settling_after_a_turn():
    d = [None] * 10 + [0.89] * 30
    cfg = EofConfig(min_run_m=1.5, confirm_frames=2)
    assert run(d, step_m=0.1, cfg=cfg) == (None, None)


def test_three_confirm_frames_ignore_a_two_frame_hole():
    d = [0.89] * 60 + [3.0, 3.0] + [0.89] * 20 + [3.0] * 5
    k, ev = run(d, cfg=EofConfig(confirm_frames=3))
    assert k == 84 and ev.reason == "distance_jump"


def test_baseline_seeded_from_geometry_ignores_a_slow_creep():
    det = EndOfFieldDetector(EofConfig(confirm_frames=2), expected_distance_m=0.9)
    fired = None
    # A thinning block ahead: the distance creeps up 0.3 m, then the real jump to 2.5 m.
    for k, d in enumerate(list(np.linspace(0.9, 1.2, 30)) + [2.5] * 3):
        fired = fired or det.update(float(d), None, 2.0 + 0.1 * k)
    assert fired is not None and fired.travelled_m == pytest.approx(2.0 + 0.1 * 31)


def test_fires_once_per_run_and_rearms():
    det = EndOfFieldDetector(EofConfig(confirm_frames=1))
    for k in range(30):
        det.update(0.89, None, 2 + k * 0.1)
    assert det.update(3.0, None, 5.0) is not None
    assert det.update(3.0, None, 5.1) is None
    det.rearm()
    assert det.update(3.0, None, 5.2) is not None  # baseline kept


# ---------------------------------------------------------------- the cue as a measurement of the end line
def feed(det, frames, step_m=0.12, start_m=10.0):
    """frames: (distance, far_line) pairs; returns the detector after them."""
    for k, (d, far) in enumerate(frames):
        det.update(d, None, start_m + k * step_m, far_line_m=far)
    return det


def test_cue_track_onset_line_is_halfway_between_the_last_clear_frame_and_the_first_cue():
    tr = CueTrack()
    tr.note("", 10.0)
    tr.note("", 10.12)
    assert tr.onset_line_m() is None
    tr.note("distance_jump", 10.24)
    tr.note("distance_jump", 10.36)
    assert tr.frames == 2 and tr.onset_m == pytest.approx(10.24)
    assert tr.onset_line_m() == pytest.approx(10.18)
    tr.note("", 10.48)  # a clear frame ends the run of cue frames
    assert tr.frames == 0 and tr.onset_line_m() is None


def test_cue_track_far_line_needs_three_frames_that_stay_put():
    tr = CueTrack()
    tr.note("distance_jump", 5.0, 6.0)
    tr.note("distance_jump", 5.12, 6.5)  # a "crop beyond" that jumps about is no fixed end line
    tr.note("distance_jump", 5.24, 6.55)
    assert tr.far_line_m(0.2) is None
    tr.note("distance_jump", 5.36, 6.47)
    assert tr.far_line_m(0.2) == pytest.approx(6.5)


def test_cue_track_crop_beyond_moving_with_the_vehicle_places_no_line():
    # the edge of the vehicle's own shadow: the same distance ahead on every frame
    tr = CueTrack()
    for k in range(6):
        tr.note("distance_jump", 5.0 + 0.12 * k, 7.0 + 0.12 * k)
    assert tr.frames == 6 and tr.far_line_m(0.3) is None


def test_jump_to_crop_where_the_plan_puts_the_neighbour_is_the_end_on_its_first_frame():
    det = feed(EndOfFieldDetector(EofConfig()), [(0.98, None)] * 20 + [(2.9, 12.35)])
    # onset at 12.40, last clear frame 12.28: the line at 12.34; the crop beyond agrees (12.35)
    assert det.fired is None  # the confirmation (3 frames) has not come
    assert det.predicted_line_m() == pytest.approx(12.34)


def test_crop_beyond_farther_than_the_plan_puts_it_moves_the_line_ahead():
    # The corridor lost its crop 0.9 m before the end (a bare patch, crop vision missed): the
    # crop beyond stands 0.9 m farther than a line at the onset would put it.
    det = feed(EndOfFieldDetector(EofConfig()), [(0.98, None)] * 20 + [(5.0, 13.3)])
    assert det.predicted_line_m() is None  # one frame says "farther": wait for three
    feed(det, [(4.88, 13.32), (4.76, 13.27)], start_m=12.52)
    assert det.predicted_line_m() == pytest.approx(13.3)
    assert det.line_m() == pytest.approx(13.3)


def test_a_cue_without_crop_beyond_needs_predict_frames():
    # no neighbouring field: nothing beyond the end, "no crop ahead"
    det = feed(EndOfFieldDetector(EofConfig(predict_frames=2)), [(0.98, None)] * 20 + [(None, None)])
    assert det.predicted_line_m() is None
    feed(det, [(None, None)], start_m=12.52)
    assert det.predicted_line_m() == pytest.approx(12.34)


def test_crop_beyond_nearer_than_the_gap_is_no_predicted_end():
    # crop 1 m beyond a hole in the stand: far nearer than the neighbouring field would be
    det = feed(EndOfFieldDetector(EofConfig(predict_frames=2)), [(0.98, None)] * 20 + [(2.0, 11.3)] * 4,
               start_m=10.0)
    assert det.track.frames == 4 and det.predicted_line_m() is None
    assert det.fired is not None  # confirmed as ever: the navigator's windows judge it


def test_confirmed_event_carries_the_measured_line():
    det = EndOfFieldDetector(EofConfig(confirm_frames=3))
    ev = None
    for k in range(30):
        d = 0.98 if k < 25 else 3.0
        ev = ev or det.update(d, None, 2.0 + 0.1 * k)
    assert ev is not None and ev.travelled_m == pytest.approx(4.7)
    assert ev.line_m == pytest.approx(4.45)  # halfway between 4.4 (clear) and 4.5 (onset)
    assert ev.travelled_m - ev.line_m == pytest.approx(0.25)  # the confirmation's latency


def test_crop_beyond_past_where_an_end_line_can_be_counts_as_none():
    # the corridor's front jumps to a tree line 12 m off: an end line there is past the late
    # window (max_line_m), so the cue is one "without crop beyond": predict_frames frames
    det = feed(EndOfFieldDetector(EofConfig(predict_frames=2)), [(0.98, None)] * 20 + [(12.0, 20.0)])
    assert det.predicted_line_m(max_line_m=13.0) is None
    feed(det, [(12.0, 20.1)], start_m=12.52)
    assert det.predicted_line_m(max_line_m=13.0) == pytest.approx(12.34)
    assert det.predicted_line_m() is None  # without the bound: "farther", waiting for it


def test_crop_beyond_nearer_than_the_neighbour_but_past_the_run_counts_as_none():
    # the same near crop beyond, but the navigator says it stands past the run's own end
    # (past_run_m: left in the cut strips beyond the end line): predict_frames frames, the onset
    det = feed(EndOfFieldDetector(EofConfig(predict_frames=2)), [(0.98, None)] * 20 + [(2.0, 11.3)],
               start_m=10.0)
    assert det.predicted_line_m(past_run_m=11.0) is None  # one frame
    feed(det, [(2.0, 11.3)], start_m=12.52)
    on = det.track.onset_line_m()
    assert det.predicted_line_m(past_run_m=11.0) == pytest.approx(on)
    assert det.predicted_line_m(past_run_m=11.5) is None  # the crop stands before that: a hole
    assert det.predicted_line_m() is None


def test_solid_bottom_rows_keeps_only_runs_a_stand_could_make():
    from wheatnav.camera.model import CameraModel
    from wheatnav.nav.eof import _min_run_px, solid_bottom_rows

    cam = CameraModel(forward_m=0.5).scaled(320, 240)
    need = _min_run_px(cam, 240, 0.3, 19.5)  # px a 0.3 m plant spans with its foot at each row
    n = lambda r: int(np.ceil(need[r]))  # noqa: E731
    assert n(239) > 20 and n(100) > 5 and need[:5].max() == 0.0  # near: tall; the horizon: 0
    m = np.zeros((240, 320), np.uint8)
    m[:, 0:8] = 255  # stand from the image bottom to the top
    m[240 - n(239) // 3 :, 8:16] = 255  # a run a third of a plant there (a shadow outline) ...
    m[101 - (n(100) + 2) : 101, 8:16] = 255  # ... under the crop beyond, foot at row 100
    m[151 - (n(150) + 2) : 151, 16:24] = 255
    m[140:142, 16:24] = 0  # soil rows inside a stand: foot at row 150
    m[121 - n(120) // 3 : 121, 24:32] = 255  # only a short run: no stand in the column
    r = np.arange(60, 240)
    m[r[(239 - r) % 7 < 4], 32:40] = 255  # a fragmented stand (4 crop rows, 3 soil): 57 % crop
    rows = solid_bottom_rows(m, cam, 0, 39, 0.3)
    assert rows.tolist() == [239] * 8 + [100] * 8 + [150] * 8 + [-1] * 8 + [239] * 8
    # an unbroken run only: the fragmented stand has no foot
    assert solid_bottom_rows(m, cam, 0, 39, 0.3, min_fill=1.0)[32:].tolist() == [-1] * 8
    # with a tiny height every crop pixel counts: the lowest crop pixel, as the column extents
    assert solid_bottom_rows(m, cam, 0, 39, 1e-6).tolist() == [239] * 16 + [150] * 8 + [120] * 8 + [239] * 8
    with pytest.raises(ValueError, match="min_fill"):
        solid_bottom_rows(m, cam, 0, 39, 0.3, min_fill=0.0)


def test_stand_rule_moves_the_foot_not_the_height():
    # The vehicle's shadow on the stand ahead is segmented as no crop with slivers left at the
    # image bottom: the stand rule puts the foot above the shadow, but the crop's height stays the
    # column's extent (lowest crop pixel to top), as without the rule. Taken from the lifted foot,
    # the height dropped in the crop and, with nothing beyond the field, confirmed a height-drop
    # end 0.3 m early (bare neighbours).
    from dataclasses import dataclass

    from wheatnav.camera.model import CameraModel
    from wheatnav.nav.eof import _min_run_px, bar_front_signal
    from wheatnav.vision.observe import column_extents

    @dataclass(frozen=True)
    class MaskObs:
        mask: np.ndarray
        bottom_rows: np.ndarray
        top_rows: np.ndarray

    cam = CameraModel(forward_m=0.5).scaled(320, 240)
    need = _min_run_px(cam, 240, 0.3, 160.0)
    m = np.zeros((240, 320), np.uint8)
    m[40:181] = 255  # the stand, foot at row 180 (its shadow-free part)
    top, bot = column_extents(m)
    d_stand, h_stand = bar_front_signal(MaskObs(m, bot, top), cam, -1.0, -0.2, min_height_m=0.3)
    assert h_stand == 141.0
    m[240 - int(need[239]) // 3 :] = 255  # slivers in the shadow: a third of a plant there
    top, bot = column_extents(m)
    obs = MaskObs(m, bot, top)
    d_rule, h_rule = bar_front_signal(obs, cam, -1.0, -0.2, min_height_m=0.3)
    d_px, h_px = bar_front_signal(obs, cam, -1.0, -0.2, min_height_m=0.0)
    assert d_rule == d_stand and d_px < d_stand - 0.3  # the foot: above the slivers
    assert h_rule == h_px == 200.0  # the height: rows 40..239, the column's extent either way
