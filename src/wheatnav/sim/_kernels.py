"""Compiled inner loops of the renderer (numba, cached on disk after the first run).

`trace_profiles` samples the world's height raster along every azimuth column of the angular
grid, refines walls and fills, per elevation row, the first sample that the line of sight meets.
`shade_pixels` takes each pixel's own ray through that sample to the hit point and produces
the class, ground distance and the final 8-bit colour (lighting, fog, sky, exposure, tone curve
and sensor noise) in one pass, without full-frame temporaries.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

WALL_JUMP_M = 0.12
SKY, STRAW, BACKGROUND, CROP, NEIGHBOUR_CROP = 0, 3, 8, 6, 7


@njit(cache=True, nogil=True)
def _cell(height, x, y, x0, y0, inv_c):
    R, C = height.shape
    ix = int(math.floor((x - x0) * inv_c))
    iy = int(math.floor((y - y0) * inv_c))
    ix = min(max(ix, 0), C - 1)
    iy = min(max(iy, 0), R - 1)
    return iy, ix


@njit(cache=True, nogil=True)
def trace_profiles(s, phi_cols, heading, cx, cy, hc, height, cls, x0, y0, cell, e0, inv_de, n_e, step_frac):
    """Height profiles along azimuth columns and the first sample met per elevation row.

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
    Hh = np.empty((K, NP), np.float32)
    Cl = np.empty((K, NP), np.uint8)
    first = np.empty((NP, n_e), np.int32)
    for j in range(NP):
        a = phi_cols[j] + heading
        ca = math.cos(a)
        sa = math.sin(a)
        for k in range(K):
            iy, ix = _cell(height, cx + s[k] * ca, cy + s[k] * sa, x0, y0, inv_c)
            Hh[k, j] = height[iy, ix]
            Cl[k, j] = cls[iy, ix]
            S[k, j] = s[k]
        for k in range(1, K):
            hl = Hh[k - 1, j]
            hh = Hh[k, j]
            if abs(hh - hl) > WALL_JUMP_M:
                lo = float(s[k - 1])
                hi = float(s[k])
                thr = 0.5 * (hl + hh)
                rising = hh > hl
                for _ in range(7):
                    m = 0.5 * (lo + hi)
                    iy, ix = _cell(height, cx + m * ca, cy + m * sa, x0, y0, inv_c)
                    hm = height[iy, ix]
                    past = hm > thr if rising else hm < thr
                    if past:
                        hi = m
                    else:
                        lo = m
                S[k, j] = hi
        cov = 0
        for k in range(K):
            h = Hh[k, j]
            if h <= 0.0:
                continue  # bare ground is intersected analytically per pixel
            send = S[k + 1, j] if k + 1 < K else S[k, j] * (1.0 + step_frac)
            den = S[k, j] if h >= hc else send
            et = math.atan((h - hc) / den)
            r = int(math.floor((et - e0) * inv_de)) + 1
            if r > n_e:
                r = n_e
            if r > cov:
                for i in range(cov, r):
                    first[j, i] = k
                cov = r
        for i in range(cov, n_e):
            first[j, i] = K
    return S, Hh, Cl, first


@njit(cache=True, nogil=True)
def _bilinear3(img, u, v, wrap_u, out):
    R, C = img.shape[0], img.shape[1]
    u0f = math.floor(u)
    v0f = math.floor(v)
    fu = u - u0f
    fv = v - v0f
    u0 = int(u0f)
    v0 = int(v0f)
    if wrap_u:
        u0 = u0 % C
        u1 = (u0 + 1) % C
    else:
        u1 = min(max(u0 + 1, 0), C - 1)
        u0 = min(max(u0, 0), C - 1)
    v1 = min(max(v0 + 1, 0), R - 1)
    v0 = min(max(v0, 0), R - 1)
    for ch in range(3):
        a = img[v0, u0, ch] * (1 - fu) + img[v0, u1, ch] * fu
        b = img[v1, u0, ch] * (1 - fu) + img[v1, u1, ch] * fu
        out[ch] = a * (1 - fv) + b * fv


@njit(cache=True, nogil=True)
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


