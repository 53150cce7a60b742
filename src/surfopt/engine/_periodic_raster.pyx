"""Eq. (1) over a cylinder: every valid grid point once, whichever side of the seam it is on.

Boolean arrays (``valid``, ``hull``) may be numpy bool or uint8.
"""

import numpy as np

from libc.math cimport fabs
from libc.stdint cimport int64_t, uint8_t

from surfopt.engine._span cimport Spans, owns_edge_i, plane_i, span_next, span_start

from surfopt.engine._raster import as_u8


cdef (double, double) _periodic_rasterize(
        const double[:, ::1] z, const uint8_t[:, ::1] valid, const int64_t[::1] vr,
        const int64_t[::1] vc, const double[::1] vz, const int64_t[:, ::1] tris,
        const uint8_t[:, ::1] hull, double* resid, uint8_t[:, ::1] covered,
        double[::1] out) noexcept nogil:
    # cdivision is off: the unwrap's % of negative differences keeps Python's sign.
    cdef int64_t H = z.shape[0]
    cdef int64_t W = z.shape[1]
    cdef int64_t half = W // 2
    cdef double max_abs = 0.0
    cdef double vertex_sse = 0.0
    cdef double e, s, z0, z1, z2, gx, gy
    cdef Py_ssize_t v, t
    cdef int64_t r, c, a, b, x0, x1, x2, y0, y1, y2, area2, y, x, lo, hi, col
    cdef bint h0, h1, h2, i0, i1, i2
    cdef Spans w
    for v in range(vr.shape[0]):
        r = vr[v]
        c = vc[v]
        if covered[r, c]:
            continue
        covered[r, c] = 1
        if valid[r, c]:
            e = z[r, c] - vz[v]
            vertex_sse += e * e
            if fabs(e) > max_abs:
                max_abs = fabs(e)
            if resid != NULL:
                resid[r * W + c] = e
    for t in range(tris.shape[0]):
        a = tris[t, 0]
        b = tris[t, 1]
        c = tris[t, 2]
        # Shifted by +W so every unwrapped column is >= 0 for the span walk (bounded by 3W).
        x0 = vc[a] + W
        x1 = x0 + (vc[b] - vc[a] + half) % W - half
        x2 = x0 + (vc[c] - vc[a] + half) % W - half
        y0 = vr[a]
        y1 = vr[b]
        y2 = vr[c]
        z0 = vz[a]
        z1 = vz[b]
        z2 = vz[c]
        h0 = hull[t, 0]
        h1 = hull[t, 1]
        h2 = hull[t, 2]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        out[t] = 0.0
        if area2 == 0:
            continue
        if area2 < 0:  # counter-clockwise: a, c, b (edges a->c, c->b, b->a)
            x1, y1, z1, x2, y2, z2 = x2, y2, z2, x1, y1, z1
            h0, h2 = h2, h0
        i0 = owns_edge_i(h0, x1 - x0, y1 - y0)
        i1 = owns_edge_i(h1, x2 - x1, y2 - y1)
        i2 = owns_edge_i(h2, x0 - x2, y0 - y2)
        gx, gy = plane_i(x0, y0, z0, x1, y1, z1, x2, y2, z2)
        s = 0.0
        w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, 3 * W)
        for y in range(w.ylo, w.yhi + 1):
            lo, hi = span_next(x0, y0, x1, y1, x2, y2, y, &w)
            if lo > hi:
                continue
            col = lo % W  # x mod W, stepped with x
            for x in range(lo, hi + 1):
                if not covered[y, col]:
                    covered[y, col] = 1
                    if valid[y, col]:
                        e = z[y, col] - (z0 + gx * <double>(x - x0) + gy * <double>(y - y0))
                        s += e * e
                        if fabs(e) > max_abs:
                            max_abs = fabs(e)
                        if resid != NULL:
                            resid[y * W + col] = e
                col += 1
                if col == W:
                    col = 0
        out[t] = s
    return vertex_sse, max_abs


def periodic_rasterize(z, valid, vr, vc, vz, tris, hull, double[:, ::1] resid,
                       uint8_t[:, ::1] covered):
    """Per-triangle squared errors of a periodic mesh (columns modulo W).

    Each triangle is walked in its minimal unwrap (vertex columns shifted by multiples of W to
    within W/2 of its first vertex's); grid point (row, x) stands for column ``x mod W``. The
    points are owned by the rasteriser's rule (``surfopt/engine/_span.pxd``; the same integer
    row spans: the rule is invariant under a shift by W, so the two triangles of a seam edge
    split its points as any other pair): a vertex's own point belongs to the vertex (its error
    ``z - vz`` is added once, into ``vertex_sse``), every other point of a tiling to one
    triangle. ``covered`` also guards against triangles that overlap (given by a caller): a
    point already taken is not counted again.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vr, vc : ndarray of shape (n,), int64
        Vertex rows and real columns in [0, W).
    vz : ndarray of shape (n,), float64
    tris : ndarray of shape (m, 3), int64
    hull : ndarray of shape (m, 3), bool
        ``hull[t, k]``: edge k (corner k -> k + 1) of t has no triangle beyond.
    resid : ndarray of shape (H, W) or (0, 0), float64
        Output: signed ``z - interpolation`` at owned valid points ((0, 0): skipped).
    covered : ndarray of shape (H, W), uint8
        In/out: 1 at owned points and vertex points; must start at 0.

    Returns
    -------
    tri_sse : ndarray of shape (m,), float64
    vertex_sse : float
        Squared errors at the vertices' own valid points.
    max_abs : float
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef const int64_t[:, ::1] tv = np.ascontiguousarray(tris)
    cdef const uint8_t[:, ::1] hv = as_u8(hull)
    cdef Py_ssize_t H = zv.shape[0]
    cdef Py_ssize_t W = zv.shape[1]
    if covered.shape[0] != H or covered.shape[1] != W or hv.shape[0] < tv.shape[0]:
        raise ValueError("covered must be (H, W) and hull need a row per triangle")
    # A resid of another shape is skipped, as before.
    cdef double* rp = &resid[0, 0] if resid.shape[0] == H and resid.shape[1] == W else NULL
    out = np.zeros(tv.shape[0], dtype=np.float64)
    cdef double[::1] ov = out
    cdef double vertex_sse, max_abs
    with nogil:
        vertex_sse, max_abs = _periodic_rasterize(zv, vv, vrv, vcv, vzv, tv, hv, rp, covered, ov)
    return out, vertex_sse, max_abs
