"""Compiled inner loops of the vision fast path (numba, cached on disk after the first run).

Each kernel computes exactly what a chain of OpenCV calls of the stage-by-stage reference in
`wheatnav.vision.stages` computes (integer arithmetic only), in fewer passes over the image;
`tests/vision/test_equivalence.py` pins every kernel to its reference bit for bit.
Single-threaded by design (no ``parallel=True``): the benchmark and the robot run one thread.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def _prefetch(typingctx, arr, idx):
    # a software prefetch of arr[idx] (llvm.prefetch: read, keep in all cache levels, data) of
    # a 1-D array: a hint only, it changes no value
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and isinstance(idx, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        i8p = ir.IntType(8).as_pointer()
        ptr = builder.bitcast(builder.gep(ary.data, [args[1]]), i8p)
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0i8")
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.void(arr, idx), codegen


@njit(cache=True, nogil=True)
def line_openings(binary, pad_r, pad_c, band_r0, band_r1, band_c, band_k, kern_s, segs, out):
    """Union of openings with 1-px line kernels, per horizontal band, by vertical run lengths.

    The same as OpenCV's ``morphologyEx(MORPH_OPEN, k, borderType=BORDER_REPLICATE)`` of the
    whole mask with each kernel ``k`` of a band, ORed and kept on the band's rows: a kernel is
    split into vertical segments (one per column offset ``dx``, rows ``lo..hi`` relative to the
    anchor); the erosion holds where every segment's downward run of mask pixels is long
    enough, the dilation where some segment meets an eroded pixel (replicated borders both).

    Parameters
    ----------
    binary : ndarray, (rows, cols) uint8
        The mask. It is read with replicated borders of ``pad_r`` rows and ``pad_c`` columns
        (as ``cv2.copyMakeBorder(..., BORDER_REPLICATE)`` pads it, without making the padded
        copy), ``pad_r`` >= every band's ``2 c`` rows and ``pad_c`` >= every ``|dx|`` columns.
        Run lengths are counted in uint8, saturating at 255: every kernel must be <= 255 rows.
    band_r0, band_r1, band_c : ndarray, (nb,) int64
        Band rows ``[r0, r1)`` and the half height ``c`` of the band's kernels (``L = 2c + 1``).
    band_k : ndarray, (nb + 1,) int64
        The kernels of band ``b`` are ``band_k[b] .. band_k[b + 1] - 1``.
    kern_s : ndarray, (nk + 1,) int64
        The segments of kernel ``k`` are ``segs[kern_s[k] : kern_s[k + 1]]``.
    segs : ndarray, (n, 3) int64
        ``dx, lo, hi`` of each segment (column offset, first and last row offset).
    out : ndarray, (rows, cols) uint8
        Written on every band row: 255 on a kept pixel, else 0.
    """
    rows, cols = binary.shape
    R, W = rows + 2 * pad_r, cols + 2 * pad_c
    # downward run length of mask pixels in the padded image (rows and columns beyond the
    # mask replicated; uint8, saturating at 255: the callers' run lengths are below 255)
    run = np.empty((R + 1, W), np.uint8)
    run[R, :] = 0
    for r in range(R - 1, -1, -1):
        mr, nr, cr = binary[min(max(r - pad_r, 0), rows - 1)], run[r + 1], run[r]
        nm, cm = nr[pad_c : pad_c + cols], cr[pad_c : pad_c + cols]
        for x in range(cols):
            cm[x] = (min(nm[x], np.uint8(254)) + np.uint8(1)) & (np.uint8(0) - np.uint8(mr[x] != 0))
        m0, m1 = np.uint8(mr[0] != 0), np.uint8(mr[cols - 1] != 0)
        for q in range(pad_c):
            cr[q] = (min(nr[q], np.uint8(254)) + np.uint8(1)) & (np.uint8(0) - m0)
            e = pad_c + cols + q
            cr[e] = (min(nr[e], np.uint8(254)) + np.uint8(1)) & (np.uint8(0) - m1)
    # The erosion and dilation of a segment run over all rows of a band as one flat loop over
    # padded rows (a constant offset between source and destination; the pad columns take
    # garbage that is overwritten or ignored): a loop per row and segment spends as much
    # on its setup as on its 320 pixels.
    rf = run.ravel()
    for b in range(band_r0.size):
        r0, r1, c = band_r0[b], band_r1[b], band_c[b]
        if r1 <= r0:
            continue
        e0 = max(0, r0 - c)
        e1 = min(rows, r1 + c)
        ne = e1 - e0
        ebuf = np.empty((ne, W), np.uint8)
        ef = ebuf.ravel()
        nu = r1 - r0 + 2 * c          # dilation rows r0 - c .. r1 - 1 + c
        # one spare row each side, so that every segment's flat source offset is in range
        ubuf = np.empty((nu + 2, W), np.uint8)
        uf = ubuf.ravel()
        nb = r1 - r0
        obuf = np.zeros((nb, W), np.uint8)
        of = obuf.ravel()
        for k in range(band_k[b], band_k[b + 1]):
            s0, s1 = kern_s[k], kern_s[k + 1]
            # erosion on image rows e0 .. e1 - 1 (the source replicated through the padding)
            if s1 == s0:
                for i in range(ne * W):
                    ef[i] = 1
            # (two segments a loop: half the passes over the eroded image)
            j = s0
            while j < s1:
                dx, lo, hi = segs[j, 0], segs[j, 1], segs[j, 2]
                need = np.uint8(hi - lo + 1)
                off = (e0 + lo + pad_r) * W + dx
                src = rf[off : off + ne * W]
                if j + 1 < s1:
                    dx2, lo2, hi2 = segs[j + 1, 0], segs[j + 1, 1], segs[j + 1, 2]
                    need2 = np.uint8(hi2 - lo2 + 1)
                    off2 = (e0 + lo2 + pad_r) * W + dx2
                    src2 = rf[off2 : off2 + ne * W]
                    if j == s0:
                        for i in range(ne * W):
                            ef[i] = np.uint8(src[i] >= need) & np.uint8(src2[i] >= need2)
                    else:
                        for i in range(ne * W):
                            ef[i] &= np.uint8(src[i] >= need) & np.uint8(src2[i] >= need2)
                    j += 2
                else:
                    if j == s0:
                        for i in range(ne * W):
                            ef[i] = np.uint8(src[i] >= need)
                    else:
                        for i in range(ne * W):
                            ef[i] &= np.uint8(src[i] >= need)
                    j += 1
            # the eroded image's border replicated (as OpenCV's dilation reads it)
            for y in range(ne):
                er = ebuf[y]
                v0, v1 = er[pad_c], er[pad_c + cols - 1]
                for q in range(pad_c):
                    er[q] = v0
                    er[pad_c + cols + q] = v1
            # rows since the last eroded pixel at or above (rows beyond the image replicated)
            er = ebuf[min(max(r0 - c, 0), rows - 1) - e0]
            ur = ubuf[1]
            for x in range(W):
                ur[x] = er[x] - np.uint8(1)
            # (four rows in one loop, each row's count kept in a register for the next; the
            # 0/1 factors as byte masks: x86 has no byte multiply, LLVM widens one to 16 bits)
            y = 1
            while y + 4 <= nu:
                e1 = ebuf[min(max(r0 - c + y, 0), rows - 1) - e0]
                e2 = ebuf[min(max(r0 - c + y + 1, 0), rows - 1) - e0]
                e3 = ebuf[min(max(r0 - c + y + 2, 0), rows - 1) - e0]
                e4 = ebuf[min(max(r0 - c + y + 3, 0), rows - 1) - e0]
                pr, u1, u2, u3, u4 = ubuf[y], ubuf[y + 1], ubuf[y + 2], ubuf[y + 3], ubuf[y + 4]
                for x in range(W):
                    a = np.uint8((min(pr[x], np.uint8(254)) + np.uint8(1)) & (e1[x] - np.uint8(1)))
                    u1[x] = a
                    b = np.uint8((min(a, np.uint8(254)) + np.uint8(1)) & (e2[x] - np.uint8(1)))
                    u2[x] = b
                    d = np.uint8((min(b, np.uint8(254)) + np.uint8(1)) & (e3[x] - np.uint8(1)))
                    u3[x] = d
                    u4[x] = (min(d, np.uint8(254)) + np.uint8(1)) & (e4[x] - np.uint8(1))
                y += 4
            while y < nu:
                er = ebuf[min(max(r0 - c + y, 0), rows - 1) - e0]
                ur, pr = ubuf[y + 1], ubuf[y]
                for x in range(W):
                    ur[x] = (min(pr[x], np.uint8(254)) + np.uint8(1)) & (er[x] - np.uint8(1))
                y += 1
            # dilation: some segment of the kernel placed on the pixel meets an eroded pixel
            j = s0
            while j < s1:
                dx, lo, hi = segs[j, 0], segs[j, 1], segs[j, 2]
                span = np.uint8(hi - lo)
                off = (c + hi + 1) * W + dx
                src = uf[off : off + nb * W]
                if j + 1 < s1:
                    dx2, lo2, hi2 = segs[j + 1, 0], segs[j + 1, 1], segs[j + 1, 2]
                    span2 = np.uint8(hi2 - lo2)
                    off2 = (c + hi2 + 1) * W + dx2
                    src2 = uf[off2 : off2 + nb * W]
                    for i in range(nb * W):
                        of[i] |= (np.uint8(0) - np.uint8(src[i] <= span)) | (np.uint8(0) - np.uint8(src2[i] <= span2))
                    j += 2
                else:
                    for i in range(nb * W):
                        of[i] |= np.uint8(0) - np.uint8(src[i] <= span)
                    j += 1
        for r in range(r0, r1):
            orow, ob = out[r], obuf[r - r0, pad_c : pad_c + cols]
            for x in range(cols):
                orow[x] = ob[x]


@njit(cache=True, nogil=True)
def score_histograms(hsv, hue_lut, plane_lut, score_luts, band_of_row, step, hists):
    """Score histograms of the colour candidates (wedge AND shade plane), per direction and band.

    Parameters
    ----------
    hsv : ndarray, (rows, cols, 3) uint8, ``COLOR_BGR2HSV_FULL`` (already blurred)
    hue_lut : ndarray, (256,) uint8
        255 for the hue codes inside the wedge.
    plane_lut, score_luts : ndarray, (65536,) and (nd, 65536) uint8
        The shade plane's 255/0 and each direction's score code, indexed by ``S * 256 + V``.
    band_of_row : ndarray, (rows,) int64
        The threshold band of every row.
    step : int
        Every ``step``-th row and column only (from row and column 0).
    hists : ndarray, (nd, bands, 256) int64
        Out (added to).
    """
    rows, cols = hsv.shape[0], hsv.shape[1]
    nd, nb = hists.shape[0], hists.shape[1]
    # four interleaved copies of each histogram: neighbouring pixels of the same code would
    # otherwise wait for each other's increment; copy k takes every 4th sampled column from
    # the k-th, so that each copy's rows of bins are fixed for a whole run along the row
    part = np.zeros((4, nd, nb, 256), np.int32)
    for r in range(0, rows, step):
        src = hsv[r]
        b = band_of_row[r]
        for k in range(4):
            if nd == 2:
                p0, p1 = part[k, 0, b], part[k, 1, b]
                s0, s1 = score_luts[0], score_luts[1]
                for x in range(k * step, cols, 4 * step):
                    i = (np.int64(src[x, 1]) << 8) | np.int64(src[x, 2])
                    # added without a branch (a candidate is as likely as not)
                    m = np.int32((hue_lut[src[x, 0]] & plane_lut[i]) >> 7)
                    p0[s0[i]] += m
                    p1[s1[i]] += m
            else:
                for x in range(k * step, cols, 4 * step):
                    i = (np.int64(src[x, 1]) << 8) | np.int64(src[x, 2])
                    m = np.int32((hue_lut[src[x, 0]] & plane_lut[i]) >> 7)
                    for d in range(nd):
                        part[k, d, b, score_luts[d, i]] += m
    for k in range(4):
        for d in range(nd):
            for b in range(nb):
                for c in range(256):
                    hists[d, b, c] += part[k, d, b, c]


@njit(cache=True, nogil=True)
def colour_threshold(hsv, hue_lut, plane_lut, score_luts, band_of_row, thresholds, bgr, gband_of_row,
                     gstep, out, hue, gstats):
    """The colour mask ``wedge AND plane AND (score_1 > t_1 OR score_2 > t_2 ...)``, the hue
    plane and the statistics of `stages.greener_stats`, in one pass.

    Parameters
    ----------
    thresholds : ndarray, (nd, bands) int64
        Per direction and band the integer threshold code (``cv2.threshold(...,
        THRESH_BINARY)`` of the 8-bit scores); every direction has the same bands.
    bgr : ndarray, (rows, cols, 3) uint8
        The image of the hues (for the greener statistics).
    gband_of_row : ndarray, (rows,) int64
        The greener band of every row.
    gstep : int
        The greener statistics from every ``gstep``-th row and column only (from 0); every
        pixel is classified.
    out, hue : ndarray, (rows, cols) uint8
        Out: the mask (255/0) and the hue plane.
    gstats : ndarray, (gbands, 3, 256) int64
        Out (added to): count, sum of G, sum of R of the mask's pixels per band and hue code.
    """
    rows, cols = out.shape
    nd, nb = thresholds.shape
    # one combined (S, V) table per band, then one lookup per pixel
    comb = np.empty((nb, 65536), np.uint8)
    for b in range(nb):
        cb = comb[b]
        if nd == 2:
            # both directions in one pass, on bytes (code > t is code >= t + 1; a t below 0
            # keeps every code, one of 255 and more none): 4x faster than int64 compares
            l0, l1 = score_luts[0], score_luts[1]
            t0, t1 = thresholds[0, b], thresholds[1, b]
            u0 = np.uint8(min(max(t0 + 1, 0), 255))
            u1 = np.uint8(min(max(t1 + 1, 0), 255))
            k0 = np.uint8(0) if t0 >= 255 else np.uint8(255)
            k1 = np.uint8(0) if t1 >= 255 else np.uint8(255)
            for i in range(65536):
                m = (np.uint8(0) - np.uint8(l0[i] >= u0)) & k0 | (np.uint8(0) - np.uint8(l1[i] >= u1)) & k1
                cb[i] = plane_lut[i] & m
            continue
        for i in range(65536):
            cb[i] = 0
        for d in range(nd):
            t = thresholds[d, b]
            lut = score_luts[d]
            for i in range(65536):
                cb[i] |= np.uint8(lut[i] > t)
        for i in range(65536):
            cb[i] = plane_lut[i] & (np.uint8(255) * cb[i])
    ng = gstats.shape[0]
    # the sampled columns and rows of the greener statistics
    ns, nr = (cols + gstep - 1) // gstep, (rows + gstep - 1) // gstep
    if ((ns + 3) // 4) * nr <= 32767:
        # count, G and R summed in one int64 (bits 0-14, 15-37, 38-60): every interleaved
        # copy sums at most 32767 pixels, so no field overflows into the next
        packed = np.zeros((4, ng, 256), np.int64)
        for r in range(rows):
            cb, src, orow, hrow, px = comb[band_of_row[r]], hsv[r], out[r], hue[r], bgr[r]
            # every pixel classified without a branch, then the sample's statistics read
            # back from the row just written (in L1)
            for x in range(cols):
                h = src[x, 0]
                hrow[x] = h
                orow[x] = hue_lut[h] & cb[(np.int64(src[x, 1]) << 8) | np.int64(src[x, 2])]
            if r % gstep:
                continue
            pk = packed[:, gband_of_row[r]]
            for j in range(ns):
                x = j * gstep
                if orow[x]:
                    pk[j & 3, hrow[x]] += 1 + (np.int64(px[x, 1]) << 15) + (np.int64(px[x, 2]) << 38)
        for k in range(4):
            for g in range(ng):
                for c in range(256):
                    v = packed[k, g, c]
                    gstats[g, 0, c] += v & 0x7FFF
                    gstats[g, 1, c] += (v >> 15) & 0x7FFFFF
                    gstats[g, 2, c] += v >> 38
        return
    # four interleaved copies of the sums (see score_histograms)
    part = np.zeros((4, ng, 3, 256), np.int64)
    for r in range(rows):
        cb, src, orow, hrow, px = comb[band_of_row[r]], hsv[r], out[r], hue[r], bgr[r]
        for x in range(cols):
            h = src[x, 0]
            hrow[x] = h
            orow[x] = hue_lut[h] & cb[(np.int64(src[x, 1]) << 8) | np.int64(src[x, 2])]
        if r % gstep:
            continue
        g = gband_of_row[r]
        for j in range(ns):
            x = j * gstep
            if orow[x]:
                h = hrow[x]
                gs = part[j & 3, g]
                gs[0, h] += 1
                gs[1, h] += px[x, 1]
                gs[2, h] += px[x, 2]
    for k in range(4):
        for g in range(ng):
            for j in range(3):
                for c in range(256):
                    gstats[g, j, c] += part[k, g, j, c]


@njit(cache=True, nogil=True)
def _halves(joined, stalks, small, seeds_small):
    """`region_halves`' two half-resolution images of ``joined`` and ``stalks`` (no OR)."""
    h2, w2 = small.shape
    for i in range(h2):
        j0, s0, s1 = joined[2 * i], stalks[2 * i], stalks[2 * i + 1]
        out, seeds = small[i], seeds_small[i]
        for j in range(w2):
            out[j] = j0[2 * j]
            seeds[j] = (np.int32(s0[2 * j]) + s0[2 * j + 1] + s1[2 * j] + s1[2 * j + 1] + 2) >> 2


