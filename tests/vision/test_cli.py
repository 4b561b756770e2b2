import json

import cv2
import numpy as np
import pytest
from vision_scenes import iou, stand_image

from wheatnav.camera import CameraModel
from wheatnav.cli.main import main
from wheatnav.vision import io as vio

CAM = CameraModel(height_m=1.4, pitch_deg=30.0, hfov_deg=70.0, width=320, height=240)
BOXES = [(0.5, 12.0, -6.0, -0.4, 0.95)]


@pytest.fixture()
def frames(tmp_path):
    img, gt = stand_image(CAM, BOXES)
    d = tmp_path / "in"
    d.mkdir()
    cv2.imwrite(str(d / "a.png"), img)
    cv2.imwrite(str(d / "a_mask.png"), gt)          # companion: skipped in folders
    (d / "a.json").write_text(json.dumps({"camera": CAM.to_dict(), "time": "10:30"}))
    cv2.imwrite(str(d / "gray.png"), img[:, :, 1])
    cv2.imwrite(str(d / "deep.png"), img.astype(np.uint16) * 257)
    cv2.imwrite(str(d / "rgba.png"), np.dstack([img, np.full(img.shape[:2], 255, np.uint8)]))
    (d / "corrupt.png").write_bytes(b"\x89PNG\r\n\x1a\n not really")
    (d / "empty.jpg").write_bytes(b"")
    return d, img, gt


def test_segment_folder_masks_json_and_bad_files(frames, tmp_path, capsys):
    d, img, gt = frames
    masks = tmp_path / "masks"
    figs = tmp_path / "figs"
    rc = main(["segment", str(d), "--json", "--masks-dir", str(masks), "--figures-dir", str(figs)])
    out, err = capsys.readouterr()
    assert rc == 1                                   # two bad files, reported at the end
    errs = [ln for ln in err.splitlines() if ln.startswith("wheatnav segment: error:")]
    assert len(errs) == 2
    assert any("corrupt.png" in e for e in errs) and any("empty.jpg" in e and "empty file" in e for e in errs)
    recs = [json.loads(ln) for ln in out.splitlines()]
    names = sorted(r["image"].rsplit("/", 1)[-1] for r in recs)
    assert names == ["a.png", "deep.png", "gray.png", "rgba.png"]  # a_mask.png skipped
    for r in recs:
        assert {"image", "crop_fraction", "centroid_x", "steering_error", "crop_distance_m",
                "end_of_field"} <= set(r)
    a = next(r for r in recs if r["image"].endswith("a.png"))
    assert a["crop_fraction"] > 0.2 and a["centroid_x"] > 0.2
    m = cv2.imread(str(masks / "a_mask.png"), cv2.IMREAD_UNCHANGED)
    assert m.shape == gt.shape and m.dtype == np.uint8
    assert iou(m, gt) > 0.9
    # 16-bit and RGBA convert to the same frame as the 8-bit original
    for name in ("deep", "rgba"):
        assert (cv2.imread(str(masks / f"{name}_mask.png"), 0) == m).all()
    # grayscale has no hue: documented conversion, no crop found
    g = next(r for r in recs if r["image"].endswith("gray.png"))
    assert g["crop_fraction"] == 0.0 and g["centroid_x"] is None
    fig = cv2.imread(str(figs / "a_fig.png"))
    assert fig.shape[1] == 3 * 320 + 8


def test_segment_uses_sidecar_camera_unless_flags_override(tmp_path, capsys):
    # a stand straight ahead whose foot is 2.0 m in front of the camera
    boxes = [(CAM.forward_m + 2.0, 14.0, -3.0, 3.0, 0.95)]
    img, _ = stand_image(CAM, boxes, straw=False, stubble=False)
    cv2.imwrite(str(tmp_path / "b.png"), img)
    (tmp_path / "b.json").write_text(json.dumps({"camera": CAM.to_dict()}))
    main(["segment", str(tmp_path / "b.png"), "--json"])
    side = json.loads(capsys.readouterr().out)
    assert side["crop_distance_m"] == pytest.approx(2.0, abs=0.1)
    main(["segment", str(tmp_path / "b.png"), "--json", "--camera-pitch", "15"])
    flag = json.loads(capsys.readouterr().out)
    assert flag["crop_distance_m"] > 3.0   # a shallower pitch puts the same row farther away
    (tmp_path / "b.json").unlink()
    main(["segment", str(tmp_path / "b.png"), "--json"])   # default CameraModel: 1.2 m, 20 deg
    dflt = json.loads(capsys.readouterr().out)
    assert abs(dflt["crop_distance_m"] - 2.0) > 0.3


