"""Eq. (1) and least-squares blocks of a triangulation of grid points, triangle by triangle.

The Python-called kernels of the one rasteriser; its primitives and its ownership rule (each
valid grid point of a triangulated region counted once, whatever the triangles' order) are in
``surfopt/engine/_span.pxd``. Boolean arrays (``valid``, ``hull``) may be numpy bool or uint8.
"""

import numpy as np

from libc.stdint cimport int64_t, uint8_t

from surfopt.engine._span cimport (Corners, Moments, Spans, TriSum, add_moments, no_moments,
                                   store_block,
                                   plane_i, span_next, span_start, tri_setup, tri_sum)

#: Zero least-squares moments ``(g00, g01, g02, g11, g12, g22, b0, b1, b2)``.
NO_MOMENTS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def as_u8(a):
    """A C-contiguous uint8 view of a bool (or uint8) array, for the kernels' ``uint8_t``
    memoryviews (numpy bool does not export a uint8 buffer)."""
    return np.ascontiguousarray(a).view(np.uint8)


cdef (double, double, int64_t) _rasterize(
        const double[:, ::1] z, const uint8_t[:, ::1] valid, const int64_t[::1] vr,
        const int64_t[::1] vc, const double[::1] vz, const int64_t[:, ::1] tris,
        const uint8_t[:, ::1] hull, double[::1] per_tri, double* resid) noexcept nogil:
    cdef double total = 0.0
    cdef double max_abs = 0.0
    cdef int64_t owned = 0
    cdef Py_ssize_t t
    cdef int64_t a, b, c
    cdef Corners k
    cdef TriSum s
    for t in range(tris.shape[0]):
        a = tris[t, 0]
        b = tris[t, 1]
        c = tris[t, 2]
        k = tri_setup(vr, vc, a, b, c, hull[t, 0], hull[t, 1], hull[t, 2])
        per_tri[t] = 0.0
        if (k.x1 - k.x0) * (k.y2 - k.y0) - (k.x2 - k.x0) * (k.y1 - k.y0) <= 0:
            continue
        s = tri_sum(z, valid, k.x0, k.y0, vz[a], k.x1, k.y1, vz[b], k.x2, k.y2, vz[c], k.i0, k.i1,
                    k.i2, resid, True)
        per_tri[t] = s.sse
        total += s.sse
        owned += s.npts
        if s.worst > max_abs:
            max_abs = s.worst
    return total, max_abs, owned