@njit(cache=True, nogil=True)
def region_halves(joined, stalks, small, seeds_small):
    """``joined |= stalks`` (in place), then both at half resolution as the reference makes
    them: ``small`` the nearest neighbour (pixel ``2i, 2j``, `cv2.resize` INTER_NEAREST at an
    exact factor 2), ``seeds_small`` the rounded 2x2 mean of the stalks (INTER_AREA at an
    exact factor 2: ``(a + b + c + d + 2) >> 2``). Rows and columns of ``joined`` are even."""
    h2, w2 = small.shape
    for i in range(2 * h2):
        jr, sr = joined[i], stalks[i]
        for x in range(joined.shape[1]):
            jr[x] |= sr[x]
    _halves(joined, stalks, small, seeds_small)


@njit(cache=True, nogil=True)
def _pick(a, b, take_max):
    return max(a, b) if take_max else min(a, b)


@njit(cache=True, nogil=True)
def _vext3(src, dst, take_max):
    # dst[y] = max (``take_max``) or min of src[y - 1], src[y], src[y + 1], rows clamped (the
    # replicated border); the interior rows as one flat loop (the loop-invariant choice is
    # hoisted out of the loops by LLVM, which keeps them vectorised)
    rows, cols = src.shape
    sf, df = src.ravel(), dst.ravel()
    if rows == 1:
        for x in range(cols):
            df[x] = sf[x]
        return
    a, b, o = sf[:cols], sf[cols:2 * cols], df[:cols]
    for x in range(cols):
        o[x] = _pick(a[x], b[x], take_max)
    n = (rows - 2) * cols
    a, b, c, o = sf[:n], sf[cols:cols + n], sf[2 * cols:2 * cols + n], df[cols:cols + n]
    for x in range(n):
        o[x] = _pick(a[x], _pick(b[x], c[x], take_max), take_max)
    e = (rows - 1) * cols
    a, b, o = sf[e - cols:e], sf[e:e + cols], df[e:e + cols]
    for x in range(cols):
        o[x] = _pick(a[x], b[x], take_max)