def test_segment_bad_flag_and_missing_input(tmp_path, capsys):
    assert main(["segment", str(tmp_path / "nope.png")]) == 1
    assert "nope.png: no such file" in capsys.readouterr().err
    assert main(["segment", str(tmp_path), "--camera-pitch", "120"]) == 2
    assert "--camera-pitch=120.0: must be in" in capsys.readouterr().err


def test_segment_video(tmp_path, capsys):
    img, _ = stand_image(CAM, BOXES)
    path = tmp_path / "clip.avi"
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 5, (320, 240))
    assert vw.isOpened()
    for _ in range(3):
        vw.write(img)
    vw.release()
    masks = tmp_path / "m"
    assert main(["segment", str(path), "--json", "--masks-dir", str(masks)]) == 0
    recs = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    assert [r["frame"] for r in recs] == [0, 1, 2]
    assert all(r["crop_fraction"] > 0.2 for r in recs)
    assert sorted(p.name for p in masks.iterdir()) == [f"clip_{i:05d}_mask.png" for i in range(3)]


def test_to_bgr8_conversions_exact():
    g = np.array([[0, 128], [255, 7]], np.uint8)
    assert (vio.to_bgr8(g) == g[..., None]).all()
    d = np.array([[0, 65535], [257 * 128, 257]], np.uint16)
    assert vio.to_bgr8(d)[..., 0].tolist() == [[0, 255], [128, 1]]
    with pytest.raises(ValueError, match="empty image"):
        vio.to_bgr8(np.zeros((0, 5, 3), np.uint8), "x.png")
    with pytest.raises(ValueError, match="cannot decode"):
        vio.to_bgr8(None, "x.png")


