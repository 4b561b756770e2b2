"""Camera renderer of the field world, with a ground-truth mask and labels.

Algorithm (designed for one CPU core, float32, cv2)
--------------------------------------------------
The camera has no roll, so every vertical plane through the optical centre holds a fan of
lines of sight, and the world seen in it is a 1-D height profile along the ground. The
renderer works on an angular grid (azimuth columns x elevation rows):

1. For each azimuth column, sample the world's height raster at ground distances ``s_k``
   (2 cm steps near the camera, growing in proportion to the distance far away). Where the
   height jumps (a crop wall), bisect the sample interval on the raster so walls sit at the
   exact cell boundary.
2. Each sample k covers the elevations up to that of its top edge; the running maximum over
   k (front to back) gives, per elevation row, the first sample the line of sight meets
   (a bincount + cumsum, no per-pixel marching).
3. Each image pixel looks up its column and row, then intersects its own exact ray with
   that sample: a vertical wall at ``s_k`` or the flat top of the volume (ground = height 0).
   This yields the 3-D hit point, the class (mask) and the surface to shade, all from the
   same hit, so mask and pixels are aligned by construction.
4. Shading: cell colours (cv2.remap of world rasters), a stalk/ear texture on walls indexed
   by (position along the wall, height / plant height), sun and sky light, crop-cast shadows
   (a shadow raster updated where the world was cut) and the harvester's own shadow; sky,
   haze and a distant tree line; then camera effects (exposure, noise, motion blur, JPEG).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
from shapely.geometry import Polygon, box

from wheatnav.camera.model import CameraModel, Pose2D
from wheatnav.sim import light as L
from wheatnav.sim.textures import stalk_wall_texture, value_noise
from wheatnav.sim.world import BACKGROUND, CROP, NEIGHBOUR_CROP, SKY, World

S_MAX_M = 90.0  # farthest sampled ground distance; beyond it the last cell repeats to the horizon
STEP_NEAR_M = 0.025
STEP_FRAC = 0.011  # far sample spacing as a fraction of the distance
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
    """

    image: np.ndarray
    mask: np.ndarray
    labels: dict
    classes: np.ndarray = field(repr=False, default=None)
    depth_m: np.ndarray = field(repr=False, default=None)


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
        self.grid_index = (jpix * self.n_e + ipix).astype(np.int64).ravel()
        # sample distances along each column
        hcam = cam.height_m
        emin = float(e.min())
        s0 = 0.9 * hcam / math.tan(-emin) if emin < -1e-3 else 0.05
        s0 = max(0.05, min(s0, 5.0))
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
        # wall texture: 4 m of wall at 2.5 mm/texel horizontally, 160 rows over the plant height
        self._tex_m = 0.0025
        self._tex_w = 1600
        stems_per_px = math.sqrt(stems) * self._tex_m * 1.4
        wall = stalk_wall_texture(rng, self._tex_w, 160, stems_per_px)
        wall = np.clip(wall, 0, 2) ** 2.2 * 1.25  # display-space factors -> linear, brighter stems
        # pre-filtered level for distant walls (horizontal wrap: blur a tiled copy)
        tiled = np.concatenate([wall[:, -32:], wall, wall[:, :32]], axis=1)
        blur = cv2.GaussianBlur(tiled, (0, 0), 4.0, 1.5)[:, 32:-32]
        self._tex_rows = wall.shape[0]
        one = np.ones((6, wall.shape[1], 3), np.float32)
        self._atlas = np.ascontiguousarray(np.concatenate([wall, blur, one], axis=0), np.float32)
        # distant tree line: elevation tangent per world azimuth bin (4096 bins)
        if scenario.field.treeline:
            n = 4096
            prof = value_noise(rng, (1, n), 40)[0] * 0.6 + value_noise(rng, (1, n), 7)[0] * 0.4
            gaps = value_noise(rng, (1, n), 120)[0]
            self._trees = np.where(gaps > 0.3, (prof * 11.0 + 3.0) / 180.0, 1.0 / 180.0).astype(np.float32)
        else:
            self._trees = None
        self._noise = rng.standard_normal((2, 1)).astype(np.float32)  # placeholder; tile made per size
        self._noise_tiles: dict = {}
        # shadow raster (1 = lit, 0 = in crop shadow), updated where the world changes
        self._shadow = np.ones(world.height.shape, np.float32)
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
        self._shadow[r0:r1, c0:c1] = 1.0 - cv2.GaussianBlur(shade, (0, 0), 1.0)

    def _sync_world(self) -> None:
        ch = self.world.changes
        if len(ch) > self._seen_changes:
            new = ch[self._seen_changes:]
            r0 = min(r[0] for r in new)
            r1 = max(r[1] for r in new)
            c0 = min(r[2] for r in new)
            c1 = max(r[3] for r in new)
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

    # ------------------------------------------------------------------ geometry core
    def _trace(self, cam: CameraModel, pose: Pose2D, T: _CameraTables):
        """Per-pixel hit: class, hit point, wall flag, plant height at the hit, ground distance."""
        w = self.world
        geo = w.geometry
        inv_c = np.float32(1.0 / geo.cell_m)
        s_c = T.s_cells
        cpos = cam.position_world(pose)
        cx, cy, hc = float(cpos[0]), float(cpos[1]), float(cam.height_m)
        head = pose.heading_rad
        ang = T.phi_cols + np.float32(head)
        ca, sa = np.cos(ang).astype(np.float32), np.sin(ang).astype(np.float32)
        s = T.s[:, None]
        gx = s_c * ca[None, :]
        gx += np.float32((cx - geo.x0_m) / geo.cell_m - 0.5)
        gy = s_c * sa[None, :]
        gy += np.float32((cy - geo.y0_m) / geo.cell_m - 0.5)
        hgt = cv2.remap(w.height, gx, gy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        cls_prof = cv2.remap(w.cls, gx, gy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        K, NP = hgt.shape
        S = np.broadcast_to(s, (K, NP)).copy()
        # refine walls: bisect the sample interval where the height jumps
        jump = np.abs(np.diff(hgt, axis=0)) > WALL_JUMP_M
        kk, jj = np.nonzero(jump)
        if kk.size:
            k1 = kk + 1
            lo = T.s[kk].astype(np.float64)
            hi = T.s[k1].astype(np.float64)
            h_lo = hgt[kk, jj]
            h_hi = hgt[k1, jj]
            mid_thr = (h_lo + h_hi) * 0.5
            rising = h_hi > h_lo
            ox = cx - geo.x0_m
            oy = cy - geo.y0_m
            cdir, sdir = ca[jj].astype(np.float64), sa[jj].astype(np.float64)
            Hm = w.height
            Rr, Cc = Hm.shape
            for _ in range(7):
                m = (lo + hi) * 0.5
                ix = np.clip(np.floor((ox + m * cdir) / geo.cell_m).astype(np.int64), 0, Cc - 1)
                iy = np.clip(np.floor((oy + m * sdir) / geo.cell_m).astype(np.int64), 0, Rr - 1)
                hm = Hm[iy, ix]
                past = np.where(rising, hm > mid_thr, hm < mid_thr)
                hi = np.where(past, m, hi)
                lo = np.where(past, lo, m)
            S[k1, jj] = hi.astype(np.float32)
        # top edge of each span: near edge if the volume is taller than the camera, else far edge
        S_end = np.empty_like(S)
        S_end[:-1] = S[1:]
        S_end[-1] = S[-1] * (1 + STEP_FRAC)
        tall = hgt >= hc
        t_top = (hgt - np.float32(hc)) / np.where(tall, S, S_end)
        e_top = np.arctan(t_top)
        rk = (e_top - np.float32(T.e0)) * np.float32(1.0 / T.de) + np.float32(1.0)
        np.clip(rk, 0, T.n_e, out=rk)
        # bare ground (height 0) is intersected analytically per pixel; only volumes cover rows
        rk *= hgt > 0
        Rk = rk.astype(np.int16)
        np.maximum.accumulate(Rk, axis=0, out=Rk)
        # rows [Rk[k-1], Rk[k]) of a column are first met by sample k: write k at each row where
        # coverage grows, then a running max along the rows fills the ranges
        first = np.zeros((NP, T.n_e + 1), np.int16)
        grow = np.empty_like(Rk, dtype=bool)
        grow[0] = Rk[0] > 0
        np.greater(Rk[1:], Rk[:-1], out=grow[1:])
        gk, gj = np.nonzero(grow)
        start = np.where(gk > 0, Rk[np.maximum(gk - 1, 0), gj], 0)
        first[gj[::-1], start[::-1]] = gk[::-1]  # several k may start at one row: keep the smallest
        first[np.arange(NP), Rk[-1]] = K  # rows never covered: no hit
        np.maximum.accumulate(first, axis=1, out=first)
        kpix = first[:, :-1].ravel()[T.grid_index].reshape(T.tan_e.shape).astype(np.int32)
        kc = np.minimum(kpix, K - 1)
        idx = kc * NP + T.jpix
        Sk = S.ravel()[idx]
        hk = hgt.ravel()[idx]
        te = T.tan_e
        zk = np.float32(hc) + Sk * te
        top = zk > hk
        s_top = (hk - np.float32(hc)) * T.inv_tan_e
        s_end = S_end.ravel()[idx]
        np.maximum(s_top, Sk, out=s_top)
        np.minimum(s_top, s_end, out=s_top)
        s_hit = np.where(top, s_top, Sk)
        vol = kpix < K
        # the ground plane where the line of sight meets it before any volume
        s_g = T.ground_s
        ground = (te < 0) & (s_g <= np.where(vol, Sk, np.float32(np.inf))) & (s_g < np.float32(S_MAX_M))
        s_hit = np.where(ground, s_g, s_hit)
        top |= ground
        hit = vol | ground
        far = ~hit & (te < 0)
        s_hit = np.where(far, T.far_s, s_hit)
        hcos = T.cos_phi * np.float32(math.cos(head)) - T.sin_phi * np.float32(math.sin(head))
        hsin = T.sin_phi * np.float32(math.cos(head)) + T.cos_phi * np.float32(math.sin(head))
        x = np.float32(cx) + s_hit * hcos
        y = np.float32(cy) + s_hit * hsin
        z = np.float32(hc) + s_hit * te
        # class of the hit cell (nudged a quarter cell beyond a wall so it reads the wall's cell)
        nud = np.where(top, 0.0, np.float32(0.25 * geo.cell_m)).astype(np.float32)
        mx = (x + nud * hcos - np.float32(geo.x0_m)) * inv_c - np.float32(0.5)
        my = (y + nud * hsin - np.float32(geo.y0_m)) * inv_c - np.float32(0.5)
        far_x = np.float32(cx - geo.x0_m) * inv_c + np.float32(S_MAX_M) * hcos * inv_c
        far_y = np.float32(cy - geo.y0_m) * inv_c + np.float32(S_MAX_M) * hsin * inv_c
        mx = np.where(far, far_x, mx)
        my = np.where(far, far_y, my)
        # a volume hit takes the class of the profile sample that was hit (the same cell whose
        # height placed the wall), so the mask follows the traced volume exactly; ground hits
        # and far pixels read the cell under the hit point
        cls_g = cv2.remap(w.cls, mx, my, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
        cls = np.where(ground | far, cls_g, cls_prof.ravel()[idx])
        sky = ~hit & ~far
        cls[sky] = SKY
        wall = hit & ~top
        h_at = np.where(wall, hk, z)
        return dict(cls=cls, x=x, y=y, z=z, wall=wall, h=h_at, s=s_hit, mx=mx, my=my, sky=sky, far=far,
                    hcos=hcos, hsin=hsin)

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
        tr = self._trace(cam, pose, T)
        cls = tr["cls"]
        mask = np.where((cls == CROP) | (cls == NEIGHBOUR_CROP), np.uint8(255), np.uint8(0))
        lin = self._shade(cam, pose, T, tr, vehicle_shadow)
        image = self._camera_effects(lin, cam, T, speed_mps, frame_index)
        depth = np.where(tr["sky"], np.float32(np.inf), tr["s"]).astype(np.float32)
        cls_out = cls.copy()
        cls_out[self._tree_mask(T, pose, tr)] = BACKGROUND
        labels = self.labels(pose, cam)
        return RenderResult(image=image, mask=mask, labels=labels, classes=cls_out, depth_m=depth)

    # ------------------------------------------------------------------ shading
    def _tree_mask(self, T, pose, tr):
        """Sky pixels covered by the distant tree line (bool, (H, W))."""
        out = np.zeros(T.tan_e.shape, bool)
        if self._trees is None:
            return out
        idx = np.flatnonzero(tr["sky"].ravel() & (T.tan_e.ravel() < np.float32(self._trees.max())))
        if idx.size:
            n = len(self._trees)
            az = T.phi.ravel()[idx] + np.float32(pose.heading_rad + math.pi)
            b = (az * np.float32(n / (2 * math.pi))).astype(np.int64) % n
            out.ravel()[idx] = T.tan_e.ravel()[idx] < self._trees[b]
        return out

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
        T._hz = hz_col
        return sky

    def _shade(self, cam, pose, T, tr, vehicle_shadow: bool) -> np.ndarray:
        w = self.world
        sun = self.sun
        sin_el = max(math.sin(math.radians(sun.elevation_deg)), 0.0)
        cos_el = math.cos(math.radians(max(sun.elevation_deg, 0.0)))
        mx, my = tr["mx"], tr["my"]
        half = np.float32(0.5)
        mxh, myh = mx + half, my + half
        base = cv2.remap(w.colour, mxh, myh, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        wall = tr["wall"]
        # wall texture atlas rows: [0, n) fine, [n, 2n) pre-filtered, then a constant-1 block
        # used by non-wall pixels (one remap for everything, no per-pixel select)
        n = self._tex_rows
        u = (tr["x"] + tr["y"]) * np.float32(1.0 / self._tex_m)
        hpl = np.maximum(tr["h"], np.float32(0.05))
        v = np.clip(np.float32(1.0) - tr["z"] / hpl, 0.0, 1.0) * np.float32(n - 1)
        far_tex = tr["s"] > np.float32(T.focal_px * self._tex_m * 2.5)
        v += far_tex * np.float32(n)
        use_tex = wall & (tr["h"] > np.float32(0.25))
        v = np.where(use_tex, v, np.float32(2 * n + 2))
        tex = cv2.remap(self._atlas, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
        # light: tops/ground see the sun at sin(el); walls facing the camera see cos(el) * facing
        sdx, sdy = sun.direction[0], sun.direction[1]
        nrm = math.hypot(sdx, sdy) or 1.0
        facing = -(tr["hcos"] * np.float32(sdx / nrm) + tr["hsin"] * np.float32(sdy / nrm))
        np.clip(facing, 0, 1, out=facing)
        shadow = cv2.remap(self._shadow, mxh, myh, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if vehicle_shadow:
            shadow = shadow * self._vehicle_shadow(cam, pose, T, tr)
        direct_top = np.float32(sun.direct * sin_el) * shadow
        direct_wall = (np.float32(sun.direct * 0.3 * sin_el) + np.float32(sun.direct * 0.7 * cos_el) * facing)
        direct_wall *= np.minimum(shadow + np.float32(0.6), np.float32(1.0))
        direct = np.where(wall, direct_wall, direct_top)
        dist = np.minimum(tr["s"], np.float32(S_MAX_M * 3))
        fog = np.float32(1.0) - np.exp(dist * np.float32(-(0.004 + 0.012 * self.scn.sun.haze)))
        keep = np.float32(1.0) - fog
        k1 = direct * keep
        k2 = keep * np.float32(sun.ambient)
        self._sky_image(T)
        sunc = np.asarray(sun.sun_bgr, np.float32)
        skyc = np.asarray(sun.sky_bgr, np.float32)
        # per-channel scalar fields merged with cv2 (numpy broadcasting over a trailing 3 is slow)
        light = cv2.merge([k1 * sunc[i] + k2 * skyc[i] for i in range(3)])
        fogc = cv2.merge([fog * np.float32(T._hz[i]) for i in range(3)])
        out = base
        out *= tex
        out *= light
        out += fogc
        sky = tr["sky"]
        idx = np.flatnonzero(sky.ravel())
        if idx.size:
            o = out.reshape(-1, 3)
            o[idx] = T._sky.reshape(-1, 3)[idx]
            trees = self._tree_mask(T, pose, tr).ravel()
            ti = np.flatnonzero(trees)
            if ti.size:
                o[ti] = T._tree.reshape(-1, 3)[ti]
        return out

    def _vehicle_shadow(self, cam, pose, T, tr) -> np.ndarray:
        """1 where lit, 0.15 inside the harvester's own shadow on the ground (image-space polygon)."""
        v = self.scn.vehicle
        sun = self.sun
        el = math.radians(max(sun.elevation_deg, 3.0))
        reach = v.body_height_m / math.tan(el)
        sx, sy = sun.direction[0], sun.direction[1]
        n = math.hypot(sx, sy) or 1.0
        ch, sh = math.cos(pose.heading_rad), math.sin(pose.heading_rad)
        fr, rr, hw = v.length_m - v.rear_m, -v.rear_m, v.width_m / 2
        pts = []
        for ax, ay in ((fr, hw), (fr, -hw), (rr, -hw), (rr, hw)):
            wx = pose.x_m + ch * ax - sh * ay
            wy = pose.y_m + sh * ax + ch * ay
            pts.append((wx, wy))
            pts.append((wx - sx / n * reach, wy - sy / n * reach))
        shadow = Polygon(pts).convex_hull
        # keep the part in front of the camera's near plane (ground distance > s0 / 2)
        cpos = cam.position_world(pose)
        fwd = (math.cos(pose.heading_rad + math.radians(cam.yaw_deg)), math.sin(pose.heading_rad + math.radians(cam.yaw_deg)))
        near = 0.3
        big = 200.0
        ox, oy = cpos[0] + fwd[0] * near, cpos[1] + fwd[1] * near
        lx, ly = -fwd[1], fwd[0]
        half = Polygon([(ox + lx * big, oy + ly * big), (ox - lx * big, oy - ly * big),
                        (ox - lx * big + fwd[0] * big, oy - ly * big + fwd[1] * big),
                        (ox + lx * big + fwd[0] * big, oy + ly * big + fwd[1] * big)])
        vis = shadow.intersection(half)
        out = np.ones(T.tan_e.shape, np.float32)
        if vis.is_empty or vis.area < 1e-6 or vis.geom_type != "Polygon":
            return out
        xy = np.asarray(vis.exterior.coords)
        rows, cols = cam.ground_to_pixel(xy[:, 0], xy[:, 1], pose)
        if not np.all(np.isfinite(rows)):
            return out
        poly = np.stack([cols, rows], axis=-1)
        poly = np.clip(poly, -20000, 20000)
        m = np.zeros(T.tan_e.shape, np.uint8)
        cv2.fillPoly(m, [np.round(poly * 4).astype(np.int32)], 255, cv2.LINE_AA, 2)
        m = m.astype(np.float32) / 255.0
        low = (tr["z"] < 0.3) & ~tr["sky"]
        return np.where(low, 1.0 - 0.85 * m, out)

    def _camera_effects(self, lin, cam, T, speed_mps: float, frame_index: int) -> np.ndarray:
        e = self.scn.effects
        sun = self.sun
        sin_el = max(math.sin(math.radians(sun.elevation_deg)), 0.05)
        fac = getattr(T, "_fac", None)
        if fac is None:
            wb = 1.0 + e.white_balance_error * np.random.default_rng([self.seed, 0xB]).uniform(-0.06, 0.06, 3)
            scene = sun.direct * sin_el + sun.ambient
            gain = 0.42 / max(scene, 0.05) if e.auto_exposure else 1.0
            # the phone meters the mean; a high sun's bright ground still clips: more gain near noon
            gain *= 1.0 + e.noon_overexposure * 0.6 * sin_el**3
            gain *= 2.0 ** e.exposure_ev
            vig = T.vignette[..., None] ** (e.vignetting * 2.0)
            fac = np.ascontiguousarray(vig * (wb * gain).astype(np.float32), np.float32)
            T._fac = fac
        x = lin
        x *= fac
        # highlight shoulder (soft roll-off; harder clipping when the sun is high)
        k = np.float32(0.25 * (1.0 - min(1.0, e.noon_overexposure * sin_el)) + 0.02)
        x /= np.float32(1.0) + x * k
        y = cv2.pow(x, 1.0 / 2.2)
        if e.noise > 0:
            H, W = T.tan_e.shape
            tile = self._noise_tiles.get((H, W))
            if tile is None:
                trng = np.random.default_rng([self.seed, 0x0153])
                tile = trng.standard_normal((H + 64, W + 64, 3)).astype(np.float32) * np.float32(0.012)
                self._noise_tiles = {(H, W): tile}
            rng = np.random.default_rng([self.seed, 0xF0, int(frame_index) & 0x7FFFFFFF])
            oy, ox = (int(v) for v in rng.integers(0, 64, 2))
            nz = tile[oy:oy + H, ox:ox + W]
            # shot noise grows with the signal; read noise floor
            y += nz * (np.float32(0.4 * e.noise) + np.float32(e.noise) * y)
        out = cv2.convertScaleAbs(y, alpha=255.0)
        if e.exposure_time_ms > 0 and speed_mps > 0:
            # forward motion: image flow of the ground at the image centre, pixels per exposure
            d = max(cam.height_m / math.tan(math.radians(max(cam.pitch_deg, 5.0))), 0.5)
            flow = speed_mps * e.exposure_time_ms * 1e-3 * T.focal_px * cam.height_m / (d * d)
            out = L.motion_blur(out, flow)
        return L.jpeg_round_trip(out, e.jpeg_quality)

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
            "standing_area_m2": w.standing_area_m2(),
            "time": self.scn.sun.time,
            "date": self.scn.sun.date,
            "sun_elevation_deg": round(sun.elevation_deg, 3),
            "sun_azimuth_deg": round(sun.azimuth_deg, 3),
            "pose": {"x_m": pose.x_m, "y_m": pose.y_m, "heading_rad": pose.heading_rad},
            "camera": cam.to_dict(),
            "seed": self.seed,
        }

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


def field_box(world: World):
    """The field rectangle as a shapely box (convenience)."""
    return box(0, 0, world.length_m, world.width_m)
