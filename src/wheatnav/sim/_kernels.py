"""Compiled inner loops of the renderer (numba, cached on disk after the first run).

`trace_profiles` samples the world's height raster along every azimuth column of the angular
grid, refines walls and fills, per elevation row, the first sample that the line of sight meets.
`shade_pixels` takes each pixel's own ray through that sample to the hit point and produces
the class, ground distance and the final 8-bit colour (lighting, fog, sky, then `_expose1`:
exposure, highlight shoulder, gamma and sensor noise) in one pass, without full-frame
temporaries.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

WALL_JUMP_M = 0.12
# fast-math without the no-NaN/no-inf assumptions (the kernels compare against inf)
FAST = {"nsz", "arcp", "contract", "afn", "reassoc"}
SKY, STUBBLE, STRAW, WEED, UNRIPE, CROP, NEIGHBOUR_CROP, BACKGROUND = 0, 2, 3, 4, 5, 6, 7, 8


@njit(cache=True, nogil=True, inline="always")
def _cell(height, x, y, x0, y0, inv_c):
    R, C = height.shape
    ix = int(math.floor((x - x0) * inv_c))
    iy = int(math.floor((y - y0) * inv_c))
    ix = min(max(ix, 0), C - 1)
    iy = min(max(iy, 0), R - 1)
    return iy, ix


@njit(cache=True, nogil=True)
def trace_profiles(s, phi_cols, heading, cx, cy, hc, height, cls, x0, y0, cell, tan_rows, n_e, step_frac):
    """Height profiles along azimuth columns and the first sample met per elevation row.

    ``tan_rows[i]`` is the tangent of the elevation of grid row i (increasing). Sampling of a
    column stops once every row is covered (nothing behind can be seen).

    Returns
    -------
    S : (K, NP) float32, refined sample distances (walls moved to the exact cell boundary)
    Hh : (K, NP) float32, volume height at each sample
    Cl : (K, NP) uint8, class at each sample
    first : (NP, n_e) int32, index of the first sample covering each row (K = none)
    """
    K = s.size
    NP = phi_cols.size
    inv_c = 1.0 / cell
    S = np.empty((K, NP), np.float32)
    Hh = np.zeros((K, NP), np.float32)
    Cl = np.zeros((K, NP), np.uint8)
    first = np.empty((NP, n_e), np.int32)
    for j in range(NP):
        a = phi_cols[j] + heading
        ca = math.cos(a)
        sa = math.sin(a)
        cov = 0
        hl = 0.0
        iy, ix = _cell(height, cx + s[0] * ca, cy + s[0] * sa, x0, y0, inv_c)
        hh = height[iy, ix]
        kl = cls[iy, ix]
        S[0, j] = s[0]
        Hh[0, j] = hh
        Cl[0, j] = kl
        k = 0
        while True:
            # look ahead one sample: its (refined) start is where span k ends
            if k + 1 < K:
                iy, ix = _cell(height, cx + s[k + 1] * ca, cy + s[k + 1] * sa, x0, y0, inv_c)
                hn = height[iy, ix]
                Hh[k + 1, j] = hn
                Cl[k + 1, j] = cls[iy, ix]
                sn = s[k + 1]
                if abs(hn - hh) > WALL_JUMP_M:
                    lo = float(s[k])
                    hi = float(sn)
                    thr = 0.5 * (hh + hn)
                    rising = hn > hh
                    for _ in range(7):
                        m = 0.5 * (lo + hi)
                        iy, ix = _cell(height, cx + m * ca, cy + m * sa, x0, y0, inv_c)
                        hm = height[iy, ix]
                        past = hm > thr if rising else hm < thr
                        if past:
                            hi = m
                        else:
                            lo = m
                    sn = hi
                S[k + 1, j] = sn
                send = sn
            else:
                send = S[k, j] * (1.0 + step_frac)
            if hh > 0.0:  # bare ground is intersected analytically per pixel
                den = S[k, j] if hh >= hc else send
                t = (hh - hc) / den
                # rows whose centre elevation is at or below the top edge of this span
                lo_i = 0
                hi_i = n_e
                if t < tan_rows[cov] if cov < n_e else True:
                    hi_i = cov  # covers nothing new
                else:
                    lo_i = cov
                    while lo_i < hi_i:
                        mid = (lo_i + hi_i) // 2
                        if tan_rows[mid] <= t:
                            lo_i = mid + 1
                        else:
                            hi_i = mid
                r = lo_i
                if r > cov:
                    for i in range(cov, r):
                        first[j, i] = k
                    cov = r
                    if cov >= n_e:
                        break
            k += 1
            if k >= K:
                break
            hl = hh
            hh = Hh[k, j]
        for i in range(cov, n_e):
            first[j, i] = K
        _ = hl
    return S, Hh, Cl, first


@njit(cache=True, nogil=True, inline="always")
def _in_vehicle_shadow(x, y, z, veh):
    """Whether the ray from (x, y, z) toward the sun passes through the harvester's body, a box
    over its footprint up to its height (Liang-Barsky clip of that ray's horizontal trace).

    veh = (on, x, y, cos heading, sin heading, front, rear, half width, height,
    sun forward, sun left (unit, vehicle frame), cot(sun elevation)).
    """
    if z >= veh[8]:
        return False
    rx = x - veh[1]
    ry = y - veh[2]
    f0 = rx * veh[3] + ry * veh[4]
    l0 = -rx * veh[4] + ry * veh[3]
    reach = (veh[8] - z) * veh[11]
    if abs(f0) > reach + 10.0 or abs(l0) > reach + 10.0:
        return False
    df = veh[9] * reach
    dl = veh[10] * reach
    t0 = 0.0
    t1 = 1.0
    for p, q in ((-df, f0 - veh[6]), (df, veh[5] - f0), (-dl, l0 + veh[7]), (dl, veh[7] - l0)):
        if p == 0.0:
            if q < 0.0:
                return False
        else:
            t = q / p
            if p < 0.0:
                if t > t1:
                    return False
                if t > t0:
                    t0 = t
            else:
                if t < t0:
                    return False
                if t < t1:
                    t1 = t
    return t0 <= t1


@njit(cache=True, nogil=True, inline="always")
def _surface(img, u, v, lut):
    """Bilinear sample of the packed uint8 surface raster: linear BGR (via ``lut``) and lit fraction."""
    R, C = img.shape[0], img.shape[1]
    u0f = math.floor(u)
    v0f = math.floor(v)
    fu = u - u0f
    fv = v - v0f
    u1 = min(max(int(u0f) + 1, 0), C - 1)
    u0 = min(max(int(u0f), 0), C - 1)
    v1 = min(max(int(v0f) + 1, 0), R - 1)
    v0 = min(max(int(v0f), 0), R - 1)
    w00 = (1 - fu) * (1 - fv)
    w01 = fu * (1 - fv)
    w10 = (1 - fu) * fv
    w11 = fu * fv
    return (lut[img[v0, u0, 0]] * w00 + lut[img[v0, u1, 0]] * w01 + lut[img[v1, u0, 0]] * w10
            + lut[img[v1, u1, 0]] * w11,
            lut[img[v0, u0, 1]] * w00 + lut[img[v0, u1, 1]] * w01 + lut[img[v1, u0, 1]] * w10
            + lut[img[v1, u1, 1]] * w11,
            lut[img[v0, u0, 2]] * w00 + lut[img[v0, u1, 2]] * w01 + lut[img[v1, u0, 2]] * w10
            + lut[img[v1, u1, 2]] * w11,
            (img[v0, u0, 3] * w00 + img[v0, u1, 3] * w01 + img[v1, u0, 3] * w10 + img[v1, u1, 3] * w11)
            * (1.0 / 255.0))


@njit(cache=True, nogil=True, inline="always")
def _tex8n(img, t, u, v, lut):
    """Nearest sample of a pre-filtered, wrapping uint8 texture (distant hits)."""
    R, C = img.shape[1], img.shape[2]
    u0 = int(math.floor(u + 0.5)) & (C - 1)
    v0 = int(math.floor(v + 0.5)) & (R - 1)
    return lut[img[t, v0, u0, 0]], lut[img[t, v0, u0, 1]], lut[img[t, v0, u0, 2]]


@njit(cache=True, nogil=True, inline="always")
def _tex8(img, t, u, v, r0, nr, wrap_v, lut, bil):
    """Sample of uint8 texture ``img[t]`` made linear by ``lut``, bilinear if ``bil`` else nearest;
    u wraps, v wraps or is clamped to rows [r0, r0 + nr)."""
    R, C = img.shape[1], img.shape[2]
    if not bil:
        # beyond a few metres a pixel spans several texels: nearest is as good and 4x cheaper
        un = int(math.floor(u + 0.5)) & (C - 1)
        if wrap_v:
            vn_ = int(math.floor(v + 0.5)) & (R - 1)
        else:
            vn_ = min(max(int(math.floor(v + 0.5)), r0), r0 + nr - 1)
        return lut[img[t, vn_, un, 0]], lut[img[t, vn_, un, 1]], lut[img[t, vn_, un, 2]]
    u0f = math.floor(u)
    v0f = math.floor(v)
    fu = u - u0f
    fv = v - v0f
    # texture sizes are powers of two: wrap with a mask (integer modulo is slow)
    u0 = int(u0f) & (C - 1)
    u1 = (u0 + 1) & (C - 1)
    if wrap_v:
        v0 = int(v0f) & (R - 1)
        v1 = (v0 + 1) & (R - 1)
    else:
        v0 = min(max(int(v0f), r0), r0 + nr - 1)
        v1 = min(v0 + 1, r0 + nr - 1)
    w00 = (1 - fu) * (1 - fv)
    w01 = fu * (1 - fv)
    w10 = (1 - fu) * fv
    w11 = fu * fv
    return (lut[img[t, v0, u0, 0]] * w00 + lut[img[t, v0, u1, 0]] * w01 + lut[img[t, v1, u0, 0]] * w10
            + lut[img[t, v1, u1, 0]] * w11,
            lut[img[t, v0, u0, 1]] * w00 + lut[img[t, v0, u1, 1]] * w01 + lut[img[t, v1, u0, 1]] * w10
            + lut[img[t, v1, u1, 1]] * w11,
            lut[img[t, v0, u0, 2]] * w00 + lut[img[t, v0, u1, 2]] * w01 + lut[img[t, v1, u0, 2]] * w10
            + lut[img[t, v1, u1, 2]] * w11)


@njit(cache=True, nogil=True, inline="always")
def _bilinear1(img, u, v):
    R, C = img.shape
    u0f = math.floor(u)
    v0f = math.floor(v)
    fu = u - u0f
    fv = v - v0f
    u0 = min(max(int(u0f), 0), C - 1)
    u1 = min(max(int(u0f) + 1, 0), C - 1)
    v0 = min(max(int(v0f), 0), R - 1)
    v1 = min(max(int(v0f) + 1, 0), R - 1)
    a = img[v0, u0] * (1 - fu) + img[v0, u1] * fu
    b = img[v1, u0] * (1 - fu) + img[v1, u1] * fu
    return a * (1 - fv) + b * fv


@njit(cache=True, nogil=True, fastmath=FAST)
def shade_pixels(first, jpix, ipix, S, Hh, Cl, tan_e, ground_s, far_s, cos_phi, sin_phi, phi,
                 cam, world_cls, surf, surf_lut, geo, walls, wall_far, tiles, tiles_far, tex_lut, tex,
                 light, sky, tree, trees,
                 veh, fac, lut, noise, noise_off, fx):
    """Per-pixel hit, class, depth and 8-bit colour; see the module docstring.

    cam = (cx, cy, hc, heading); geo = (x0, y0, cell); veh: see _in_vehicle_shadow; textures: walls (rows 0-159 crop wall,
    160-207 stubble; 2.5 mm texels), wall_far (4x coarser), tiles[ears, soil, straw] (4 mm),
    tiles_far[ears, straw] (16 mm), uint8 made linear by tex_lut;
    tex = (wall texel m, tile texel m, far distance m, bilinear-below distance m); light = (D sin_el, D 0.3 sin_el,
    D 0.7 cos_el, sun x, sun y, ambient, fog k, s_max, sun bgr[3], sky bgr[3], haze bgr[3]);
    fx = (shoulder k, noise a, noise b).
    """
    H, W = tan_e.shape
    K = S.shape[0]
    img = np.empty((H, W, 3), np.uint8)
    n_lut = lut.size - 1
    kk_ = fx[0]
    na = fx[1]
    nb = fx[2]
    o0 = noise_off[0]
    o1 = noise_off[1]
    cls_out = np.empty((H, W), np.uint8)
    depth = np.empty((H, W), np.float32)
    mask = np.empty((H, W), np.uint8)
    cx, cy, hc, heading = cam[0], cam[1], cam[2], cam[3]
    ch = math.cos(heading)
    sh = math.sin(heading)
    x0, y0, cell = geo[0], geo[1], geo[2]
    inv_c = 1.0 / cell
    R, C = world_cls.shape
    s_max = light[7]
    inv_tex = 1.0 / tex[0]
    inv_tile = 1.0 / tex[1]
    n_trees = trees.size
    for r in range(H):
        for c in range(W):
            te = tan_e[r, c]
            j = jpix[r, c]
            k = first[j, ipix[r, c]]
            dx = cos_phi[r, c] * ch - sin_phi[r, c] * sh
            dy = sin_phi[r, c] * ch + cos_phi[r, c] * sh
            vol = k < K
            sg = ground_s[r, c]
            top = True
            ground = False
            far = False
            sky_px = False
            s_hit = 0.0
            hk = 0.0
            if vol:
                sk = S[k, j]
                hk = Hh[k, j]
                zk = hc + sk * te
                if zk > hk:
                    send = S[k + 1, j] if k + 1 < K else sk
                    st = (hk - hc) / te if te != 0.0 else sk
                    s_hit = min(max(st, sk), max(send, sk))
                else:
                    top = False
                    s_hit = sk
                if te < 0.0 and sg <= sk and sg < s_max:
                    ground = True
            elif te < 0.0 and sg < s_max:
                ground = True
            elif te < 0.0:
                far = True
            else:
                sky_px = True
            if ground:
                s_hit = sg
                top = True
            if far:
                s_hit = far_s[r, c]
            if sky_px:
                cls_out[r, c] = SKY
                depth[r, c] = np.inf
                mask[r, c] = 0
                is_tree = False
                if n_trees > 0:
                    az = phi[r, c] + heading + math.pi
                    b = int(az * (n_trees / (2 * math.pi))) & (n_trees - 1)
                    is_tree = te < trees[b]
                if is_tree:
                    cls_out[r, c] = BACKGROUND
                    c0, c1, c2 = tree[r, c, 0], tree[r, c, 1], tree[r, c, 2]
                else:
                    c0, c1, c2 = sky[r, c, 0], sky[r, c, 1], sky[r, c, 2]
            else:
                x = cx + s_hit * dx
                y = cy + s_hit * dy
                z = hc + s_hit * te
                wall = vol and not top and not ground
                if far:
                    iy, ix = _cell(world_cls, cx + s_max * dx, cy + s_max * dy, x0, y0, inv_c)
                    kl = world_cls[iy, ix]
                elif ground:
                    iy, ix = _cell(world_cls, x, y, x0, y0, inv_c)
                    kl = world_cls[iy, ix]
                else:
                    kl = Cl[k, j]
                cls_out[r, c] = kl
                depth[r, c] = s_hit
                mask[r, c] = 255 if (kl == CROP or kl == NEIGHBOUR_CROP) else 0
                h_at = hk if wall else z
                nud = 0.0 if top else 0.25 * cell
                mx = (x + nud * dx - x0) * inv_c - 0.5
                my = (y + nud * dy - y0) * inv_c - 0.5
                if far:
                    mx = (cx + s_max * dx - x0) * inv_c - 0.5
                    my = (cy + s_max * dy - y0) * inv_c - 0.5
                b0, b1, b2, shd = _surface(surf, mx, my, surf_lut)
                # texture coordinates by surface kind
                tall = h_at > 0.25
                far_t = s_hit > tex[2]
                near = s_hit < tex[3]
                if wall and tall and h_at - z < 0.06:
                    # the few-cm steps between neighbouring plants' tops shade like the top
                    # surface (ears), not as walls: no blocky look on the stand's top
                    wall = False
                if wall:
                    u = (x + y) * inv_tex
                    vn = 1.0 - z / max(h_at, 0.03)
                    vn = min(max(vn, 0.0), 1.0)
                    plant = tall or kl == WEED or kl == UNRIPE
                    if plant and far_t:
                        t0, t1, t2 = _tex8(wall_far, 0, u * 0.25, vn * 159.0, 0, 160, False, tex_lut, near)
                    elif plant:
                        t0, t1, t2 = _tex8(walls, 0, u, vn * 159.0, 0, 160, False, tex_lut, near)
                    elif kl == STUBBLE:
                        t0, t1, t2 = _tex8(walls, 0, u, 160.0 + vn * 47.0, 160, 48, False, tex_lut, near)
                    else:  # straw heap, bund: soil-like side
                        t0, t1, t2 = _tex8(tiles, 2 if kl == STRAW else 1, (x + y) * inv_tile, z * inv_tile,
                                           0, 0, True, tex_lut, near)
                else:
                    u = x * inv_tile
                    v = y * inv_tile
                    if tall and far_t:
                        t0, t1, t2 = _tex8n(tiles_far, 0, u * 0.25, v * 0.25, tex_lut)
                    elif tall:
                        t0, t1, t2 = _tex8(tiles, 0, u, v, 0, 0, True, tex_lut, near)
                    elif kl == STRAW and far_t:
                        t0, t1, t2 = _tex8n(tiles_far, 1, u * 0.25, v * 0.25, tex_lut)
                    elif kl == STRAW:
                        t0, t1, t2 = _tex8(tiles, 2, u, v, 0, 0, True, tex_lut, near)
                    else:
                        t0, t1, t2 = _tex8(tiles, 1, u, v, 0, 0, True, tex_lut, near)
                if kl == WEED or kl == UNRIPE:
                    # Green plants are green all over (stems, leaves and ears of unripe wheat,
                    # weed leaves): the cell's colour is the plant's hue, and the stalk/ear
                    # textures, tinted for pale straw stems and golden ears, lend these plants
                    # only their light and shade (Rec. 709 luminance of the linear factors).
                    t1 = 0.0722 * t0 + 0.7152 * t1 + 0.2126 * t2
                    t0 = t1
                    t2 = t1
                if veh[0] > 0.0 and _in_vehicle_shadow(x, y, z, veh):
                    shd *= 0.05  # umbra: sky light only
                if wall and tall:
                    facing = -(dx * light[3] + dy * light[4])
                    facing = min(max(facing, 0.0), 1.0)
                    direct = (light[1] + light[2] * facing) * min(shd + 0.6, 1.0)
                elif wall:
                    # low, thin things (stubble, grass) are lit nearly like the ground around them
                    facing = -(dx * light[3] + dy * light[4])
                    facing = min(max(facing, 0.0), 1.0)
                    direct = (0.75 * light[0] + 0.4 * light[2] * facing) * shd
                else:
                    direct = light[0] * shd
                dist = min(s_hit, 3.0 * s_max)
                xf = dist * light[6]
                # exp(-x) by its (2,2) Pade approximant (x <= ~2.5 here; < 1 % error), cheaper than exp
                xf2 = xf * xf * (1.0 / 12.0)
                fog = 1.0 - (1.0 - 0.5 * xf + xf2) / (1.0 + 0.5 * xf + xf2)
                keep = 1.0 - fog
                amb = light[5]
                c0 = b0 * t0 * (direct * light[8] + amb * light[11]) * keep + fog * light[14]
                c1 = b1 * t1 * (direct * light[9] + amb * light[12]) * keep + fog * light[15]
                c2 = b2 * t2 * (direct * light[10] + amb * light[13]) * keep + fog * light[16]
            img[r, c, 0] = _expose1(c0, fac[r, c, 0], kk_, lut, n_lut, noise[r + o0, c + o1, 0], na, nb)
            img[r, c, 1] = _expose1(c1, fac[r, c, 1], kk_, lut, n_lut, noise[r + o0, c + o1, 1], na, nb)
            img[r, c, 2] = _expose1(c2, fac[r, c, 2], kk_, lut, n_lut, noise[r + o0, c + o1, 2], na, nb)
    return img, cls_out, depth, mask


@njit(cache=True, nogil=True, inline="always")
def _expose1(xv, f, k, lut, n_lut, nz, na, nb):
    xv = xv * f
    xv = xv / (1.0 + xv * k)
    if not xv > 0.0:  # also NaN
        xv = 0.0
    if xv > 1.0:
        xv = 1.0
    yv = lut[int(math.sqrt(xv) * n_lut + 0.5)]
    yv += nz * (na + nb * yv)
    iv = int(yv * 255.0 + 0.5)
    return 0 if iv < 0 else (255 if iv > 255 else iv)