@njit(cache=True, nogil=True)
def close3_halves(colour, stalks, joined, small, seeds_small):
    """OpenCV's ``morphologyEx(colour, MORPH_CLOSE, 3x3 rect, borderType=BORDER_REPLICATE)``
    ORed with ``stalks`` into ``joined``, then `region_halves`' two half-resolution images:
    the dilation (max of the 3x3 neighbourhood, rows and columns clamped: the replicated
    border) and then the erosion (min, likewise), each as a vertical and a horizontal pass
    over the whole image as flat loops (the row ends, which a flat horizontal loop mixes
    with the neighbouring row, rewritten after it; 3x faster than row-by-row loops over a
    ring of dilated rows). Rows and columns of the images are even."""
    rows, cols = colour.shape
    n = rows * cols
    v = np.empty((rows, cols), np.uint8)
    d = np.empty((rows, cols), np.uint8)
    _vext3(colour, v, True)
    vf, df = v.ravel(), d.ravel()
    a, b, c, o = vf[: n - 2], vf[1 : n - 1], vf[2:], df[1 : n - 1]
    for x in range(n - 2):
        o[x] = max(a[x], max(b[x], c[x]))
    for y in range(rows):
        r, dr = v[y], d[y]
        dr[0] = max(r[0], r[1]) if cols > 1 else r[0]
        dr[cols - 1] = max(r[cols - 2], r[cols - 1]) if cols > 1 else r[0]
    _vext3(d, v, False)
    jf, sf = joined.ravel(), stalks.ravel()
    a, b, c, o, s = vf[: n - 2], vf[1 : n - 1], vf[2:], jf[1 : n - 1], sf[1 : n - 1]
    for x in range(n - 2):
        o[x] = min(a[x], min(b[x], c[x])) | s[x]
    for y in range(rows):
        r, jr, sr = v[y], joined[y], stalks[y]
        jr[0] = (min(r[0], r[1]) if cols > 1 else r[0]) | sr[0]
        jr[cols - 1] = (min(r[cols - 2], r[cols - 1]) if cols > 1 else r[0]) | sr[cols - 1]
    _halves(joined, stalks, small, seeds_small)


@njit(cache=True, nogil=True)
def region_keep(lab, n, seeds_small, min_seed_fraction, stalk_seed_fraction, min_area, foot_half,
                limits, foot_scale, joined, region):
    """The stand-region decision of `stages.stand_region` after the labelling, in one call.

    Regions (labels of the half-resolution ``lab``, ``n`` of them with the background) with
    enough stalk coverage are kept, cut
    in every column below the lowest kept stalk (widened by ``foot_half`` columns each side),
    copied back to full resolution (factor 2, nearest), dilated 3x3 and cut by ``joined``
    into ``region`` (uint8 255/0, the size of ``joined``). ``limits`` (rows of ``joined``)
    with ``foot_scale = foot_margin / 2`` > 0 lets the stand reach below its lowest stalk.
    Regions below ``min_seed_fraction`` but at or above ``stalk_seed_fraction`` (when that is
    the smaller) keep only their stalk pixels, widened 3x3
    (`wheatnav.vision.shadow.weak_region_stalks`).
    """
    h2, w2 = lab.shape
    # stalk coverage and area (pixel count, OpenCV's CC_STAT_AREA) of every region
    seeds = np.zeros(n, np.int64)
    area = np.zeros(n, np.int64)
    for i in range(h2):
        lr, sr = lab[i], seeds_small[i]
        # summed along runs of one label, added once per run (neighbours mostly share a
        # label: adding to it pixel by pixel waits on the previous add each time)
        cur = lr[0]
        ca = 0
        cs = 0
        for j in range(w2):
            lj = lr[j]
            if lj != cur:
                area[cur] += ca
                seeds[cur] += cs
                cur = lj
                ca = 0
                cs = 0
            ca += 1
            cs += sr[j]
        area[cur] += ca
        seeds[cur] += cs
    keep = np.zeros(n, np.uint8)
    weak = np.zeros(n, np.uint8)
    any_weak = False
    for k in range(1, n):
        a = np.float64(area[k])
        sd = seeds[k] / 255.0
        if sd >= max(1.0, min_seed_fraction * a) and a >= min_area:
            keep[k] = 255
        elif stalk_seed_fraction < min_seed_fraction and sd >= max(1.0, stalk_seed_fraction * a) \
                and a >= min_area:
            weak[k] = 255
            any_weak = True
    # the kept regions, and the stalks of the weak ones widened 3x3 (outside ignored)
    full = np.empty((h2, w2), np.uint8)
    for i in range(h2):
        lr, fr = lab[i], full[i]
        for j in range(w2):
            fr[j] = keep[lr[j]]
    if any_weak:
        for i in range(h2):
            for j in range(w2):
                if weak[lab[i, j]]:
                    on = False
                    for ii in range(max(0, i - 1), min(h2, i + 2)):
                        for jj in range(max(0, j - 1), min(w2, j + 2)):
                            if seeds_small[ii, jj]:
                                on = True
                    if on:
                        full[i, j] = 255
    # the lowest kept stalk of every column (after a horizontal dilation by foot_half)
    low_raw = np.full(w2, -1, np.int64)
    for i in range(h2):
        sr, fr = seeds_small[i], full[i]
        for j in range(w2):
            low_raw[j] = i if (sr[j] != 0) & (fr[j] != 0) else low_raw[j]
    low = np.full(w2, -1, np.int64)
    for j in range(w2):
        m = -1
        for d in range(max(0, j - foot_half), min(w2, j + foot_half + 1)):
            m = max(m, low_raw[d])
        if m >= 0 and foot_scale > 0:
            m += np.int64(np.floor(limits[min(max(2 * m, 0), limits.size - 1)] * foot_scale))
        low[j] = m
    kept = np.empty((h2, w2), np.uint8)
    for i in range(h2):
        fr, kr = full[i], kept[i]
        for j in range(w2):
            kr[j] = fr[j] & (np.uint8(0) - np.uint8(i <= low[j]))
    # nearest upscale by 2, 3x3 dilation (outside ignored), cut by joined; done on the half-
    # resolution rows: full-resolution column 2j sees working columns j-1, j, column 2j+1
    # sees j, j+1 (and the same for rows), so each half row is widened once to full width
    rows, cols = joined.shape
    # (columns 2j + 1 and 2j + 2 both see j, j + 1: the pairs' OR written twice, as bytes
    # of a uint16 times 0x0101, instead of two strided loops)
    hor = np.empty((h2, cols), np.uint8)
    pair = np.empty(max(w2 - 1, 1), np.uint16)
    pair8 = pair.view(np.uint8)
    for i in range(h2):
        kr, hr = kept[i], hor[i]
        hr[0] = kr[0]
        hr[cols - 1] = kr[w2 - 1]
        a, b = kr[: w2 - 1], kr[1:]
        for j in range(w2 - 1):
            pair[j] = np.uint16(a[j] | b[j]) * np.uint16(0x0101)
        mid = hr[1 : cols - 1]
        for x in range(cols - 2):
            mid[x] = pair8[x]
    for r in range(rows):
        i = r >> 1
        if r & 1:
            ha, hb = hor[i], hor[min(i + 1, h2 - 1)]
        else:
            ha, hb = hor[max(i - 1, 0)], hor[i]
        jr, out = joined[r], region[r]
        for x in range(cols):
            out[x] = (ha[x] | hb[x]) & jr[x]


@njit(cache=True, nogil=True)
def mask_scan(mask, open_half, top, bot, count, colsum, left):
    """Column extents, column counts and sums, and the left foot of every row, in one pass.

    Parameters
    ----------
    mask : ndarray, (rows, cols) uint8
    open_half : int
        Half width of the horizontal opening (kernel ``2 * open_half + 1`` by 1, OpenCV's
        default border: the image's outside neither erodes nor dilates) before the left foot.
    top, bot : ndarray, (cols,) int16
        Out: first and last nonzero row of each column, -1 where there is none.
    count, colsum : ndarray, (cols,) int64
        Out: nonzero pixels and sum of the values of each column.
    left : ndarray, (rows,) int64
        Out: leftmost pixel of each row of the opened mask, -1 where the row is empty.
    """
    rows, cols = mask.shape
    t = np.full(cols, -1, np.int32)
    bt = np.full(cols, -1, np.int32)
    n = np.zeros(cols, np.int32)
    # (int32 sums: 255 * rows fits; the bitwise & below, not "and": no branch per pixel)
    sm = np.zeros(cols, np.int32)
    h = open_half
    nw = cols // 8
    for r in range(rows):
        mr = mask[r]
        for x in range(cols):
            v = mr[x]
            n[x] += np.int32(v != 0)
            sm[x] += v
            bt[x] = r if v != 0 else bt[x]
            t[x] = r if (v != 0) & (t[x] < 0) else t[x]
        # opening: the leftmost eroded pixel q (its window, clipped to the image, all set),
        # moved left by the half width (the dilation reaches that far, not beyond the image)
        left[r] = -1
        run = 0
        # leading empty pixels skipped 8 at a time (no run starts there)
        x0 = 0
        if nw:
            words = mr[: nw * 8].view(np.uint64)
            while x0 < nw and words[x0] == 0:
                x0 += 1
            x0 *= 8
        for x in range(x0, cols):
            run = run + 1 if mr[x] != 0 else 0
            if x >= h and run >= min(x + 1, 2 * h + 1):
                left[r] = max(0, x - 2 * h)
                break
        if left[r] < 0 and run > 0:
            # windows clipped by the right border (q + h beyond the last column)
            for q in range(max(0, cols - h), cols):
                if run >= cols - max(0, q - h):
                    left[r] = max(0, q - h)
                    break
    for x in range(cols):
        top[x] = t[x]
        bot[x] = bt[x]
        count[x] = n[x]
        colsum[x] = sm[x]


