import math

import numpy as np
import pytest
from shapely.geometry import box

from wheatnav.camera.model import CameraModel, Pose2D
from wheatnav.sim.render import Renderer
from wheatnav.sim.world import CROP, SOIL, World

PLAIN = {
    "field.neighbour_north": "none", "field.neighbour_south": "none", "field.neighbour_east": "none",
    "field.neighbour_west": "none", "field.treeline": False, "weeds.in_gap": 0.0,
    "effects.noise": 0.0, "effects.jpeg_quality": 0, "effects.vignetting": 0.0,
}


def _empty_world(scn):
    """The scenario's world with every volume removed (flat soil), for hand-placed plants."""
    w = World.from_scenario(scn)
    w.height[:] = 0.0
    w.cls[:] = SOIL
    w.standing[:] = False
    return w


def _place(w, x0, x1, y0, y1, h, colour=None):
    geo = w.geometry
    r0, c0 = geo.world_to_grid(x0 + 1e-6, y0 + 1e-6)
    r1, c1 = geo.world_to_grid(x1 - 1e-6, y1 - 1e-6)
    sl = (slice(int(r0), int(r1) + 1), slice(int(c0), int(c1) + 1))
    w.height[sl] = h
    w.cls[sl] = CROP
    w.standing[sl] = True
    if colour is not None:
        w.colour[sl] = colour


@pytest.fixture(scope="module")
def plain(small_scenario):
    return small_scenario.with_overrides(PLAIN)