def rasterize(z, valid, vr, vc, vz, tris, hull, double[::1] per_tri, double[:, ::1] resid):
    """Eq. (1) of a triangulation of grid points, triangle by triangle (the one rule).

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vr, vc : ndarray of shape (n,), int64
        Vertex rows and columns.
    vz : ndarray of shape (n,), float64
        Vertex heights.
    tris : ndarray of shape (m, 3), int64
        Counter-clockwise in (col, row); zero-area triangles own nothing.
    hull : ndarray of shape (m, 3), bool
        ``hull[t, k]``: edge k (corner k -> k + 1) of t has no triangle beyond.
    per_tri : ndarray of shape (m,), float64
        Output: each triangle's SSE (vertex points excluded).
    resid : ndarray of shape (H, W) or (0, 0), float64
        Output: signed residual at every owned valid point (skipped when empty).

    Returns
    -------
    total : float
        The sum of ``per_tri``, in triangle order (as :func:`surfopt.engine.sse_all` sums it).
    max_abs : float
        Largest abs residual over the owned valid points (0 if none).
    owned : int
        Valid points owned by the triangles.
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef const int64_t[:, ::1] tv = np.ascontiguousarray(tris)
    cdef const uint8_t[:, ::1] hv = as_u8(hull)
    cdef double* rp = NULL
    if resid.shape[0] > 0:
        if resid.shape[0] != zv.shape[0] or resid.shape[1] != zv.shape[1]:
            raise ValueError("resid must be (H, W) or (0, 0)")
        rp = &resid[0, 0]
    if per_tri.shape[0] < tv.shape[0] or hv.shape[0] < tv.shape[0]:
        raise ValueError("per_tri and hull need a row per triangle")
    cdef double total, max_abs
    cdef int64_t owned
    with nogil:
        total, max_abs, owned = _rasterize(zv, vv, vrv, vcv, vzv, tv, hv, per_tri, rp)
    return total, max_abs, owned


cdef void _owner_counts(const int64_t[::1] vr, const int64_t[::1] vc, const int64_t[:, ::1] tris,
                        const uint8_t[:, ::1] hull, int64_t[:, ::1] counts) noexcept nogil:
    cdef int64_t H = counts.shape[0]
    cdef int64_t W = counts.shape[1]
    cdef Py_ssize_t t
    cdef int64_t y, x, lo, hi
    cdef Corners k
    cdef Spans w
    for t in range(tris.shape[0]):
        k = tri_setup(vr, vc, tris[t, 0], tris[t, 1], tris[t, 2], hull[t, 0], hull[t, 1],
                      hull[t, 2])
        if (k.x1 - k.x0) * (k.y2 - k.y0) - (k.x2 - k.x0) * (k.y1 - k.y0) <= 0:
            continue
        w = span_start(k.x0, k.y0, k.x1, k.y1, k.x2, k.y2, k.i0, k.i1, k.i2, H, W)
        for y in range(w.ylo, w.yhi + 1):
            lo, hi = span_next(k.x0, k.y0, k.x1, k.y1, k.x2, k.y2, y, &w)
            for x in range(lo, hi + 1):
                counts[y, x] += 1


def owner_counts(vr, vc, tris, hull, int64_t[:, ::1] counts):
    """``counts[y, x] += 1`` at every grid point (valid or not) each triangle owns.

    For tests and checks: over a planar triangulation every non-vertex grid point of the
    region gets exactly 1. Arguments as :func:`rasterize`; ``counts`` (H, W) int64.
    """
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const int64_t[:, ::1] tv = np.ascontiguousarray(tris)
    cdef const uint8_t[:, ::1] hv = as_u8(hull)
    if hv.shape[0] < tv.shape[0]:
        raise ValueError("hull needs a row per triangle")
    with nogil:
        _owner_counts(vrv, vcv, tv, hv, counts)


cdef void _tri_blocks(const double[:, ::1] z, const uint8_t[:, ::1] valid, const int64_t[::1] vr,
                      const int64_t[::1] vc, const int64_t[:, ::1] tris,
                      const uint8_t[:, ::1] hull, double[:, :, ::1] G,
                      double[:, ::1] bvec) noexcept nogil:
    cdef int64_t H = z.shape[0]
    cdef int64_t W = z.shape[1]
    cdef Py_ssize_t t
    cdef int i, j
    cdef int64_t y, x, lo, hi
    cdef double g1x, g1y, g2x, g2y, w1, w2
    cdef Corners k
    cdef Spans w
    cdef Moments mom
    for t in range(tris.shape[0]):
        for i in range(3):
            bvec[t, i] = 0.0
            for j in range(3):
                G[t, i, j] = 0.0
        k = tri_setup(vr, vc, tris[t, 0], tris[t, 1], tris[t, 2], hull[t, 0], hull[t, 1],
                      hull[t, 2])
        if (k.x1 - k.x0) * (k.y2 - k.y0) - (k.x2 - k.x0) * (k.y1 - k.y0) <= 0:
            continue
        # The weights of corners b and c are the planes through (0, 1, 0) and (0, 0, 1).
        g1x, g1y = plane_i(k.x0, k.y0, 0.0, k.x1, k.y1, 1.0, k.x2, k.y2, 0.0)
        g2x, g2y = plane_i(k.x0, k.y0, 0.0, k.x1, k.y1, 0.0, k.x2, k.y2, 1.0)
        mom = no_moments()
        w = span_start(k.x0, k.y0, k.x1, k.y1, k.x2, k.y2, k.i0, k.i1, k.i2, H, W)
        for y in range(w.ylo, w.yhi + 1):
            lo, hi = span_next(k.x0, k.y0, k.x1, k.y1, k.x2, k.y2, y, &w)
            for x in range(lo, hi + 1):
                if not valid[y, x]:
                    continue
                w1 = g1x * <double>(x - k.x0) + g1y * <double>(y - k.y0)
                w2 = g2x * <double>(x - k.x0) + g2y * <double>(y - k.y0)
                mom = add_moments(mom, 1.0 - w1 - w2, w1, w2, z[y, x])
        store_block(mom, G, bvec, t)


def tri_blocks(z, valid, vr, vc, tris, hull, double[:, :, ::1] G, double[:, ::1] bvec):
    """Per-triangle blocks of the least-squares normal equations (the one rule).

    For each owned valid point p with barycentric weights ``w`` (corners a, b, c) this adds
    ``w w^T`` to ``G[t]`` and ``z_p w`` to ``bvec[t]``; the global system is the scatter of the
    blocks plus one unit row per vertex on a valid cell (its own point).

    Parameters
    ----------
    z, valid, vr, vc, tris, hull
        As :func:`rasterize`.
    G : ndarray of shape (m, 3, 3), float64
        Output (overwritten).
    bvec : ndarray of shape (m, 3), float64
        Output (overwritten).
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const int64_t[:, ::1] tv = np.ascontiguousarray(tris)
    cdef const uint8_t[:, ::1] hv = as_u8(hull)
    if G.shape[0] < tv.shape[0] or bvec.shape[0] < tv.shape[0] or hv.shape[0] < tv.shape[0]:
        raise ValueError("G, bvec and hull need a row per triangle")
    with nogil:
        _tri_blocks(zv, vv, vrv, vcv, tv, hv, G, bvec)
