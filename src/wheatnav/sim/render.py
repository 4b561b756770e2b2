"""Camera renderer of the field world, with a ground-truth mask and labels.

Algorithm (designed for one CPU core; inner loops in `wheatnav.sim._kernels`, numba)
-------------------------------------------------------------------------------------
The camera has no roll, so every vertical plane through the optical centre holds a fan of
lines of sight, and the world seen in it is a 1-D height profile along the ground. The
renderer works on an angular grid (azimuth columns x elevation rows):

1. For each azimuth column, sample the world's height raster at ground distances ``s_k``
   (2.5 cm steps near the camera, growing in proportion to the distance far away). Where the
   height jumps (a crop wall), bisect the sample interval on the raster so walls sit at the
   exact cell boundary.
2. Each sample k covers the elevations up to that of its top edge; walking front to back, the
   rows newly covered by sample k get k: the first sample each line of sight meets, with no
   per-pixel marching. A column stops once all its rows are covered.
3. Each image pixel looks up its column and row, then intersects its own exact ray with
   that sample: a vertical wall at ``s_k`` or the flat top of the volume (bare ground is
   intersected analytically). This yields the 3-D hit point, the class (mask) and the surface
   to shade, all from the same hit, so mask and pixels are aligned by construction.
4. Shading: cell colours and the lit fraction (a packed raster), a stalk/ear texture on walls
   indexed by (position along the wall, height / plant height), ear/soil/straw tiles on tops,
   sun and sky light, crop-cast shadows (updated where the world was cut), the harvester's own
   shadow, sky, haze and a distant tree line; then the camera (exposure, tone curve, noise),
   motion blur and JPEG.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from wheatnav.camera.model import CameraModel, Pose2D
from wheatnav.sim import _kernels as K
from wheatnav.sim import light as L
from wheatnav.sim.textures import (
    ear_top_texture,
    ground_detail_texture,
    stalk_wall_texture,
    stubble_wall_texture,
    value_noise,
)
from wheatnav.sim.world import NEIGHBOUR_CROP, World

S_MAX_M = 90.0  # farthest sampled ground distance; beyond it the last cell repeats to the horizon
STEP_NEAR_M = 0.025
STEP_FRAC = 0.011  # far sample spacing as a fraction of the distance
SURF_MAX = 2.4  # largest linear reflectance held by the packed surface raster
WALL_JUMP_M = 0.12  # height change that is refined to the exact cell boundary


@dataclass(frozen=True)
class RenderResult:
    """One rendered frame.

    Attributes
    ----------
    image : ndarray, (H, W, 3) uint8
        BGR frame after camera effects.
    mask : ndarray, (H, W) uint8
        255 where the line of sight meets standing ripe wheat (this field or a neighbour's).
    labels : dict
        JSON-ready ground truth (distances in metres, see `Renderer.labels`).
    classes : ndarray, (H, W) uint8
        Class id per pixel (`wheatnav.sim.world.CLASS_NAMES`).
    depth_m : ndarray, (H, W) float32
        Ground distance from the camera to the hit point (inf for sky).
    jpeg : bytes or None
        The camera's JPEG file (``image`` is its decoding); None when ``effects.jpeg_quality`` = 0.
    """

    image: np.ndarray
    mask: np.ndarray
    labels: dict
    classes: np.ndarray = field(repr=False, default=None)
    depth_m: np.ndarray = field(repr=False, default=None)
    jpeg: bytes | None = field(repr=False, default=None)


class _CameraTables:
    """Per-camera constant tables: pixel azimuth/elevation, angular grid, sample distances."""

    def __init__(self, cam: CameraModel, cell_m: float):
        self.cam = cam
        d = cam.pixel_rays(None).astype(np.float64)  # vehicle frame, x fwd, y left (yaw included)
        hor = np.hypot(d[..., 0], d[..., 1])
        hor = np.maximum(hor, 1e-9)
        phi = np.arctan2(d[..., 1], d[..., 0])
        te = d[..., 2] / hor
        e = np.arctan(te)
        self.phi = phi.astype(np.float32)
        self.cos_phi = np.cos(phi).astype(np.float32)
        self.sin_phi = np.sin(phi).astype(np.float32)
        self.tan_e = te.astype(np.float32)
        te_safe = np.where(np.abs(te) < 1e-7, -1e-7, te)
        self.inv_tan_e = (1.0 / te_safe).astype(np.float32)
        self.ground_s = np.where(te < 0, -cam.height_m / np.minimum(te, -1e-9), np.inf).astype(np.float32)
        self.far_s = np.maximum(S_MAX_M, -cam.height_m / np.minimum(te, -1e-6)).astype(np.float32)
        H, W = cam.height, cam.width
        # angular grid: columns ~ one per image column, rows finer than the pixel spacing
        self.n_phi = n_phi = int(W * 1.1) + 2
        self.phi0, phi1 = float(phi.min()), float(phi.max())
        self.dphi = (phi1 - self.phi0) / (n_phi - 1)
        self.phi_cols = (self.phi0 + self.dphi * np.arange(n_phi)).astype(np.float32)
        de_px = np.abs(np.diff(e, axis=0)).min() if H > 1 else 1e-3
        self.e0 = float(e.min()) - 1e-6
        e1 = float(e.max()) + 1e-6
        self.de = float(max(de_px * 0.75, 1e-5))
        self.n_e = int(math.ceil((e1 - self.e0) / self.de)) + 1
        jpix = np.clip(np.rint((phi - self.phi0) / self.dphi), 0, n_phi - 1).astype(np.int64)
        ipix = np.clip(np.floor((e - self.e0) / self.de).astype(np.int64), 0, self.n_e - 1)
        self.jpix = jpix.astype(np.int32)
        self.ipix = ipix.astype(np.int32)
        self.tan_rows = np.tan(self.e0 + self.de * np.arange(self.n_e)).astype(np.float64)
        # sample distances along each column
        # start next to the camera: a low camera may look at (or stand in) a stand taller than it
        s0 = 0.05
        s = [s0]
        while s[-1] < S_MAX_M:
            s.append(s[-1] + max(min(STEP_NEAR_M, cell_m), STEP_FRAC * s[-1]))
        self.s = np.asarray(s, np.float32)
        self.s_cells = (self.s / np.float32(cell_m))[:, None].astype(np.float32)
        self.K = len(s)
        f = cam.K[0, 0]
        self.focal_px = float(f)
        # vignetting factor per pixel (cos^4-like)
        rr = np.hypot(*np.meshgrid((np.arange(W) - (W - 1) / 2) / (W / 2), (np.arange(H) - (H - 1) / 2) / (W / 2)))
        self.vignette = (1.0 - 0.35 * rr**2).astype(np.float32)


class Renderer:
    """Renders frames of a `World` for a `Scenario`.

    Parameters
    ----------
    world : World
        The field (may be cut between renders; the renderer follows its changes).
    scenario : Scenario
        Light, camera and effect settings (``scenario.seed`` seeds the textures and noise).
    """

    def __init__(self, world: World, scenario):
        self.world = world
        self.scn = scenario
        self.sun = L.sun_state(scenario)
        self._tables: dict = {}
        rng = np.random.default_rng([int(scenario.seed), 0x2E4D])
        self.seed = int(scenario.seed)
        stems = scenario.crop.stem_density_per_m2
        # Textures, stored as uint8 display-space factors (255 = 2.0) and turned linear through a
        # 256-entry table in the kernel (small arrays stay in cache):
        # walls at 2.5 mm/texel along the wall x 160 rows over the plant height, then 48 rows of
        # stubble wall; a pre-filtered quarter-resolution wall for distant hits; 512 x 512 tiles
        # at 4 mm/texel seen from above (ears, soil, straw) and pre-filtered 128 x 128 tiles at
        # 16 mm/texel (ears, straw) for distant hits.
        self._tex_m = 0.0025
        self._tile_m = 0.003
        tw = 2048  # powers of two: the kernel wraps texture coordinates with a bit mask
        tn = 512
        # appearance that varies with the seed within realistic ranges (the vision is judged on
        # scenes it was not tuned on): camera exposure bias, sensor noise, stand density
        vr = np.random.default_rng([int(scenario.seed), 0x5EED])
        self._seed_ev = float(vr.uniform(-0.3, 0.3))
        self._seed_noise = float(vr.uniform(0.7, 1.4))
        stems_per_px = (0.55 + 0.25 * min(1.0, stems / 600.0)) * vr.uniform(0.85, 1.15)  # stems seen through the stand
        wall = stalk_wall_texture(rng, tw, 160, stems_per_px)
        stub = stubble_wall_texture(rng, tw, 48, 0.08 + 0.2 * scenario.stubble.density)
        # stubble is sparse: a tuft's cell has the ground's colour, so the stems get the straw
        # colour relative to the soil, and between them the ground shows (slightly shaded)
        ap = world.appearance
        ratio = np.asarray(ap.straw_bgr, np.float32) / np.maximum(np.asarray(ap.soil_bgr, np.float32), 1e-3)
        lum = stub.mean(axis=2, keepdims=True)
        alpha = np.clip((lum - 0.55) / 0.35, 0, 1)
        stub = alpha * ratio * (0.75 + 0.35 * lum) + (1 - alpha) * 0.85
        ears = ear_top_texture(rng, (tn, tn), self._tile_m, stems * 1.4)
        soil = ground_detail_texture(rng, (tn, tn), self._tile_m, "soil")
        straw = ground_detail_texture(rng, (tn, tn), self._tile_m, "straw")

        def wrap_down(t, f, both):
            """Pre-filter (wrapping) and shrink by f along x (and y if both)."""
            p = 4 * f
            pad = np.concatenate([t[:, -p:], t, t[:, :p]], axis=1)
            if both:
                pad = np.concatenate([pad[-p:], pad, pad[:p]], axis=0)
            b = cv2.GaussianBlur(pad, (0, 0), 0.6 * f, 0.6 * f if both else 0.01)
            b = b[p:-p, p:-p] if both else b[:, p:-p]
            h, w_ = b.shape[:2]
            return cv2.resize(b, (w_ // f, h // f if both else h), interpolation=cv2.INTER_AREA)

        def u8(t):
            return np.ascontiguousarray(np.clip(np.rint(t * 127.5), 0, 255).astype(np.uint8))

        self._walls = u8(np.concatenate([wall, stub], axis=0)[None])
        self._wall_far = u8(wrap_down(wall, 4, False)[None])
        self._tiles = u8(np.stack([ears, soil, straw]))
        self._tiles_far = u8(np.stack([wrap_down(ears, 4, True), wrap_down(straw, 4, True)]))
        self._tex_lut = (((np.arange(256) / 127.5) ** 2.2) * 1.25).astype(np.float32)
        # distant tree line: elevation tangent per world azimuth bin (4096 bins)
        if scenario.field.treeline:
            # crowns of trees 80-300 m away along field boundaries: rounded bumps of 0.5-3 deg
            # (tangent of the elevation per azimuth bin), in groups with open stretches between
            n = 4096
            az = np.arange(n) * (360.0 / n)
            prof = np.full(n, 0.15, np.float64)
            groups = value_noise(rng, (1, n), 160)[0] > 0.35
            for _ in range(260):
                c = rng.uniform(0, 360)
                if not groups[int(c / 360.0 * n) % n]:
                    continue
                wdt = rng.uniform(0.4, 2.2)
                hgt = rng.uniform(0.8, 3.2) * (0.6 + 0.4 * wdt / 2.2)
                d = (az - c + 180.0) % 360.0 - 180.0
                bump = hgt * np.sqrt(np.clip(1.0 - (d / wdt) ** 2, 0, 1)) ** 0.7
                prof = np.maximum(prof, bump)
            self._trees = np.tan(np.radians(prof)).astype(np.float32)
        else:
            self._trees = None
        self._noise_tiles: dict = {}
        sun = self.sun
        sin_el = max(math.sin(math.radians(sun.elevation_deg)), 0.0)
        cos_el = math.cos(math.radians(max(sun.elevation_deg, 0.0)))
        sdx, sdy = sun.direction[0], sun.direction[1]
        nrm = math.hypot(sdx, sdy) or 1.0
        haze = scenario.sun.haze
        self._hz = np.asarray([0.95, 0.93, 0.9]) * (0.6 * sun.direct + 0.8)
        self._light = np.concatenate([
            [sun.direct * sin_el, sun.direct * 0.3 * sin_el, sun.direct * 0.7 * cos_el, sdx / nrm, sdy / nrm,
             sun.ambient, 0.004 + 0.012 * haze, S_MAX_M], sun.sun_bgr, sun.sky_bgr, self._hz]).astype(np.float64)
        e = scenario.effects
        k = 0.25 * (1.0 - min(1.0, e.noon_overexposure * sin_el)) + 0.02
        self._fx = np.array([k, 0.4 * e.noise * self._seed_noise, e.noise * self._seed_noise], np.float64)
        n = 4096  # gamma 1/2.2 looked up at sqrt-spaced points (fine steps near black)
        self._lut = (((np.arange(n + 1) / n) ** 2) ** (1 / 2.2)).astype(np.float64)
        # shadow raster (1 = lit, 0 = in crop shadow), updated where the world changes
        # packed surface raster for the kernel: colour (uint8, gamma-encoded linear reflectance)
        # and lit fraction, one cache line per cell instead of three float rasters
        self._surf = np.empty(world.height.shape + (4,), np.uint8)
        self._surf[..., 3] = 255
        self._surf_lut = ((np.arange(256) / 255.0) ** 2.2 * SURF_MAX).astype(np.float32)
        self._encode_colour((0, world.geometry.rows, 0, world.geometry.cols))
        self._hmax = float(world.height.max()) if world.height.size else 0.0
        self._seen_changes = 0
        self._shadow_update((0, world.geometry.rows, 0, world.geometry.cols))
        self._seen_changes = len(world.changes)

    # ------------------------------------------------------------------ shadows
    def _shadow_update(self, rect) -> None:
        """Recompute the crop-cast shadow raster for cells whose sun-ward path crosses ``rect``."""
        sun = self.sun
        el = math.radians(max(sun.elevation_deg, 2.0))
        hmax = float(self._hmax)
        if hmax <= 0:
            return
        c = self.world.cell_m
        reach_m = min(hmax / math.tan(el), 6.0)
        R, C = self.world.height.shape
        sx, sy = sun.direction[0], sun.direction[1]
        norm = math.hypot(sx, sy) or 1.0
        ux, uy = sx / norm, sy / norm
        # cells shadowed by the changed block lie from it away from the sun, up to the reach
        rr = reach_m / c
        dr, dc = -uy * rr, -ux * rr
        r0, r1, c0, c1 = rect
        r0, r1 = max(0, int(r0 + min(0.0, dr)) - 2), min(R, int(math.ceil(r1 + max(0.0, dr))) + 2)
        c0, c1 = max(0, int(c0 + min(0.0, dc)) - 2), min(C, int(math.ceil(c1 + max(0.0, dc))) + 2)
        if r0 >= r1 or c0 >= c1:
            return
        pad = int(math.ceil(rr)) + 2
        blk = np.pad(self.world.height[max(0, r0 - pad):min(R, r1 + pad), max(0, c0 - pad):min(C, c1 + pad)],
                     ((max(0, pad - r0), max(0, r1 + pad - R)), (max(0, pad - c0), max(0, c1 + pad - C))),
                     mode="edge")
        hh, ww = r1 - r0, c1 - c0
        base = blk[pad:pad + hh, pad:pad + ww]
        over = np.full((hh, ww), -1.0, np.float32)
        tan_el = math.tan(el)
        step = 2.0  # cells per march step toward the sun
        n = int(rr / step) + 1
        for k in range(1, n + 1):
            t = k * step
            oy, ox = int(round(uy * t)), int(round(ux * t))
            sh = blk[pad + oy:pad + oy + hh, pad + ox:pad + ox + ww]
            np.maximum(over, sh - np.float32(t * c * tan_el), out=over)
        shade = np.clip((over - base) * np.float32(20.0), 0.0, 1.0)
        lit = 1.0 - cv2.GaussianBlur(shade, (0, 0), 1.0)
        self._surf[r0:r1, c0:c1, 3] = np.clip(lit * 255.0 + 0.5, 0, 255).astype(np.uint8)

    def _encode_colour(self, rect) -> None:
        r0, r1, c0, c1 = rect
        col = self.world.colour[r0:r1, c0:c1]
        enc = np.clip(col * np.float32(1.0 / SURF_MAX), 0, 1) ** np.float32(1 / 2.2)
        self._surf[r0:r1, c0:c1, :3] = np.clip(enc * 255.0 + 0.5, 0, 255).astype(np.uint8)

    def _sync_world(self) -> None:
        ch = self.world.changes
        if len(ch) > self._seen_changes:
            new = ch[self._seen_changes:]
            r0 = min(r[0] for r in new)
            r1 = max(r[1] for r in new)
            c0 = min(r[2] for r in new)
            c1 = max(r[3] for r in new)
            self._encode_colour((r0, r1, c0, c1))
            self._shadow_update((r0, r1, c0, c1))
            self._seen_changes = len(ch)

    def _tables_for(self, cam: CameraModel) -> _CameraTables:
        key = (cam.height_m, cam.pitch_deg, cam.yaw_deg, cam.hfov_deg, cam.width, cam.height,
               cam.camera_matrix, cam.dist_coeffs)
        t = self._tables.get(key)
        if t is None:
            t = _CameraTables(cam, self.world.cell_m)
            self._tables = {key: t}  # keep one: a run uses one camera
        return t

    # ------------------------------------------------------------------ public
    def render(self, pose: Pose2D, camera: CameraModel | None = None, *, speed_mps: float = 0.0,
               frame_index: int = 0, vehicle_shadow: bool = True) -> RenderResult:
        """Render the frame seen from ``pose``.

        Parameters
        ----------
        pose : Pose2D
            Vehicle reference pose (world metres, heading rad CCW from +x).
        camera : CameraModel, optional
            Defaults to the scenario's camera.
        speed_mps : float
            Vehicle speed, for motion blur.
        frame_index : int
            Seeds the per-frame sensor noise (same index -> same bytes).
        vehicle_shadow : bool
            Draw the harvester's own shadow.
        """
        cam = camera if camera is not None else self.scn.camera_model()
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.heading_rad)):
            raise ValueError(f"pose {pose!r}: coordinates must be finite")
        self._sync_world()
        T = self._tables_for(cam)
        w = self.world
        geo = w.geometry
        cpos = cam.position_world(pose)
        cx, cy, hc = float(cpos[0]), float(cpos[1]), float(cam.height_m)
        head = float(pose.heading_rad)
        S, Hh, Cl, first = K.trace_profiles(T.s, T.phi_cols, head, cx, cy, hc, w.height, w.cls,
                                            float(geo.x0_m), float(geo.y0_m), float(geo.cell_m),
                                            T.tan_rows, int(T.n_e), STEP_FRAC)
        veh = self._vehicle_box(pose) if vehicle_shadow else np.zeros(12)
        e = self.scn.effects
        rng = np.random.default_rng([self.seed, 0xF0, int(frame_index) & 0x7FFFFFFF])
        noff = rng.integers(0, 64, 2).astype(np.int64)
        sky = self._sky_image(T)
        fac = self._exposure(T)
        img, cls, depth, mask = K.shade_pixels(
            first, T.jpix, T.ipix, S, Hh, Cl, T.tan_e, T.ground_s, T.far_s, T.cos_phi, T.sin_phi, T.phi,
            np.array([cx, cy, hc, head]), w.cls, self._surf, self._surf_lut,
            np.array([geo.x0_m, geo.y0_m, geo.cell_m]), self._walls, self._wall_far, self._tiles,
            self._tiles_far, self._tex_lut,
            np.array([self._tex_m, self._tile_m, T.focal_px * self._tex_m * 2.5, T.focal_px * self._tile_m * 1.2]),
            self._light,
            sky, T._tree, self._trees if self._trees is not None else np.zeros(0, np.float32),
            veh, fac, self._lut, self._noise_tile(T), noff, self._fx)
        if e.exposure_time_ms > 0 and speed_mps > 0:
            # forward motion: image flow of the ground at the image centre, pixels per exposure
            d = max(cam.height_m / math.tan(math.radians(max(cam.pitch_deg, 5.0))), 0.5)
            flow = speed_mps * e.exposure_time_ms * 1e-3 * T.focal_px * cam.height_m / (d * d)
            img = L.motion_blur(img, flow)
        jpeg = None
        if e.jpeg_quality > 0:
            # the phone's JPEG: keep its bytes so a dataset stores exactly what the camera gave
            ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(e.jpeg_quality)])
            if not ok:  # pragma: no cover - cv2 always encodes uint8 BGR
                raise ValueError("JPEG encoding failed")
            jpeg = buf.tobytes()
            img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        labels = self.labels(pose, cam)
        return RenderResult(image=img, mask=mask, labels=labels, classes=cls, depth_m=depth, jpeg=jpeg)

    # ------------------------------------------------------------------ shading
    def _sky_image(self, T) -> np.ndarray:
        """Sky gradient and tree colours for a camera (depends only on pixel elevation), cached."""
        sky = getattr(T, "_sky", None)
        if sky is not None:
            return sky
        sun = self.sun
        haze = self.scn.sun.haze
        hz_col = np.asarray([0.95, 0.93, 0.9], np.float32) * np.float32(0.6 * sun.direct + 0.8)
        zen = np.asarray([0.85, 0.55, 0.35], np.float32) * np.float32(0.7 + 0.5 * sun.direct)
        t = np.clip(T.tan_e * 2.5, 0, 1)[..., None] ** 0.6
        t = t * (1 - 0.6 * haze)
        sky = (hz_col * (1 - t) + zen * t).astype(np.float32)
        h, w = T.tan_e.shape
        tn = value_noise(np.random.default_rng([self.seed, 5]), (h, w), 2.5)
        tree = np.asarray([0.16, 0.24, 0.20], np.float32) * np.float32(sun.direct * 0.6 + 0.4)
        tree = tree * (0.7 + 0.6 * tn[..., None])
        tree = tree * (1 - 0.5 * haze) + hz_col * 0.5 * haze
        T._sky = sky
        T._tree = tree.astype(np.float32)
        return sky

    def _vehicle_box(self, pose: Pose2D) -> np.ndarray:
        """The harvester's body as a shadow-casting box, packed for the kernel (see _kernels)."""
        v = self.scn.vehicle
        sun = self.sun
        el = math.radians(max(sun.elevation_deg, 3.0))
        sx, sy = sun.direction[0], sun.direction[1]
        n = math.hypot(sx, sy) or 1.0
        ch, sh = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        sf = (sx * ch + sy * sh) / n
        sl = (-sx * sh + sy * ch) / n
        return np.array([1.0, pose.x_m, pose.y_m, ch, sh, v.length_m - v.rear_m, -v.rear_m,
                         v.width_m / 2, v.body_height_m, sf, sl, 1.0 / math.tan(el)])

    def _exposure(self, T) -> np.ndarray:
        """Per-pixel exposure factor (auto exposure x white balance x vignetting), (H, W, 3), cached."""
        fac = getattr(T, "_fac", None)
        if fac is None:
            e = self.scn.effects
            sun = self.sun
            sin_el = max(math.sin(math.radians(sun.elevation_deg)), 0.05)
            wb = 1.0 + e.white_balance_error * np.random.default_rng([self.seed, 0xB]).uniform(-0.06, 0.06, 3)
            scene = sun.direct * sin_el + sun.ambient
            gain = 0.42 / max(scene, 0.05) if e.auto_exposure else 1.0
            # the phone meters the mean; a high sun's bright ground still clips: more gain near noon
            gain *= 1.0 + e.noon_overexposure * 1.3 * sin_el**4
            gain *= 2.0 ** (e.exposure_ev + self._seed_ev)
            vig = T.vignette[..., None] ** (e.vignetting * 2.0)
            fac = np.ascontiguousarray(vig * (wb * gain).astype(np.float32), np.float32)
            T._fac = fac
        return fac

    def _noise_tile(self, T) -> np.ndarray:
        H, W = T.tan_e.shape
        tile = self._noise_tiles.get((H, W))
        if tile is None:
            trng = np.random.default_rng([self.seed, 0x0153])
            tile = trng.standard_normal((H + 64, W + 64, 3)).astype(np.float32) * np.float32(0.012)
            self._noise_tiles = {(H, W): tile}
        return tile

    # ------------------------------------------------------------------ labels
    def labels(self, pose: Pose2D, camera: CameraModel | None = None) -> dict:
        """Ground truth for a pose, from the world raster (not from the image).

        Keys: ``crop_front_distance_m`` (camera foot point -> first standing crop of this field
        straight ahead, None if none within 60 m), ``crop_run_end_m`` (where that standing run
        ends), ``field_end_distance_m`` (camera foot point -> field boundary straight ahead,
        None if outside heading away), ``neighbour_distance_m`` (first neighbouring crop ahead),
        ``edge_lateral_m`` / ``edge_angle_deg`` (cut/uncut edge: left boundary of the standing
        crop on the vehicle's right, as a line in the vehicle frame fitted 1-5 m ahead; lateral
        offset at the camera foot point, + left; angle + CCW), ``standing_area_m2``, ``time``,
        ``sun_elevation_deg``, ``sun_azimuth_deg``, ``pose``, ``camera``.
        """
        cam = camera if camera is not None else self.scn.camera_model()
        w = self.world
        geo = w.geometry
        cpos = cam.position_world(pose)
        ch, sh = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        step = geo.cell_m / 2
        ds = np.arange(0.0, 60.0, step)
        xs = cpos[0] + ds * ch
        ys = cpos[1] + ds * sh
        r, c = geo.world_to_grid(xs, ys)
        ok = (r >= 0) & (r < geo.rows) & (c >= 0) & (c < geo.cols)
        rc, cc = np.clip(r, 0, geo.rows - 1), np.clip(c, 0, geo.cols - 1)
        stand = w.standing[rc, cc] & ok
        nb = (w.cls[rc, cc] == NEIGHBOUR_CROP) & ok

        def first(a):
            i = np.flatnonzero(a)
            return float(ds[i[0]]) if i.size else None

        front = first(stand)
        run_end = None
        if front is not None:
            i0 = int(np.flatnonzero(stand)[0])
            rest = np.flatnonzero(~stand[i0:])
            run_end = float(ds[i0 + rest[0]]) if rest.size else None
        # field boundary straight ahead (ray exit of the rectangle)
        fend = _ray_rect_exit(cpos[0], cpos[1], ch, sh, w.length_m, w.width_m)
        edge_off, edge_ang, pts = self._edge_line(cpos, pose, ch, sh)
        sun = self.sun
        return {
            "crop_front_distance_m": front,
            "crop_run_end_m": run_end,
            "field_end_distance_m": fend,
            "neighbour_distance_m": first(nb),
            "edge_lateral_m": edge_off,
            "edge_angle_deg": edge_ang,
            "edge_points_m": pts,
            "standing_area_m2": self._standing_area(),
            "time": self.scn.sun.time,
            "date": self.scn.sun.date,
            "sun_elevation_deg": round(sun.elevation_deg, 3),
            "sun_azimuth_deg": round(sun.azimuth_deg, 3),
            "pose": {"x_m": pose.x_m, "y_m": pose.y_m, "heading_rad": pose.heading_rad},
            "camera": cam.to_dict(),
            "seed": self.seed,
        }

    def _standing_area(self) -> float:
        # summing the standing raster costs ~1 ms: redo it only when the world was cut
        key = (id(self.world), self.world.version, len(self.world.changes))
        if getattr(self, "_area_key", None) != key:
            self._area_key = key
            self._area = self.world.standing_area_m2()
        return self._area

    def _edge_line(self, cpos, pose, ch, sh):
        w = self.world
        geo = w.geometry
        lat = np.arange(4.0, -6.0, -geo.cell_m / 2)  # left to right, vehicle frame
        want = -self.scn.vehicle.width_m / 2
        pts = []
        for d in np.arange(1.0, 5.01, 0.5):
            px = cpos[0] + d * ch - lat * sh
            py = cpos[1] + d * sh + lat * ch
            r, c = geo.world_to_grid(px, py)
            ok = (r >= 0) & (r < geo.rows) & (c >= 0) & (c < geo.cols)
            st = w.standing[np.clip(r, 0, geo.rows - 1), np.clip(c, 0, geo.cols - 1)] & ok
            # transitions not-standing (left) -> standing (right)
            tr = np.flatnonzero(~st[:-1] & st[1:])
            if tr.size == 0:
                continue
            ys = (lat[tr] + lat[tr + 1]) / 2
            yb = float(ys[np.argmin(np.abs(ys - want))])
            pts.append((float(d), yb))
        if len(pts) < 3:
            return None, None, [list(p) for p in pts]
        a = np.asarray(pts)
        # robust line: fit, drop points > 0.3 m off, refit
        b, a0 = np.polyfit(a[:, 0], a[:, 1], 1)
        res = np.abs(a[:, 1] - (a0 + b * a[:, 0]))
        keep = res < 0.3
        if keep.sum() >= 3 and not keep.all():
            b, a0 = np.polyfit(a[keep, 0], a[keep, 1], 1)
        return float(a0), float(math.degrees(math.atan(b))), [list(p) for p in pts]


def _ray_rect_exit(x, y, dx, dy, L_, W_):
    """Distance along (dx, dy) from (x, y) to where the ray leaves the rectangle [0,L]x[0,W]; None if never inside."""
    tmin, tmax = 0.0, math.inf
    for p, d, lo, hi in ((x, dx, 0.0, L_), (y, dy, 0.0, W_)):
        if abs(d) < 1e-12:
            if not (lo <= p <= hi):
                return None
            continue
        t1, t2 = (lo - p) / d, (hi - p) / d
        tmin, tmax = max(tmin, min(t1, t2)), min(tmax, max(t1, t2))
    if tmax < tmin or tmax <= 0:
        return None
    return float(tmax)