@njit(cache=True, nogil=True)
def otsu_rows(hists, codes, seps):
    """`stages.otsu_threshold` of every row of a (m, 256) float64 stack of integer counts.

    The same IEEE operations in the same order as the numpy reference (the sums of integer
    counts are exact in any order), so the codes and separabilities are bit-identical.
    """
    m, nbin = hists.shape
    w0 = np.empty(nbin)
    mu = np.empty(nbin)
    for i in range(m):
        h = hists[i]
        n = 0.0
        sq = 0.0
        a = 0.0
        b = 0.0
        for k in range(nbin):
            a += h[k]
            b += h[k] * k
            sq += h[k] * (k * k)
            w0[k] = a
            mu[k] = b
        n = a
        if not n > 0:
            codes[i] = 127
            seps[i] = 0.0
            continue
        mu_t = mu[nbin - 1] / n
        var_t = sq / n - mu_t * mu_t
        best = -1.0
        kb = 0
        for k in range(nbin):
            den = w0[k] * (n - w0[k])
            d = mu_t * w0[k] - mu[k]
            sb = d * d / den if den > 0 else 0.0
            if sb > best:
                best = sb
                kb = k
        codes[i] = kb
        seps[i] = best / var_t if var_t > 1e-12 else 0.0


@njit(cache=True, nogil=True, inline="always")
def _reflect(p, n):
    # OpenCV's borderInterpolate for BORDER_REFLECT (fedcba|abcdefgh|hgfedcba)
    if n == 1:
        return 0
    while p < 0 or p >= n:
        p = -p - 1 if p < 0 else n - 1 - (p - n)
    return p


@njit(cache=True, nogil=True, inline="always")
def _tap_sums(p, k, n, o):
    # o[x] = p[x] + p[x + 1] + ... + p[x + k - 1] for x < n, two taps a loop
    if k == 1:
        a = p[:n]
        for x in range(n):
            o[x] = a[x]
        return
    a, b = p[:n], p[1 : 1 + n]
    for x in range(n):
        o[x] = a[x] + b[x]
    j = 2
    while j < k:
        a = p[j : j + n]
        if j + 1 < k:
            b = p[j + 1 : j + 1 + n]
            for x in range(n):
                o[x] += a[x] + b[x]
            j += 2
        else:
            for x in range(n):
                o[x] += a[x]
            j += 1


@njit(cache=True, nogil=True, inline="always")
def _tap_sums7x2(p, u, n, o, v, p2, u2):
    # `_tap_sums` at k = 7 of two rows in the same loops: pair sums p2[x] = p[x] + p[x + 1],
    # then o[x] = p2[x] + p2[x + 2] + p2[x + 4] + p[x + 6] (the same for u, u2 and v)
    a, b, c, d = p[: n + 4], p[1 : n + 5], u[: n + 4], u[1 : n + 5]
    q, r = p2[: n + 4], u2[: n + 4]
    for x in range(n + 4):
        q[x] = a[x] + b[x]
        r[x] = c[x] + d[x]
    q0, q2, q4, p6 = p2[:n], p2[2 : n + 2], p2[4 : n + 4], p[6 : n + 6]
    r0, r2, r4, u6 = u2[:n], u2[2 : n + 2], u2[4 : n + 4], u[6 : n + 6]
    for x in range(n):
        o[x] = q0[x] + q2[x] + q4[x] + p6[x]
        v[x] = r0[x] + r2[x] + r4[x] + u6[x]


@njit(cache=True, nogil=True)
def textured_gate(stalks, hsv, k, ratio, out, hs, hd, colour, lut, edges, step, min_share_den, cout):
    """`wheatnav.vision.shadow.textured_stalks` of a {0, 255} stalk mask and the V plane of ``hsv``.

    The same integer box sums as the reference's ``cv2.boxFilter`` calls (BORDER_REFLECT):
    ``col`` the k-row column sums of the value, ``step`` their forward column-to-column
    differences (the last column repeats its neighbour's), ``num`` the k x k box sums of
    ``step``, ``den`` of the value (the k-column box sums of ``col``); a stalk pixel is kept
    where ``num >= float32(den) * ratio`` in float32 (``ratio`` the float32
    ``min_contrast * k``), exactly the reference's ``cv2.compare``. The box sums are exact
    integers in any order. ``out`` (rows, cols) uint8 receives the kept stalks (255/0).
    ``hs``, ``hd`` (k + 1, cols): scratch rows of the horizontal box sums, int16 when
    ``255 k^2 <= 32767`` (k <= 11: twice the vector width), else int32; k <= 127 (the column
    sums are int16) and cols < 65536. ``hsv`` (rows, cols, 3) uint8 C-contiguous. Returns
    the number of stalk pixels removed.

    With a ``colour`` mask of the image's shape (else pass a (0, 0) array) and ``stalks``
    all-on (255 everywhere: ``out`` is then the texture map), it also applies
    `wheatnav.vision.stages.shaded_soil_cut` (`soil_saturation` with ``lut``, ``edges``,
    ``step``, ``min_share_den`` for the bands' soil medians): ``cout`` = ``colour`` without the
    pixels whose S is below their band's median and which lack the texture (the same
    ``num >= den * ratio``).
    """
    rows, cols = stalks.shape
    r = k // 2
    w = cols + 2 * r
    # (every inner loop indexes a view with the bare loop variable: an offset index such as
    # a[x + j] keeps numba's negative-index wraparound check and LLVM from vectorising)
    # the V plane, contiguous: one flat loop over the C-contiguous ``hsv`` (LLVM turns the
    # stride-3 read into byte shuffles: 2.5x faster than a loop per row of ``hsv[y][x, 2]``)
    val = np.empty((rows, cols), np.uint8)
    hf, vf = hsv.ravel(), val.ravel()
    cut = colour.shape[0] == rows and colour.shape[1] == cols and rows > 0
    sat = np.empty((rows if cut else 0, cols if cut else 0), np.uint8)
    smed = np.zeros(rows if cut else 0, np.uint8)
    if cut:
        sf = sat.ravel()
        for x in range(rows * cols):
            sf[x] = hf[3 * x + 1]
            vf[x] = hf[3 * x + 2]
        med = np.empty(edges.size - 1, np.int64)
        soil_saturation(hsv, colour, lut, edges, step, min_share_den, med)
        for b in range(edges.size - 1):
            # S < 0 never holds: a band without soil cuts nothing
            for y in range(edges[b], edges[b + 1]):
                smed[y] = max(med[b], 0)
    else:
        for x in range(rows * cols):
            vf[x] = hf[3 * x + 2]
    # reflected column of every padded position (r columns each side)
    xi = np.empty(w, np.int64)
    for j in range(w):
        xi[j] = _reflect(j - r, cols)
    # k-row column sums of the value (vertical running sum, reflected rows), <= 255 k
    # (kept in the padded row's middle itself, which the horizontal boxes read)
    cpad = np.zeros(w, np.int16)
    acc = cpad[r : r + cols]
    for dy in range(-r, r + 1):
        va = val[_reflect(dy, rows)]
        for x in range(cols):
            acc[x] += va[x]
    # the box sums of the last k + 1 rows only (ring buffer, row t in slot t % m): the running
    # vertical sum of row y adds row y + r and drops row y - r - 1 (reflected rows fold into
    # max(0, y - r - 1) .. min(rows - 1, y + r))
    m = k + 1
    spad = np.empty(w, np.int16)
    num = np.empty(cols, np.int32)
    smid = spad[r : r + cols]
    s2, c2 = np.empty(w, np.int16), np.empty(w, np.int16)
    acc1 = acc[1:]
    kept = 0
    total = 0
    for t in range(rows + r):
        if t < rows:
            if t > 0:
                va, vb = val[_reflect(t + r, rows)], val[_reflect(t - r - 1, rows)]
                for x in range(cols):
                    acc[x] += np.int16(va[x]) - np.int16(vb[x])
            for x in range(cols - 1):
                smid[x] = abs(acc1[x] - acc[x])
            smid[cols - 1] = smid[cols - 2] if cols >= 2 else 0
            for j in range(r):
                cpad[j] = cpad[r + xi[j]]
                spad[j] = spad[r + xi[j]]
                cpad[r + cols + j] = cpad[r + xi[r + cols + j]]
                spad[r + cols + j] = spad[r + xi[r + cols + j]]
            # horizontal k-box sums: two shifted views of the padded row added per loop (k = 7:
            # four loops per row and sum, where sums over 2^q columns took seven); exact
            # integers in any order
            hsy, hdy = hs[t % m], hd[t % m]
            if k == 7:
                # (the default window) pair sums first, then three of them and the last tap:
                # 4 adds per column and sum in two loops instead of 6 in four
                _tap_sums7x2(spad, cpad, cols, hsy, hdy, s2, c2)
            else:
                _tap_sums(spad, k, cols, hsy)
                _tap_sums(cpad, k, cols, hdy)
        y = t - r
        if y < 0:
            continue
        # vertical k-box of the step boxes at row y (the column sums already span k rows),
        # a running sum down the rows
        if y == 0:
            for x in range(cols):
                num[x] = 0
            for dy in range(-r, r + 1):
                hy = hs[_reflect(dy, rows) % m]
                for x in range(cols):
                    num[x] += hy[x]
        else:
            ha, hb = hs[_reflect(y + r, rows) % m], hs[_reflect(y - r - 1, rows) % m]
            for x in range(cols):
                num[x] += np.int32(ha[x]) - np.int32(hb[x])
        sr, orow, den = stalks[y], out[y], hd[y % m]
        # the row's counts in uint16 (cols < 65536; a wider sum does not vectorise as well)
        rt = np.uint16(0)
        rk = np.uint16(0)
        for x in range(cols):
            on = np.uint8(sr[x] != 0)
            ok = np.uint8(np.float32(num[x]) >= np.float32(den[x]) * ratio)
            orow[x] = np.uint8(0) - (on & ok)
            rt += on
            rk += on & ok
        total += rt
        kept += rk
        if cut:
            # (the texture of every pixel: ``stalks`` is all-on here, so orow is the map)
            m8, cr, sy, co = smed[y], colour[y], sat[y], cout[y]
            for x in range(cols):
                # kept unless crop-coloured, less saturated than the soil and flat
                co[x] = cr[x] & ((np.uint8(0) - np.uint8(sy[x] >= m8)) | orow[x])
    return total - kept


