"""`wheatnav run`'s camera thread on a real `cv2.VideoCapture` (a video file written here):
it supplies the frame digest the navigator's frozen-camera check needs, and a stream that
ends (a stalled camera) gives no frame rather than an exception."""

import time

import cv2
import numpy as np

from wheatnav.camera.digest import frame_digest
from wheatnav.cli.run import _CameraThread


def _write(path, frames):
    # Lossless (FFV1): identical frames decode bit-identical (MJPG's first frame decodes differently).
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 10.0, (frames[0].shape[1], frames[0].shape[0]))
    assert w.isOpened()
    for f in frames:
        w.write(f)
    w.release()


def _drain(path):
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened()
    th = _CameraThread(cap)
    th.start()
    takes = []
    t_end = time.monotonic() + 20.0
    while th.failed_reads == 0 and time.monotonic() < t_end:
        v = th.take()
        if v is not None:
            takes.append(v)
        time.sleep(0.001)
    v = th.take()
    if v is not None:
        takes.append(v)
    assert th.stop()
    cap.release()
    return th, takes


def _decoded(path):
    cap = cv2.VideoCapture(str(path))
    out = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        out.append(img)
    cap.release()
    return out


def test_camera_thread_digests_noisy_and_frozen_video(tmp_path):
    rng = np.random.default_rng(4)
    base = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    noisy = [np.clip(base + rng.normal(0, 6, base.shape), 0, 255).astype(np.uint8) for _ in range(40)]
    _write(tmp_path / "noisy.avi", noisy)
    _write(tmp_path / "frozen.avi", [base] * 40)

    dec = _decoded(tmp_path / "noisy.avi")
    assert len(dec) == 40
    digests = [frame_digest(d) for d in dec]
    assert len(set(digests)) == 40  # sensor noise: every decoded frame differs
    th, takes = _drain(tmp_path / "noisy.avi")
    assert th.frames == 40 and th.failed_reads >= 1  # all read, then the end of the stream
    assert takes and takes[-1][2] == digests[-1]
    assert all(d in digests for _, _, d in takes)
    assert th.take() is None  # nothing new after the stream ended: the navigator sees it stale

    assert len({frame_digest(d) for d in _decoded(tmp_path / "frozen.avi")}) == 1
    th, takes = _drain(tmp_path / "frozen.avi")
    assert th.frames == 40
    assert len({d for _, _, d in takes}) == 1  # the frozen check's input: one digest


def test_run_refuses_a_headland_too_narrow_before_opening_the_camera(capsys):
    from wheatnav.cli.main import main

    # The camera does not exist: had the check come after opening it, the error would name the camera.
    rc = main(["run", "--camera", "/nonexistent/cam.mp4", "--controller", "sim", "--field", "20x12", "--gap", "1"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1
    assert "--gap 1:" in err[0] and "headland" in err[0]


def test_run_bad_numbers_are_one_line_before_opening_anything(capsys):
    import pytest

    from wheatnav.cli.main import main

    # --fps 0 divided by zero with the camera thread running (abort, exit 134); a NaN or
    # infinite field size reached shapely (GEOSException traceback)
    for flags, needle in ((["--field", "20x12", "--fps", "0"], "--fps 0: must be in (0, 120]"),
                          (["--field", "20x12", "--fps", "nan"], "--fps nan"),
                          (["--field", "nanxnan"], "--field 'nanxnan': both sides must be finite"),
                          (["--field", "infx12"], "--field 'infx12': both sides must be finite"),
                          (["--field", "20x12", "--max-time", "-5"], "--max-time -5: must be >= 0 s"),
                          (["--field", "20x12", "--gap", "nan"], "--gap nan: must be a finite")):
        rc = main(["run", "--camera", "/nonexistent/cam.mp4", "--controller", "sim", *flags])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2, flags
        assert len(err) == 1 and needle in err[0], (flags, err)
    with pytest.raises(ValueError, match="--field"):
        from wheatnav.cli.run import _parse_field
        _parse_field("20xinf")


def test_run_warns_when_the_cut_edge_runs_left_of_the_camera(tmp_path, capsys):
    from wheatnav.cli.main import main

    scn = tmp_path / "wide_bar.toml"
    scn.write_text("[vehicle]\ncutter_width_m = 1.5\n")
    rc = main(["run", "--camera", "/nonexistent/cam.mp4", "--controller", "sim", "--field", "20x12",
               "--scenario", str(scn)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 2  # the warning, then the camera's error: the run is not refused for it
    assert err[0].startswith("wheatnav run: warning: the cut edge") and "camera left_m = 0.15 m" in err[0]
    assert "cannot open" in err[1]