@pytest.mark.parametrize("d", [3.0, 4.5, 7.0])
def test_plant_image_height_is_f_h_over_d_level_camera(plain, d):
    # camera below the ear tips, so only the stand's front face is seen (not its top)
    scn = plain.with_overrides({"camera.pitch_deg": 0.0, "camera.forward_m": 0.0, "camera.height_m": 0.8})
    w = _empty_world(scn)
    h = 1.0
    _place(w, 1.0 + d, 1.0 + d + 0.3, 2.5, 3.5, h)  # a 1 m wide stand at ground distance d ahead
    r = Renderer(w, scn)
    cam = scn.camera_model()
    res = r.render(Pose2D(1.0, 3.0, 0.0), cam)
    rows = np.nonzero(res.mask[:, cam.width // 2])[0]
    assert rows.size
    measured = rows.max() - rows.min() + 1
    assert abs(measured - cam.focal_px * h / d) <= 1.0


@pytest.mark.parametrize("pitch,d", [(20.0, 3.0), (15.0, 4.0), (10.0, 6.0)])
def test_plant_image_height_pitched_matches_camera_model(plain, pitch, d):
    scn = plain.with_overrides({"camera.pitch_deg": pitch, "camera.forward_m": 0.0, "camera.height_m": 0.8})
    w = _empty_world(scn)
    _place(w, 1.0 + d, 1.0 + d + 0.3, 2.5, 3.5, 0.95)
    res = Renderer(w, scn).render(Pose2D(1.0, 3.0, 0.0))
    cam = scn.camera_model()
    rows = np.nonzero(res.mask[:, cam.width // 2])[0]
    measured = rows.max() - rows.min() + 1
    assert abs(measured - cam.apparent_height_px(0.95, d)) <= 1.0


def test_ground_hits_round_trip_camera_model_within_1mm(plain):
    w = _empty_world(plain)
    r = Renderer(w, plain)
    pose = Pose2D(2.0, 1.0, 0.7)
    cam = plain.camera_model()
    res = r.render(pose)
    rng = np.random.default_rng(0)
    rows = rng.integers(cam.horizon_row() + 40, cam.height, 300)
    cols = rng.integers(0, cam.width, 300)
    gx, gy = cam.pixel_to_ground(rows, cols, pose)
    c = cam.position_world(pose)
    d_model = np.hypot(gx - c[0], gy - c[1])
    assert np.all(np.abs(res.depth_m[rows, cols] - d_model) < 1e-3)
    # and ground point -> pixel -> ground
    pr, pc = cam.ground_to_pixel(gx, gy, pose)
    x2, y2 = cam.pixel_to_ground(pr, pc, pose)
    assert np.max(np.hypot(x2 - gx, y2 - gy)) < 1e-3


def test_mask_aligned_with_rendered_pixels(plain):
    w = _empty_world(plain)
    w.colour[:] = np.array([0.8, 0.05, 0.05], np.float32)  # soil blue (BGR)
    _place(w, 3.0, 5.0, 2.0, 5.0, 1.0, colour=np.array([0.05, 0.05, 0.8], np.float32))  # crop red
    r = Renderer(w, plain)
    res = r.render(Pose2D(1.0, 3.5, 0.2), vehicle_shadow=False)
    img = res.image.astype(int)
    red = img[..., 2] > img[..., 0]
    m = res.mask > 0
    assert m.sum() > 5000
    disagree = red ^ m
    # colours may blend (bilinear texture lookups, JPEG off) only within 2 px of the mask boundary
    import cv2

    k = np.ones((5, 5), np.uint8)
    edge = cv2.dilate(m.astype(np.uint8), k) - cv2.erode(m.astype(np.uint8), k)
    assert (disagree & (edge == 0)).sum() <= 0.001 * m.sum()


def test_determinism_same_bytes_and_noise_varies_with_frame(small_scenario):
    r1 = Renderer(World.from_scenario(small_scenario), small_scenario)
    r2 = Renderer(World.from_scenario(small_scenario), small_scenario)
    pose = Pose2D(7.5, -0.5, math.pi)
    a = r1.render(pose, frame_index=3)
    b = r2.render(pose, frame_index=3)
    assert a.image.tobytes() == b.image.tobytes() and a.mask.tobytes() == b.mask.tobytes()
    c = r1.render(pose, frame_index=4)
    assert c.image.tobytes() != a.image.tobytes()
    assert np.array_equal(c.mask, a.mask)


def test_labels_vs_geometry(small_scenario):
    scn = small_scenario.with_overrides(PLAIN)
    w = World.from_scenario(scn)
    r = Renderer(w, scn)
    cam = scn.camera_model()
    # facing the south crop front from the gap, camera foot point 1.5 m from the field edge
    pose = Pose2D(4.0, -1.5 - cam.forward_m, math.pi / 2)
    lab = r.render(pose).labels
    assert lab["crop_front_distance_m"] == pytest.approx(1.5, abs=0.08)
    assert lab["field_end_distance_m"] == pytest.approx(1.5 + 6.0, abs=1e-6)
    # the mask's lowest crop row in the centre column matches the labelled distance
    res = r.render(pose)
    rows = np.nonzero(res.mask[:, cam.width // 2])[0]
    foot_row, _ = cam.ground_to_pixel(lab["crop_front_distance_m"] + cam.forward_m, 0.0)
    assert abs(rows.max() - foot_row) <= 2.5
    # driving west along the south edge, 0.5 m south of it: edge 0.5 m to the right
    along = Pose2D(6.0, -0.5, math.pi)
    lab = r.labels(along)
    assert lab["edge_lateral_m"] == pytest.approx(-0.5, abs=0.08)
    assert abs(lab["edge_angle_deg"]) < 2.0
    assert lab["crop_front_distance_m"] is None
    # after a 1 m round is cut, the edge moves 1 m north
    w.cut(box(0, 0, 8, 1.0))
    lab = r.labels(Pose2D(6.0, 0.5, math.pi))
    assert lab["edge_lateral_m"] == pytest.approx(-0.5, abs=0.08)
    # inside the field heading west: the field ends x metres ahead of the camera foot point
    lab = r.labels(Pose2D(6.0, 3.0, math.pi))
    assert lab["field_end_distance_m"] == pytest.approx(6.0 - cam.forward_m, abs=1e-6)


def test_partial_harvest_shows_stubble_and_no_mask_there(small_scenario):
    w = World.from_scenario(small_scenario)
    r = Renderer(w, small_scenario)
    pose = Pose2D(7.0, 0.5, math.pi)
    before = r.render(pose)
    w.cut(box(0, 0, 8, 2.0))
    after = r.render(pose)
    assert after.mask.mean() < before.mask.mean() - 20
    from wheatnav.sim.world import STRAW, STUBBLE

    cls = after.classes
    assert ((cls == STUBBLE) | (cls == STRAW)).mean() > 0.05
    assert not np.any((after.mask > 0) & ((cls == STUBBLE) | (cls == STRAW)))


def test_camera_sizes_and_bad_pose(small_scenario):
    r = Renderer(World.from_scenario(small_scenario), small_scenario)
    cam = CameraModel(height_m=1.4, pitch_deg=25, hfov_deg=60, width=320, height=200)
    res = r.render(Pose2D(4, -1, math.pi / 2), cam)
    assert res.image.shape == (200, 320, 3) and res.mask.shape == (200, 320)
    assert set(np.unique(res.mask)) <= {0, 255}
    with pytest.raises(ValueError, match="pose"):
        r.render(Pose2D(float("nan"), 0, 0))


def test_low_camera_inside_the_stand_sees_crop_everywhere(small_scenario):
    scn = small_scenario.with_overrides({**PLAIN, "camera.height_m": 0.7, "camera.pitch_deg": -5.0})
    w = World.from_scenario(scn)
    res = Renderer(w, scn).render(Pose2D(4.0, 3.0, 0.3))
    assert res.mask.mean() / 255 > 0.99
    # and from the gap it sees the stand's wall rise above the horizon
    res = Renderer(w, scn).render(Pose2D(4.0, -1.5, math.pi / 2))
    cam = scn.camera_model()
    rows = np.nonzero(res.mask[:, cam.width // 2])[0]
    assert rows.size and rows.min() < cam.horizon_row()


def test_harvester_shadow_falls_ahead_with_the_sun_behind(small_scenario):
    # 09:00: sun in the east (behind a vehicle heading west), so the body's shadow lies ahead
    scn = small_scenario.with_overrides({**PLAIN, "sun.time": "09:00"})
    w = World.from_scenario(scn)
    w.cut(box(0, 0, 8, 2.0))
    r = Renderer(w, scn)
    pose = Pose2D(7.5, 1.0, math.pi)
    lit = r.render(pose, vehicle_shadow=False)
    shaded = r.render(pose, vehicle_shadow=True)
    assert np.array_equal(lit.mask, shaded.mask)
    g_lit = lit.image[-60:, 280:360].astype(float).mean()
    g_sh = shaded.image[-60:, 280:360].astype(float).mean()
    assert g_sh < 0.7 * g_lit
    morning_px = (np.abs(lit.image.astype(int) - shaded.image).max(axis=2) > 20).sum()
    # noon: the sun is high in the south, the short shadow falls beside the body, mostly out of view
    noon = small_scenario.with_overrides({**PLAIN, "sun.time": "12:06"})
    r2 = Renderer(w, noon)
    a = r2.render(pose, vehicle_shadow=False).image.astype(int)
    b = r2.render(pose, vehicle_shadow=True).image.astype(int)
    noon_px = (np.abs(a - b).max(axis=2) > 20).sum()
    assert morning_px > 5000 and noon_px < 0.3 * morning_px


def test_unripe_wheat_and_weeds_render_green_on_walls_and_tops(small_scenario):
    # Green plants are green all over: their stalk walls and tops keep the cell's green hue
    # (G > R in the picture), while ripe wheat beside them renders golden (R > G).
    from wheatnav.sim.world import UNRIPE, WEED

    scn = small_scenario.with_overrides({**PLAIN, "sun.time": "11:00"})
    w = _empty_world(scn)
    ap = w.appearance
    _place(w, 5.0, 7.0, 0.5, 2.0, 0.9)                                    # ripe wheat (its own colour)
    _place(w, 5.0, 7.0, 2.0, 3.5, 0.85, np.asarray(ap.unripe_bgr, np.float32))
    _place(w, 5.0, 7.0, 3.5, 5.0, 0.5, np.asarray(ap.weed_bgr, np.float32))
    geo = w.geometry
    for (y0, y1), code in (((2.0, 3.5), UNRIPE), ((3.5, 5.0), WEED)):
        r0, c0 = geo.world_to_grid(5.0 + 1e-6, y0 + 1e-6)
        r1, c1 = geo.world_to_grid(7.0 - 1e-6, y1 - 1e-6)
        w.cls[int(r0):int(r1) + 1, int(c0):int(c1) + 1] = code
    res = Renderer(w, scn).render(Pose2D(1.5, 2.75, 0.0))
    img = res.image.astype(np.float64)

    def chroma(code):
        sel = res.classes == code
        assert sel.sum() > 2000, code
        g, r = img[..., 1][sel].mean(), img[..., 2][sel].mean()
        return g / (g + r)

    ripe = chroma(CROP)
    assert ripe < 0.45                                   # golden: red above green
    # this seed's unripe cell is a yellow-green (hue 62 deg), its weeds green (83 deg); drawn
    # with the ripe stalk/ear tints they came out at +0.023 / +0.044 (unripe at hue ~41 deg,
    # the ripe wheat's), with the plants' own colour at +0.055 / +0.076
    assert chroma(UNRIPE) - ripe > 0.045
    assert chroma(WEED) - ripe > 0.06