def test_evaluate_on_a_tiny_labelled_set(tmp_path, capsys):
    d = tmp_path / "set"
    d.mkdir()
    codes = {"sky": 0, "soil": 1, "crop": 2, "stubble": 3, "straw": 4}
    for k in range(2):
        img, gt = stand_image(CAM, [(0.5 + k, 12.0, -6.0, -0.4, 0.95)], seed=k)
        cls = np.where(gt > 0, 2, 1).astype(np.uint8)
        straw = (img[..., 2] > 200) & (gt == 0)   # the scene's straw/stubble strokes
        cls[straw] = 4
        cv2.imwrite(str(d / f"f{k}.png"), img)
        cv2.imwrite(str(d / f"f{k}_mask.png"), gt)
        cv2.imwrite(str(d / f"f{k}_classes.png"), cls)
        (d / f"f{k}.json").write_text(json.dumps({"camera": CAM.to_dict(), "time": "09:30", "class_codes": codes,
                                                  "end_of_field": False, "conditions": ["straw"]}))
    assert main(["evaluate", str(d), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["groups"]["overall"]["n"] == 2
    assert s["groups"]["overall"]["pipeline"] > 0.9
    assert set(s["groups"]) == {"overall", "time 09:00", "cond straw"}
    assert s["rejection"]["pipeline"]["straw"] > 0.95
    assert s["end_of_field"]["pipeline"]["accuracy"] == 1.0
    assert main(["evaluate", str(d)]) == 0
    assert "| overall | 2 |" in capsys.readouterr().out
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["evaluate", str(empty)]) == 1


def test_bench_json_keys(capsys):
    assert main(["bench", "vision", "--frames", "3", "--synthetic", "--json"]) == 0
    recs = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    assert [(r["width"], r["height"]) for r in recs] == [(640, 480), (1280, 720)]
    for r in recs:
        assert r["pipeline_ms"] > 0 and r["cvtcolor_ms"] > 0
        assert r["ratio"] == pytest.approx(r["pipeline_ms"] / r["cvtcolor_ms"], rel=0.01)
        assert r["ratio_cpu"] == pytest.approx(r["pipeline_cpu_ms"] / r["cvtcolor_cpu_ms"], rel=0.01)
        assert set(r["stages_ms"]) == {"resample", "hsv", "colour", "lines", "shadow", "region", "upscale", "measure"}


def test_end_label_and_groups_from_renderer_labels(tmp_path):
    from wheatnav.vision.evaluate import end_label, frame_groups

    assert end_label({"end_of_field": True, "crop_front_distance_m": 5.0, "crop_run_end_m": 9.0}) is True
    assert end_label({"crop_front_distance_m": 0.9, "crop_run_end_m": 1.3}) is True
    assert end_label({"crop_front_distance_m": 0.9, "crop_run_end_m": 1.6}) is False
    assert end_label({"crop_front_distance_m": 0.9, "crop_run_end_m": None}) is False  # runs on past 60 m
    assert end_label({"crop_front_distance_m": None, "crop_run_end_m": None}) is None  # nothing ahead
    assert end_label({"time": "10:00"}) is None
    assert frame_groups({"time": "10:30", "presets": ["weeds", "straw"], "kind": "end"}) == [
        "time 10:00", "cond weeds", "cond straw", "kind end"]
    d = tmp_path / "ds"
    d.mkdir()
    (d / "dataset.json").write_text(json.dumps({"presets": ["unripe"], "classes": ["sky", "soil"]}))
    assert frame_groups({"time": "9:05"}, d) == ["time 09:00", "cond unripe"]
    (d / "dataset.json").write_text(json.dumps({"classes": ["sky", "soil"]}))
    assert frame_groups({"time": "16:59"}, d) == ["time 16:00", "set ds"]


def test_evaluate_reads_wheatnav_render_output(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["render", "--out", str(out), "--count", "3", "--quiet", "--seed", "5"]) == 0
    capsys.readouterr()
    metas = [json.loads(p.read_text()) for p in sorted(out.glob("0*.json"))]
    from wheatnav.vision.evaluate import end_label

    labelled = [m for m in metas if end_label(m) is not None]
    assert len(labelled) >= 1   # a frame with crop straight ahead gets a derived label
    assert main(["evaluate", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["groups"]["overall"]["n"] == 3
    assert s["groups"]["overall"]["pipeline"] > 0.8
    assert "set r" in s["groups"] and any(g.startswith("kind ") for g in s["groups"])
    assert s["end_of_field"].get("pipeline", {}).get("n", 0) == len(labelled)


def test_corrupt_file_gives_only_one_stderr_line(tmp_path, capfd):
    """OpenCV's decoder chatter (written straight to fd 2) must not follow the one-line error."""
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\nxxxx")
    vid = tmp_path / "broken.mp4"
    vid.write_bytes(b"\x00\x00\x00\x18ftypmp42 not a video")
    rc = main(["segment", str(bad), str(vid), "--json"])
    out, err = capfd.readouterr()
    assert rc == 1 and out == ""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 2, lines
    assert "broken.png" in lines[0] and "cannot decode" in lines[0]
    assert "broken.mp4" in lines[1]


def test_segment_folder_without_images_is_a_bad_input(tmp_path, capsys):
    # a wrong folder used to give "segmented 0 frame(s)" and exit 0
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "readme.txt").write_text("no images here")
    img, _ = stand_image(CAM, BOXES)
    cv2.imwrite(str(tmp_path / "a.png"), img)
    rc = main(["segment", str(tmp_path / "empty"), str(tmp_path / "notes"), str(tmp_path / "a.png")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 1
    assert err[0] == f"wheatnav segment: error: {tmp_path / 'empty'}: folder holds no image or video"
    assert err[1] == f"wheatnav segment: error: {tmp_path / 'notes'}: folder holds no image or video"
    assert err[2] == "segmented 1 frame(s); 2 bad input(s)"


def test_evaluate_without_labelled_frames_names_the_folder(tmp_path, capsys):
    assert main(["evaluate", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1] == f"wheatnav evaluate: error: {tmp_path}: no labelled frames (<stem>.png with <stem>_mask.png) found"