@njit(cache=True, nogil=True)
def shade_pixels(first, jpix, ipix, S, Hh, Cl, tan_e, ground_s, far_s, cos_phi, sin_phi, phi,
                 cam, world_cls, colour, shadow, geo, atlas, arows, tex, light, sky, tree, trees,
                 vmask, vorig, fac, lut, noise, noise_off, fx):
    """Per-pixel hit, class, depth and 8-bit colour; see the module docstring.

    cam = (cx, cy, hc, heading); geo = (x0, y0, cell); arows = atlas row offsets
    (wall, wall_far, stub, ears, ears_far, soil, straw, straw_far, one, tile_rows);
    tex = (wall texel m, tile texel m, far distance m); light = (D sin_el, D 0.3 sin_el,
    D 0.7 cos_el, sun x, sun y, ambient, fog k, s_max, sun bgr[3], sky bgr[3], haze bgr[3]);
    fx = (shoulder k, noise a, noise b).
    """
    H, W = tan_e.shape
    K = S.shape[0]
    img = np.empty((H, W, 3), np.uint8)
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
    tile_rows = arows[9]
    inv_tex = 1.0 / tex[0]
    inv_tile = 1.0 / tex[1]
    n_trees = trees.size
    vh, vw = vmask.shape
    n_lut = lut.size - 1
    col = np.empty(3, np.float32)
    tx = np.empty(3, np.float32)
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
                    b = int(az * (n_trees / (2 * math.pi))) % n_trees
                    is_tree = te < trees[b]
                src = tree if is_tree else sky
                if is_tree:
                    cls_out[r, c] = BACKGROUND
                for q in range(3):
                    col[q] = src[r, c, q]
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
                _bilinear3(colour, mx, my, False, col)
                # texture coordinates by surface kind
                tall = h_at > 0.25
                far_t = s_hit > tex[2]
                if wall:
                    u = (x + y) * inv_tex
                    vn = 1.0 - z / max(h_at, 0.03)
                    vn = min(max(vn, 0.0), 1.0)
                    if tall:
                        v = vn * 159.0 + (arows[1] if far_t else arows[0])
                    else:
                        v = arows[2] + vn * 47.0
                else:
                    u = x * inv_tile
                    vt = (y * inv_tile) % tile_rows
                    vt = min(vt, tile_rows - 1.0)
                    if tall:
                        v = (arows[4] if far_t else arows[3]) + vt
                    elif kl == STRAW:
                        v = (arows[7] if far_t else arows[6]) + vt
                    else:
                        v = arows[5] + vt
                _bilinear3(atlas, u, v, True, tx)
                shd = _bilinear1(shadow, mx, my)
                vr = r - vorig[0]
                vc = c - vorig[1]
                if 0 <= vr < vh and 0 <= vc < vw and z < 0.3:
                    shd *= 1.0 - 0.85 * (vmask[vr, vc] / 255.0)
                if wall:
                    facing = -(dx * light[3] + dy * light[4])
                    facing = min(max(facing, 0.0), 1.0)
                    direct = (light[1] + light[2] * facing) * min(shd + 0.6, 1.0)
                else:
                    direct = light[0] * shd
                dist = min(s_hit, 3.0 * s_max)
                fog = 1.0 - math.exp(-dist * light[6])
                keep = 1.0 - fog
                for q in range(3):
                    lq = (direct * light[8 + q] + light[5] * light[11 + q]) * keep
                    col[q] = col[q] * tx[q] * lq + fog * light[14 + q]
            # camera: exposure (with vignetting, white balance), shoulder, gamma LUT, noise
            for q in range(3):
                xv = col[q] * fac[r, c, q]
                xv = xv / (1.0 + xv * fx[0])
                if xv < 0.0:
                    xv = 0.0
                if xv > 1.0:
                    xv = 1.0
                yv = lut[int(math.sqrt(xv) * n_lut + 0.5)]
                if fx[1] > 0.0 or fx[2] > 0.0:
                    yv += noise[r + noise_off[0], c + noise_off[1], q] * (fx[1] + fx[2] * yv)
                iv = int(yv * 255.0 + 0.5)
                img[r, c, q] = 0 if iv < 0 else (255 if iv > 255 else iv)
    return img, cls_out, depth, mask