@njit(cache=True, nogil=True)
def soil_saturation(hsv, colour, lut, edges, step, min_share_den, out):
    """`wheatnav.vision.stages.soil_saturation`: per band of ``edges`` the lower median S code of
    the sampled soil (hue inside the wedge ``lut``, ``colour == 0``; rows ``r0 + ((-r0) mod
    step)`` by ``step``, columns by ``step``), -1 when the soil is under 1 / ``min_share_den``
    of the samples. ``hsv`` (rows, cols, 3) uint8 C-contiguous, ``colour`` (rows, cols) uint8;
    ``out`` (bands,) int64."""
    cols = colour.shape[1]
    hist = np.zeros(256, np.int64)
    for b in range(edges.size - 1):
        r0, r1 = edges[b], edges[b + 1]
        for x in range(256):
            hist[x] = 0
        n = 0
        total = 0
        rs = r0 + (-r0) % step
        for r in range(rs, r1, step):
            hr, cr = hsv[r], colour[r]
            for c in range(0, cols, step):
                if cr[c] == 0 and lut[hr[c, 0]] != 0:
                    hist[hr[c, 1]] += 1
                    n += 1
            total += (cols + step - 1) // step
        out[b] = -1
        if n > 0 and n * min_share_den >= total:
            need = (n + 1) // 2
            acc = 0
            for x in range(256):
                acc += hist[x]
                if acc >= need:
                    out[b] = x
                    break


