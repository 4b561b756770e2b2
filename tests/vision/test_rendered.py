"""Rendered scenes (the project's renderer) checked against ranges."""

import math

import numpy as np
import pytest

import wheatnav.sim.render as sim
from wheatnav.camera import Pose2D
from wheatnav.vision import observe
from wheatnav.vision.evaluate import iou


@pytest.fixture(scope="module")
def scene():
    from wheatnav.sim.scenario import load_scenario
    from wheatnav.sim.world import World

    scn = load_scenario(None, {"seed": 5, "field.length_m": 14.0, "field.width_m": 8.0, "sun.time": "11:00",
                               "stubble.precut_fraction": 0.25})
    world = World.from_scenario(scn)
    return scn, world, sim.Renderer(world, scn)


@pytest.mark.parametrize("time_", ["09:00", "13:00", "16:00"])
def test_rendered_edge_frames_mask_centroid_edge(scene, time_):
    scn, world, _ = scene
    ren = sim.Renderer(world, scn.with_overrides({"sun.time": time_}))
    cam = scn.camera_model()
    edge_y = scn.field.width_m * 0.25
    ious, cerr, eerr = [], [], []
    for k, x in enumerate((9.0, 6.5, 4.0)):
        # camera 0.5 m left of the cut/uncut edge, heading west, crop on the right
        hd = math.pi + math.radians((-3, 0, 3)[k])
        pose = Pose2D(x + cam.forward_m, edge_y - 0.5, hd)
        r = ren.render(pose, frame_index=k)
        obs = observe(r.image, cam)
        ious.append(iou(obs.mask, r.mask))
        gx = np.nonzero(r.mask)[1].mean()
        cerr.append(abs(obs.centroid_x - (gx - (cam.width - 1) / 2) / ((cam.width - 1) / 2)))
        lab = r.labels["edge_lateral_m"]
        if lab is not None and obs.edge_offset_m is not None:
            eerr.append(abs(obs.edge_offset_m - lab))
        assert obs.end_of_field is False          # the pass goes on for > 3 m
    # the harvester's own shadow beside the stand's foot is the main loss here (see docs/vision.md)
    assert np.mean(ious) > 0.8 and min(ious) > 0.75
    assert max(cerr) < 0.2     # 16:00: the back-lit far field is partly missed
    assert len(eerr) >= 2 and np.median(eerr) < 0.15


def test_rendered_field_end_cue(scene):
    scn, world, ren = scene
    cam = scn.camera_model()
    edge_y = scn.field.width_m * 0.25
    # the standing crop along the edge ends at x = 0: camera 0.6 m before it
    pose = Pose2D(0.6 + cam.forward_m, edge_y - 0.5, math.pi)
    obs = observe(ren.render(pose).image, cam)
    assert obs.end_of_field is True


def test_rendered_cast_shadow_on_similar_soil_is_not_crop():
    # soil close to wheat's colour (similarity 0.7), 10:30: the stand along the field's north
    # border casts its shadow on the path, and shaded soil passes the S - V score. The camera
    # 0.95 m off the border (a drifted harvester) sees the shadow strip in its near rows.
    from wheatnav.sim.scenario import load_scenario
    from wheatnav.sim.world import CLASS_NAMES, World
    from wheatnav.vision import load_profile
    from wheatnav.vision.observe import with_profile_overrides

    scn = load_scenario(None, {"seed": 23, "soil.similarity": 0.7, "field.length_m": 12.0, "field.width_m": 8.0,
                               "field.neighbour_depth_m": 3.0})
    world = World.from_scenario(scn)
    ren = sim.Renderer(world, scn)
    cam = scn.camera_model()
    on = with_profile_overrides(load_profile(None), lines={"shade_soil_cut": True})
    off = with_profile_overrides(on, lines={"shade_soil_cut": False})
    soil = CLASS_NAMES.index("soil")
    fp = {"on": 0, "off": 0}
    ious = {"on": [], "off": []}
    for k, x in enumerate((2.5, 5.0, 7.5)):
        r = ren.render(Pose2D(x - cam.forward_m, scn.field.width_m + 0.95, 0.0), frame_index=k)
        for name, prof in (("on", on), ("off", off)):
            obs = observe(r.image, cam, prof)
            ious[name].append(iou(obs.mask, r.mask))
            fp[name] += int(np.count_nonzero((obs.mask > 0) & (r.classes == soil)))
    # measured: soil taken for crop ~8800 px with the cut, ~12800 without; mean IoU 0.916 vs 0.908
    assert fp["on"] < 0.8 * fp["off"]
    assert np.mean(ious["on"]) > np.mean(ious["off"]) + 0.004 and min(ious["on"]) > 0.89
