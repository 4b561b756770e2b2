"""`wheatnav.vision.bench`: the reference and the pipeline are timed in turn, half the frame cycle apart."""

from wheatnav.vision import bench


def test_reference_and_pipeline_are_called_alternately_half_a_cycle_apart():
    calls = []
    frames = ["f0", "f1", "f2", "f3"]
    out = bench._paired_medians_ms(lambda f: calls.append(("ref", f)), lambda f: calls.append(("fn", f)), frames, 7)
    assert len(out) == 4 and all(v >= 0.0 for v in out)
    # ref, fn, ref, fn ...: the pipeline on frame i, the reference on frame i + 2 (half the cycle),
    # so neither reads a frame the other has just read; every frame is timed by both
    assert calls == [c for i in range(7) for c in (("ref", frames[(i + 2) % 4]), ("fn", frames[i % 4]))]