@njit(cache=True, nogil=True)
def band_medians(top, bot, c0, c1):
    """Medians of the crop height ``bot - top + 1`` and of ``bot`` over the columns
    ``c0 .. c1 - 1`` that hold crop (``bot >= 0``), as `np.median` forms them (the middle
    value, or the mean of the two middle values). Returns ``(n, height, bottom)``; the
    medians are NaN when no column holds crop."""
    n = 0
    hs = np.empty(max(0, c1 - c0), np.float64)
    bs = np.empty(max(0, c1 - c0), np.float64)
    for c in range(c0, c1):
        if bot[c] >= 0:
            hs[n] = np.float64(np.int16(bot[c] - top[c] + 1))
            bs[n] = np.float64(bot[c])
            n += 1
    if n == 0:
        return 0, np.nan, np.nan
    hs = np.sort(hs[:n])
    bs = np.sort(bs[:n])
    if n % 2:
        return n, hs[n // 2], bs[n // 2]
    return n, (hs[n // 2 - 1] + hs[n // 2]) / 2.0, (bs[n // 2 - 1] + bs[n // 2]) / 2.0


@njit(cache=True, nogil=True)
def _block_sum(a, lo, n):
    # numpy's float64 add.reduce of a contiguous run of n <= 128 values: 8-way unrolled
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[lo + i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@njit(cache=True, nogil=True)
def _half(n):
    # numpy's pairwise split: half, rounded down to a multiple of the unroll factor 8
    n2 = n // 2
    return n2 - n2 % 8


@njit(cache=True, nogil=True)
def _pairwise_sum1(a, lo, n):
    if n <= 128:
        return _block_sum(a, lo, n)
    n2 = _half(n)
    return _block_sum(a, lo, n2) + _block_sum(a, lo + n2, n - n2)


@njit(cache=True, nogil=True)
def _pairwise_sum(a, lo, n):
    """numpy's float64 sum (``add.reduce``) of ``a[lo : lo + n]``, bit for bit: pairwise halves
    down to 8-way unrolled blocks of <= 128 values, the same additions in the same order;
    two levels of halves, which numpy's split needs for every n <= 488 (not recursive:
    numba cannot cache a recursive function)."""
    if n > 488:
        raise ValueError("pairwise sum of more than 488 values")
    if n <= 128:
        return _block_sum(a, lo, n)
    n2 = _half(n)
    return _pairwise_sum1(a, lo, n2) + _pairwise_sum1(a, lo + n2, n - n2)


@njit(cache=True, nogil=True)
def edge_ransac(left, row_ok, tab_x, tab_y, pairs, tan_max, inlier_m, min_points, dx, dy, thr, sel):
    """The first half of `wheatnav.vision.observe._fit_edge_rows` on a ground table: the
    left feet of the rows, their ground points and the deterministic RANSAC (MSAC) line's
    inliers, with numpy's arithmetic in numpy's order (bit-identical; the least-squares
    refinements that follow use BLAS dot products and stay in numpy).

    Parameters
    ----------
    left : ndarray, (h,) int64
        Leftmost pixel of each row of the opened mask, -1 for none.
    row_ok : ndarray, (h,) bool
        Rows below the horizon (``row_in > horizon + 2``).
    tab_x, tab_y : ndarray, (h, w) float64
        Ground point (forward, left of the camera foot, m) of every pixel (`_ground_table`).
    pairs : ndarray, (161, 2, 64) int64
        The hypothesis pairs of every point count (`_hypothesis_pairs`).
    tan_max : float
        ``tan(max_angle_deg)``.
    dx, dy, thr : ndarray, (h,) float64
        Out: the ground points (forward, left, m) and their inlier distances.
    sel : ndarray, (h,) bool
        Out: the best hypothesis's inliers.

    Returns
    -------
    int
        The number of points ``n`` (``dx[:n]`` ...), 0 when there is no line.
    """
    h = left.size
    idx = np.empty(h, np.int64)
    m = 0
    for r in range(h):
        if left[r] > 0 and row_ok[r]:
            idx[m] = r
            m += 1
    if m < min_points:
        return 0
    step = 1
    if m > 160:
        step = (m + 159) // 160
    n = 0
    for q in range(0, m, step):
        r = idx[q]
        x = tab_x[r, left[r]]
        if np.isfinite(x) and x > 0 and x < 30:
            dx[n] = x
            dy[n] = tab_y[r, left[r]]
            n += 1
    if n < min_points:
        return 0
    pi, pj = pairs[n, 0], pairs[n, 1]
    nh = 0
    hk = np.empty(64, np.float64)
    hc = np.empty(64, np.float64)
    for q in range(64):
        i, j = pi[q], pj[q]
        ddx = dx[j] - dx[i]
        if abs(ddx) >= 0.1:
            k = (dy[j] - dy[i]) / ddx
            if abs(k) <= tan_max:
                hk[nh] = k
                hc[nh] = dy[i] - k * dx[i]
                nh += 1
    if nh == 0:
        return 0
    for p in range(n):
        thr[p] = inlier_m + 0.015 * dx[p]
    cost = np.empty(n, np.float64)
    best = 0
    best_cost = np.inf
    for q in range(nh):
        k, c0 = hk[q], hc[q]
        nrm = np.sqrt(1 + k * k)
        for p in range(n):
            res = abs(dy[p] - (c0 + k * dx[p])) / nrm
            e = min(res, thr[p])
            cost[p] = (e * e) / (thr[p] * thr[p])
        s = _pairwise_sum(cost, 0, n)
        if s < best_cost:
            best_cost = s
            best = q
    k, c0 = hk[best], hc[best]
    nrm = np.sqrt(1 + k * k)
    ns = 0
    for p in range(n):
        sel[p] = abs(dy[p] - (c0 + k * dx[p])) / nrm < thr[p]
        ns += sel[p]
    if ns < min_points:
        return 0
    return n


@njit(cache=True, nogil=True)
def edge_centred(dx, dy, sel, n, xi, xc, yc, st, want_far):
    """The selected points of `edge_ransac` as `_line_lsq` prepares them: ``xi`` the selected
    forward distances, ``xc = xi - mean(xi)``, ``yc = yi - mean(yi)`` (numpy's pairwise
    means); ``st`` out: mean x, mean y, min x, max x and, with ``want_far``, the far end of
    the run of inliers nearest the camera (gaps above 0.25 m + 10 %). Returns their count."""
    ni = 0
    for p in range(n):
        if sel[p]:
            xi[ni] = dx[p]
            yc[ni] = dy[p]
            ni += 1
    xm = _pairwise_sum(xi, 0, ni) / ni
    ym = _pairwise_sum(yc, 0, ni) / ni
    lo, hi = xi[0], xi[0]
    for q in range(ni):
        lo = min(lo, xi[q])
        hi = max(hi, xi[q])
        xc[q] = xi[q] - xm
        yc[q] = yc[q] - ym
    st[0], st[1], st[2], st[3] = xm, ym, lo, hi
    if want_far:
        xs = np.sort(xi[:ni])
        far = xs[ni - 1]
        for q in range(ni - 1):
            if xs[q + 1] - xs[q] > 0.25 + 0.1 * xs[q]:
                far = xs[q]
                break
        st[4] = far
    return ni


@njit(cache=True, nogil=True)
def edge_reselect(dx, dy, thr, n, kk, cc, nrm, sel):
    """Inliers of the line ``y = kk x + cc`` (``nrm = sqrt(1 + kk^2)``): ``sel`` out; returns
    their count."""
    ns = 0
    for p in range(n):
        sel[p] = abs(dy[p] - (cc + kk * dx[p])) / nrm < thr[p]
        ns += sel[p]
    return ns


@njit(cache=True, nogil=True)
def extents_to_input(top_w, bot_w, ci, first_in, last_in, top, bot):
    """Column extents of the upscaled mask from the working mask's: input column ``c`` copies
    working column ``ci[c]``; its first crop row is the first input row copied from the
    working top row (``first_in``), its last the last one copied from the working bottom row
    (``last_in``); -1 where the column holds no crop. ``top``, ``bot`` (cols,) int16 out."""
    for c in range(ci.size):
        j = ci[c]
        t, b = top_w[j], bot_w[j]
        top[c] = first_in[t] if t >= 0 else -1
        bot[c] = last_in[b] if b >= 0 else -1


@njit(cache=True, nogil=True)
def measure_scan(region, open_half, ci, first_in, last_in, c0, c1, top_w, bot_w, left, colsum, top, bot, out):
    """The per-frame scans of `wheatnav.vision.observe._measure` in one call: `mask_scan` of
    the working ``region`` (extents ``top_w``/``bot_w``, the column sums as float64 into
    ``colsum``, the left feet ``left``), `extents_to_input` (``top``/``bot`` of the upscaled
    mask) and `band_medians` of the input columns ``c0 .. c1 - 1``. ``out`` (2,) int64
    receives the region's pixel count and the sum of its column sums (exact integers).
    Returns `band_medians`'s ``(n, median height, median bottom)``."""
    w = region.shape[1]
    col_n = np.empty(w, np.int64)
    col_s = np.empty(w, np.int64)
    mask_scan(region, open_half, top_w, bot_w, col_n, col_s, left)
    n = 0
    s = 0
    for x in range(w):
        n += col_n[x]
        s += col_s[x]
        colsum[x] = np.float64(col_s[x])
    out[0] = n
    out[1] = s
    extents_to_input(top_w, bot_w, ci, first_in, last_in, top, bot)
    return band_medians(top, bot, c0, c1)


@njit(cache=True, nogil=True)
def sparse_cut(region, stalks, k, need, out):
    """`stages.sparse_stalks_cut` of {0, 255} masks in one pass: ``out`` is ``region`` where
    the k x k box (BORDER_REPLICATE) around a pixel holds at least ``need`` stalk pixels
    (the integer count from which the reference's float32 comparison holds), or where the
    stalks dilated 3x3 are set (outside ignored); else 0.

    The box counts are exact integers: a running k-row count per column (a replicated
    border folds into clamped row indices, whose window moves by one row at a time like any
    other), then along the row the difference of two prefix sums k apart, the replicated
    border being the first or last column's count repeated. k <= 32767.
    """
    rows, cols = region.shape
    r = k // 2
    col = np.zeros(cols, np.int16)
    for dy in range(-r, r + 1):
        sr = stalks[min(max(dy, 0), rows - 1)]
        for x in range(cols):
            col[x] += np.int16(sr[x] != 0)
    pre = np.zeros(cols + 2 * r + 1, np.int32)
    pre_mid, pre_end = pre[r + 1 : r + 1 + cols], pre[r + 1 + cols :]
    hi, lo = pre[k : k + cols], pre[:cols]
    # the rows' OR with a replicated column each side (the 3x3 dilation's horizontal half)
    vp = np.empty(cols + 2, np.uint8)
    va, vb, vc = vp[:cols], vp[1 : cols + 1], vp[2:]
    for y in range(rows):
        rr, orow = region[y], out[y]
        has = np.uint8(0)
        for x in range(cols):
            has |= rr[x]
        if has:
            c0, c1 = np.int32(col[0]), np.int32(col[cols - 1])
            s = np.int32(0)
            for j in range(r):
                s += c0
                pre[j + 1] = s
            for x in range(cols):
                s += col[x]
                pre_mid[x] = s
            for j in range(r):
                s += c1
                pre_end[j] = s
            sa, sb, sc = stalks[max(y - 1, 0)], stalks[y], stalks[min(y + 1, rows - 1)]
            for x in range(cols):
                vb[x] = sa[x] | sb[x] | sc[x]
            vp[0], vp[cols + 1] = vp[1], vp[cols]
            for x in range(cols):
                keep = np.uint8(hi[x] - lo[x] >= need) | np.uint8((va[x] | vb[x] | vc[x]) != 0)
                orow[x] = rr[x] & (np.uint8(0) - keep)
        else:
            for x in range(cols):
                orow[x] = 0
        if y + 1 < rows:
            sa, sb = stalks[min(y + 1 + r, rows - 1)], stalks[max(y - r, 0)]
            for x in range(cols):
                col[x] += np.int16(sa[x] != 0) - np.int16(sb[x] != 0)


@njit(cache=True, nogil=True, inline="always")
def _py_min(a, b):
    # Python's min(a, b): the first argument unless the second is smaller
    return b if b < a else a


@njit(cache=True, nogil=True, inline="always")
def _py_max(a, b):
    # Python's max(a, b): the first argument unless the second is larger
    return b if b > a else a


@njit(cache=True, nogil=True)
def colour_thresholds(hists, adaptive, dpar, ithr, ts0):
    """The per-band thresholds of `stages._banded_thresholds` from the score histograms: Otsu
    (`otsu_rows`), `stages._threshold_from_otsu`, the band-drop limit and the integer codes,
    with the same float64 operations in the same order as the Python reference.

    Parameters
    ----------
    hists : ndarray, (nd, nb, 256) int64
        Score histograms of the candidates per direction and band (`score_histograms`).
    adaptive : ndarray, (nd,) bool
        ``adaptive and adaptive_range > 0`` of each direction.
    dpar : ndarray, (nd, 7) float64
        Per direction: soil_threshold, adaptive_range, min_separability, full_separability,
        the score range's lo and hi (`stages.score_range`), band_drop_max.
    ithr : ndarray, (nd, nb) int64
        Out: ``floor((t - lo) / (hi - lo) * 255)`` of each threshold ``t``.
    ts0 : ndarray, (nb,) float64
        Out: the first direction's thresholds (score units).
    """
    nd, nb = hists.shape[0], hists.shape[1]
    row = np.empty((1, 256), np.float64)
    code = np.empty(1, np.int64)
    sep = np.empty(1, np.float64)
    for j in range(nd):
        t0, rng, mins, fulls = dpar[j, 0], dpar[j, 1], dpar[j, 2], dpar[j, 3]
        lo, hi, drop = dpar[j, 4], dpar[j, 5], dpar[j, 6]
        prev = 0.0
        for b in range(nb):
            t = t0
            if adaptive[j]:
                total = 0.0
                for c in range(256):
                    row[0, c] = np.float64(hists[j, b, c])
                    total += row[0, c]
                otsu_rows(row, code, sep)
                s = sep[0]
                if not total < 64 and not s < mins:
                    span = fulls - mins
                    w = 1.0 if span <= 0 else _py_min(1.0, (s - mins) / span)
                    tt = lo + (code[0] + 0.5) / 255.0 * (hi - lo)
                    tt = _py_min(_py_max(tt, t0 - rng), t0 + rng)
                    t = t0 + w * (tt - t0)
            if b > 0 and drop >= 0:
                t = _py_max(t, prev - drop)
            prev = t
            ithr[j, b] = np.int64(np.floor((t - lo) / (hi - lo) * 255.0))
            if j == 0:
                ts0[b] = t


@njit(cache=True, nogil=True)
def _chroma(n, sum_g, sum_r):
    # `stages._class_chromaticity`
    scale = 1.0 / n if n else 0.0
    g = np.float64(sum_g) * scale
    r = np.float64(sum_r) * scale
    return 0.5 if r + g <= 0 else g / (r + g)


@njit(cache=True, nogil=True)
def greener_candidate(gstats, lo, top, separability, min_share, hue_gap_deg, chroma_gap, edge_share, weight):
    """Whether some band of `stages.greener_cuts` has a hue split (`stages._greener_cut`) whose
    upper class is greener by ``chroma_gap``: only then can a cut be found (and checked, and
    propagated); without one `stages.greener_cuts` returns no cut. The same float64 arithmetic
    (sums of integer counts are exact in any order).

    Parameters
    ----------
    gstats : ndarray, (bands, 3, 256) int64
        `stages.greener_stats`.
    lo : int
        Hue code of the wedge's lower plane (the histograms are read from it).
    top : int
        ``int(width * 256 / 360)`` of the wedge's width in degrees.
    edge_share : float
        `stages._EDGE_SHARE`.
    weight : float
        Pixels per count (the statistics' sampling step squared).
    """
    ng = gstats.shape[0]
    hr = np.empty((1, 256), np.float64)
    cum = np.empty((3, 256), np.int64)
    code = np.empty(1, np.int64)
    sep = np.empty(1, np.float64)
    for b in range(ng):
        n = 0.0
        for j in range(3):
            s = np.int64(0)
            for c in range(256):
                s += gstats[b, j, (c + lo) % 256]
                cum[j, c] = s
        for c in range(256):
            hr[0, c] = np.float64(gstats[b, 0, (c + lo) % 256])
            n += hr[0, c]
        otsu_rows(hr, code, sep)
        k = code[0]
        if n * weight < 64 or sep[0] < separability:
            continue
        n0 = 0.0
        d0 = 0.0
        for c in range(k + 1):
            n0 += hr[0, c]
            d0 += hr[0, c] * np.float64(c)
        n1 = n - n0
        if n0 <= 0 or n1 <= 0 or n0 < min_share * n or n1 < min_share * n:
            continue
        d1 = 0.0
        for c in range(k + 1, 256):
            d1 += hr[0, c] * np.float64(c)
        m0 = d0 / n0
        m1 = d1 / n1
        if (m1 - m0) * 360.0 / 256.0 < hue_gap_deg:
            continue
        edge = 0.0
        for c in range(max(k + 1, top - 2), min(top + 1, 256)):
            edge += hr[0, c]
        if edge > edge_share * n1:
            continue
        g_low = _chroma(cum[0, k], cum[1, k], cum[2, k])
        g_high = _chroma(cum[0, 255] - cum[0, k], cum[1, 255] - cum[1, k], cum[2, 255] - cum[2, k])
        if g_high - g_low < chroma_gap:
            continue
        return True
    return False


@njit(cache=True, nogil=True, inline="always")
def _half_row(img, out, i, colsum, mean):
    # output row i of `half_bgr`: the row pair summed down the columns and then with the
    # pixel 3 bytes to the right as flat byte rows (vector loops), every other pixel copied out
    w2 = out.shape[1]
    n = 6 * w2
    right = colsum[3:]
    a, b = img[2 * i].ravel(), img[2 * i + 1].ravel()
    for x in range(n):
        colsum[x] = np.uint16(a[x]) + b[x]
    for x in range(n - 3):
        mean[x] = np.uint8((colsum[x] + right[x] + np.uint16(2)) >> 2)
    o = out[i].ravel()
    for j in range(w2):
        o[3 * j] = mean[6 * j]
        o[3 * j + 1] = mean[6 * j + 1]
        o[3 * j + 2] = mean[6 * j + 2]


@njit(cache=True, nogil=True)
def half_bgr(img, out):
    """The 2x2 mean of an interleaved 3-channel uint8 image, as OpenCV's INTER_AREA at an
    exact factor 2 forms it: ``(a + b + c + d + 2) >> 2`` per channel.

    Parameters
    ----------
    img : ndarray, (2 h, 2 w, 3) uint8, C-contiguous
    out : ndarray, (h, w, 3) uint8, C-contiguous
        Out.

    Each row pair is summed down the columns and then with the pixel 3 bytes to the right as
    flat byte rows (vector loops), and every other pixel of the result is copied out. A
    camera frame is not in cache: each row pair is prefetched four pairs ahead (640x480 read
    from memory ~0.18 -> ~0.14 ms here, in cache ~0.08 -> ~0.07 ms).
    """
    h2, w2 = out.shape[0], out.shape[1]
    n = 6 * w2
    colsum = np.empty(n, np.uint16)
    mean = np.empty(n, np.uint8)
    right = colsum[3:]
    flat = img.ravel()
    for i in range(h2):
        ahead = (2 * i + 8) * n
        if ahead + 2 * n <= flat.size:
            for q in range(0, 2 * n, 64):
                _prefetch(flat, ahead + q)
        a, b = img[2 * i].ravel(), img[2 * i + 1].ravel()
        for x in range(n):
            colsum[x] = np.uint16(a[x]) + b[x]
        for x in range(n - 3):
            mean[x] = np.uint8((colsum[x] + right[x] + np.uint16(2)) >> 2)
        o = out[i].ravel()
        for j in range(w2):
            o[3 * j] = mean[6 * j]
            o[3 * j + 1] = mean[6 * j + 1]
            o[3 * j + 2] = mean[6 * j + 2]


@njit(cache=True, nogil=True)
def half_bgr_plain(img, out):
    """`half_bgr` without the prefetch (where numba cannot compile the intrinsic)."""
    colsum = np.empty(6 * out.shape[1], np.uint16)
    mean = np.empty(6 * out.shape[1], np.uint8)
    for i in range(out.shape[0]):
        _half_row(img, out, i, colsum, mean)


@njit(cache=True, nogil=True)
def widen_rows(mask, f, out):
    """The nearest upscale of ``mask`` (h, w) by an exact integer factor ``f`` into ``out``
    (f h, f w): each byte f times along the row, each row f times (what OpenCV's
    INTER_NEAREST copies at an exact factor 2 or 4, see `stages.work_to_input`)."""
    h, w = mask.shape
    cols = w * f
    for i in range(h):
        m, o = mask[i], out[f * i]
        if f == 2:
            for x in range(w):
                o[2 * x] = m[x]
                o[2 * x + 1] = m[x]
        else:
            for x in range(w):
                for j in range(f):
                    o[f * x + j] = m[x]
        for j in range(1, f):
            d = out[f * i + j]
            for x in range(cols):
                d[x] = o[x]


@njit(cache=True, nogil=True)
def colour_pass(hsv, hue_lut, plane_lut, score_luts, band_of_row, step, adaptive, dpar, bgr, gband_of_row,
                greener, gpar, out, hue, gstats, ts0):
    """`score_histograms`, `colour_thresholds`, `colour_threshold` and (with ``greener``)
    `greener_candidate` in one call (``gpar`` its arguments after ``gstats``); ``step`` samples
    both the score histograms and the greener statistics. Returns `greener_candidate`'s
    answer, False without ``greener``."""
    nd, nb = dpar.shape[0], ts0.size
    hists = np.zeros((nd, nb, 256), np.int64)
    if adaptive.any():
        score_histograms(hsv, hue_lut, plane_lut, score_luts, band_of_row, step, hists)
    ithr = np.empty((nd, nb), np.int64)
    colour_thresholds(hists, adaptive, dpar, ithr, ts0)
    colour_threshold(hsv, hue_lut, plane_lut, score_luts, band_of_row, ithr, bgr, gband_of_row, step,
                     out, hue, gstats)
    if not greener:
        return False
    return greener_candidate(gstats, gpar[0], gpar[1], gpar[2], gpar[3], gpar[4], gpar[5], gpar[6],
                             np.float64(step * step))


@njit(cache=True, nogil=True)
def hist_quantiles(hists, qs, out):
    """`stages._hist_quantile` of every row of ``hists`` (int64) at every ``qs``: the first
    code whose cumulative count reaches ``q`` times the row's total (``searchsorted`` left of
    the float product, as numpy)."""
    for b in range(hists.shape[0]):
        h = hists[b]
        tot = 0
        for i in range(h.size):
            tot += h[i]
        for j in range(qs.size):
            v = qs[j] * tot
            c = 0
            i = 0
            while i < h.size:
                c += h[i]
                if c >= v:
                    break
                i += 1
            out[b, j] = i


@njit(cache=True, nogil=True)
def green_groups(flat, region, g, d, rcp, avg, on, touch, steps, s=1):
    """`stages.green_among_crop`'s per-row-group inputs in one pass over the working image.

    For each group of ``g`` rows ``g i .. g i + g - 1`` of ``flat`` (rows, cols * 3) uint8 (the
    working image's flat rows): ``avg`` (ng, cols * 3), the rounded means of the ``d`` rows
    centred on it (``g i - (d - g) / 2 ..``) down each column, rows replicated at the borders
    (running uint16 column sums, ``d * 255`` < 65536; the division as a float32 product
    ``(sum + d // 2) * rcp`` truncated, a reciprocal `fast._mean_rcp` has checked exact for
    every sum); ``on`` and ``touch`` the minimum and
    maximum of the group's ``region`` pixels down each column (not written for ``g`` 1: the
    groups are the region's rows); and ``steps`` (256,) int64 (added to): the absolute steps
    of G between rows ``g i`` and ``g i + 1`` where both lie in the region, for every ``s``-th
    group ``i`` and column (`stages.green_sample_step`; 1: all). ng = rows // g (the rows of a
    remainder are read by the means only).
    """
    rows, n = flat.shape
    ng, cols = on.shape
    up = (d - g) // 2
    # float32 lanes: twice as many per vector as the integer multiply-shift's 64-bit ones
    hf, r32 = np.float32(d // 2), np.float32(rcp)
    acc = np.zeros(n, np.uint16)
    # the steps' histogram as four interleaved copies (neighbouring pixels' steps are alike and
    # would wait for each other's increment), a pixel not in both rows counted in one of 64
    # spare bins of its copy (no branch, no chain through one spare bin)
    part = np.zeros((4, 320), np.int32)
    p0, p1, p2, p3 = part[0], part[1], part[2], part[3]
    code = np.empty(cols + 3, np.uint16)
    for j in range(-up, d - up):
        src = flat[min(max(j, 0), rows - 1)]
        for x in range(n):
            acc[x] += np.uint16(src[x])
    for i in range(ng):
        dst = avg[i]
        for x in range(n):
            dst[x] = np.uint8(np.int32((np.float32(acc[x]) + hf) * r32))
        if g > 1:
            o, t, r0 = on[i], touch[i], region[g * i]
            for x in range(cols):
                o[x] = r0[x]
                t[x] = r0[x]
            for j in range(1, g):
                rj = region[g * i + j]
                for x in range(cols):
                    o[x] = min(o[x], rj[x])
                    t[x] = max(t[x], rj[x])
        if g * i + 1 < rows and i % s == 0:
            g0, g1, q0, q1 = flat[g * i].ravel(), flat[g * i + 1].ravel(), region[g * i], region[g * i + 1]
            nc = (cols + s - 1) // s
            if s == 1:
                for x in range(cols):
                    st = np.uint16(abs(np.int16(g1[3 * x + 1]) - np.int16(g0[3 * x + 1])))
                    spare = np.uint16(256) | (np.uint16(x >> 2) & np.uint16(63))
                    code[x] = spare if (q0[x] & q1[x]) == 0 else st
            else:
                # (every s-th column: the statistics' sample, `stages.green_sample_step`)
                for j in range(nc):
                    x = s * j
                    st = np.uint16(abs(np.int16(g1[3 * x + 1]) - np.int16(g0[3 * x + 1])))
                    spare = np.uint16(256) | (np.uint16(j >> 2) & np.uint16(63))
                    code[j] = spare if (q0[x] & q1[x]) == 0 else st
            x = 0
            while x + 4 <= nc:
                p0[np.uint64(code[x])] += 1
                p1[np.uint64(code[x + 1])] += 1
                p2[np.uint64(code[x + 2])] += 1
                p3[np.uint64(code[x + 3])] += 1
                x += 4
            while x < nc:
                p0[np.uint64(code[x])] += 1
                x += 1
        # the window moves down by the group
        lo = g * i - up
        for j in range(g):
            add, sub = flat[min(lo + d + j, rows - 1)], flat[max(lo + j, 0)]
            for x in range(n):
                acc[x] = acc[x] + np.uint16(add[x]) - np.uint16(sub[x])
    for i in range(256):
        steps[i] += p0[i] + p1[i] + p2[i] + p3[i]


@njit(cache=True, nogil=True)
def green_decide(hsv, on, touch, flat, clipped, band_of_row, nb, rot, steps, k, qs, margin_codes, spread, noise,
                 c60, g, region, out, drop=False, s=1):
    """`stages.green_among_crop` from `green_groups`' images, the HSV of ``avg`` and the
    working image's flat rows ``flat`` (`stages.unclipped_columns` of the ``k`` rows averaged
    at the pixels that pass the hue tests, ``clipped`` its bound): the
    per-band histograms of the rotated hue codes (``(h + rot) & 255``) of the groups ``on``
    the region, `stages.green_cuts` (the same float64 arithmetic; ``margin_codes`` is
    ``crop_green_margin_deg * _CODES_PER_DEG`` and ``c60`` ``60 * _CODES_PER_DEG``, formed
    by the caller as the reference forms them), `stages.green_possible`, the decision per
    group that ``touch``-es the region, and its copy to the group's ``g`` rows (remainder rows:
    the last group's) within ``region`` into ``out`` (rows, cols) uint8. Returns False (the
    reference's None; ``out`` not written) when the region is empty or no hue lies above a
    cut. With ``drop``, ``out`` receives ``region`` without the green pixels instead
    (`stages.drop_green` of the result). ``s``: the histograms count every ``s``-th group and
    column, each ``s * s`` times (`stages.green_sample_step`); the decision is every pixel's."""
    h2, w2 = on.shape
    hists = np.zeros((nb + 1, 256), np.int64)
    if s == 1:
        for y in range(h2):
            hr, orow, hb = hsv[y], on[y], hists[band_of_row[y]]
            for x in range(w2):
                if orow[x] != 0:
                    hb[(np.int64(hr[x, 0]) + rot) & 255] += 1
    else:
        # every s-th group and column, each standing for s^2 (`stages.green_sample_step`)
        w = np.int64(s * s)
        for y in range(0, h2, s):
            hr, orow, hb = hsv[y], on[y], hists[band_of_row[y]]
            for x in range(0, w2, s):
                if orow[x] != 0:
                    hb[(np.int64(hr[x, 0]) + rot) & 255] += w
    total = hists[nb]
    for b in range(nb):
        for i in range(256):
            total[i] += hists[b, i]
    n_all = 0
    for i in range(256):
        n_all += total[i]
    if n_all == 0:
        return False
    min_px = max(50, n_all // 100)
    rows = np.empty((nb + 1, 256), np.int64)
    rows[0] = steps
    for b in range(nb):
        nbp = 0
        for i in range(256):
            nbp += hists[b, i]
        rows[b + 1] = hists[b] if nbp >= min_px else total
    q = np.empty((nb + 1, qs.size), np.int64)
    hist_quantiles(rows, qs, q)
    sigma = 0.0
    ns = 0
    for i in range(256):
        ns += steps[i]
    if ns > 0:
        sigma = 1.4826 / np.sqrt(2.0) * np.float64(q[0, 0]) / np.sqrt(np.float64(k))
    shift_min = noise * sigma * c60 * 255.0
    med = np.empty(nb, np.int64)
    step = np.empty(nb, np.float64)
    possible = False
    for b in range(nb):
        med[b] = q[b + 1, 0]
        sp = spread * np.float64(med[b] - q[b + 1, 1])
        step[b] = sp if sp > margin_codes else margin_codes
        first = med[b] + np.int64(np.floor(step[b])) + 1
        for i in range(first, 256):
            if hists[b, i] != 0:
                possible = True
                break
    if not possible:
        return False
    rows, cols = region.shape
    up = (k - g) // 2
    c8 = np.uint8(clipped)
    dec = np.empty(w2, np.uint8)
    # with ``drop`` the decision's bitwise_not (0 <-> 255) is copied
    inv = np.uint8(255) if drop else np.uint8(0)
    for y in range(h2):
        b = band_of_row[y]
        m = med[b]
        # dh > step[b] for an integer dh: dh >= floor(step[b]) + 1, i.e. the rotated code
        # at least ``first`` (a vector loop marks the candidates, the rest only for them)
        first = np.int32(m + np.int64(np.floor(step[b])) + 1)
        hr, tr = hsv[y].ravel(), touch[y]
        r32 = np.int32(rot)
        anyc = np.uint8(0)
        for x in range(w2):
            code = (np.int32(hr[3 * x]) + r32) & np.int32(255)
            dec[x] = np.uint8(255) * np.uint8((code >= first) & (tr[x] != 0))
            anyc |= dec[x]
        # (candidates are rare: most rows have none)
        for x in range(w2 if anyc else 0):
            if dec[x] == 0:
                continue
            dh = ((np.int64(hr[3 * x]) + rot) & 255) - m
            if dh * np.int64(hr[3 * x + 1]) * np.int64(hr[3 * x + 2]) <= shift_min:
                dec[x] = 0
                continue
            # sure: no channel of the k rows averaged is clipped (tested here, for the few
            # pixels that get this far)
            for j in range(g * y - up, g * y - up + k):
                px = flat[min(max(j, 0), rows - 1)]
                if px[3 * x] >= c8 or px[3 * x + 1] >= c8 or px[3 * x + 2] >= c8:
                    dec[x] = 0
                    break
        last = rows if y == h2 - 1 else g * y + g
        for r in range(g * y, last):
            rr, o = region[r], out[r]
            for x in range(cols):
                o[x] = (dec[x] ^ inv) & rr[x]
    return True


@njit(cache=True, nogil=True)
def _vext5(src, dst, take_max):
    # dst[y] = max (``take_max``) or min of src rows y - 2 .. y + 2, rows clamped (the
    # replicated border); the interior rows as one flat loop over five shifted views
    rows, cols = src.shape
    sf, df = src.ravel(), dst.ravel()
    for y in range(rows):
        if 2 <= y < rows - 2:
            continue
        o = dst[y]
        a, b, c = src[max(y - 2, 0)], src[max(y - 1, 0)], src[y]
        d, e = src[min(y + 1, rows - 1)], src[min(y + 2, rows - 1)]
        for x in range(cols):
            o[x] = _pick(_pick(a[x], b[x], take_max), _pick(c[x], _pick(d[x], e[x], take_max), take_max), take_max)
    if rows > 4:
        n = (rows - 4) * cols
        a, b, c = sf[:n], sf[cols : cols + n], sf[2 * cols : 2 * cols + n]
        d, e, o = sf[3 * cols : 3 * cols + n], sf[4 * cols : 4 * cols + n], df[2 * cols : 2 * cols + n]
        for x in range(n):
            o[x] = _pick(_pick(a[x], b[x], take_max), _pick(c[x], _pick(d[x], e[x], take_max), take_max), take_max)


@njit(cache=True, nogil=True)
def _hext(src, dst, r, take_max):
    # dst[y, x] = max / min of src[y, x - r .. x + r] (r 1 or 2, columns clamped); one flat
    # loop over the whole image, then the r first and last columns of each row (which the
    # flat loop mixes with the neighbouring rows) rewritten; cols > 2 r
    rows, cols = src.shape
    sf, df = src.ravel(), dst.ravel()
    m = rows * cols - 2 * r
    if r == 1:
        a, b, c, o = sf[:m], sf[1 : m + 1], sf[2 : m + 2], df[1 : m + 1]
        for x in range(m):
            o[x] = _pick(a[x], _pick(b[x], c[x], take_max), take_max)
    else:
        a, b, c, d, e = sf[:m], sf[1 : m + 1], sf[2 : m + 2], sf[3 : m + 3], sf[4 : m + 4]
        o = df[2 : m + 2]
        for x in range(m):
            o[x] = _pick(_pick(a[x], b[x], take_max), _pick(c[x], _pick(d[x], e[x], take_max), take_max), take_max)
    z = cols - 1
    for y in range(rows):
        s, o = src[y], dst[y]
        o[0] = _pick(s[0], s[1], take_max)
        o[z] = _pick(s[z], s[z - 1], take_max)
        if r == 2:
            o[0] = _pick(o[0], s[2], take_max)
            o[1] = _pick(o[0], s[3], take_max)
            o[z] = _pick(o[z], s[z - 2], take_max)
            o[z - 1] = _pick(o[z], s[z - 3], take_max)


@njit(cache=True, nogil=True)
def rect_close(src, rw, rh, out):
    """OpenCV's ``morphologyEx(src, MORPH_CLOSE, rect (2 rw + 1) x (2 rh + 1),
    borderType=BORDER_REPLICATE)`` of a uint8 image for ``rw``, ``rh`` in {1, 2} (3x3, 3x5,
    5x3, 5x5; the kernels `stand_region`'s final closing has at 320 working pixels from 640 /
    1280 input pixels): the dilation (max of the window, rows and columns clamped) and then
    the erosion (min), each as a vertical and a horizontal pass of flat vector loops over
    the image (exact: max and min; 1.7x faster than OpenCV's morphology at 320x240). Needs
    cols > 2 ``rw``."""
    rows, cols = src.shape
    t = np.empty((rows, cols), np.uint8)
    # (the max and min passes called with constant choices: LLVM then drops the other one)
    if rh == 1:
        _vext3(src, t, True)
    else:
        _vext5(src, t, True)
    _hext(t, out, rw, True)
    if rh == 1:
        _vext3(out, t, False)
    else:
        _vext5(out, t, False)
    _hext(t, out, rw, False)
