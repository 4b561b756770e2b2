"""Navigator under slip: the odometry scale and slip detection."""

from __future__ import annotations

import pytest
from navhelpers import Bench


def test_odometry_scale_is_learnt_without_the_cue_latency_and_detects_slip():
    from navhelpers import FIELD_END

    from wheatnav.nav.navigator import NavState

    # No slip: the cue fires with the bar fire_offset_m past the end line: scale 1, no slip.
    b = Bench(12.0, 8.0, **{"eof.slip_deadband": 0.02, "eof.scale_without_latency": True}).to_end_of_field()
    # (the cue's confirm frames add ~8 cm on 12 m: within the dead band)
    assert b.nav.odo_scale == pytest.approx(1.0, abs=0.01)
    assert b.nav.odo_scale < 1.0 + b.cfg.eof.slip_deadband and not b.nav.slip_detected()
    # Wheels over-reading by 5 %: the field ends (the cue begins) 5 % of the run later on the
    # odometer; the scale comes from where the cue puts the end line (eof.predict_line).
    s = Bench(12.0, 8.0, **{"eof.slip_deadband": 0.02, "eof.scale_without_latency": True}).to_follow()
    s.drive_to_end(extra_m=0.05 * s.nav.plan_run_m())
    assert s.until(NavState.END_OF_FIELD, FIELD_END, max_steps=40)
    assert s.nav.odo_scale == pytest.approx(1.05, abs=0.01)
    assert s.nav.slip_detected()
