"""Kernels on meshes that are not the engine's: any-mesh rasterising and export filtering.

:func:`rasterize_mesh` rasterises a mesh whose vertices may lie anywhere (decimators, other
tools' meshes) for the any-mesh scorer (:mod:`surfopt.evaluation.meshscore`): vertices off the
grid need each candidate point tested against float edge functions instead of exact integer
spans; its ownership is the rasteriser's rule (``surfopt/engine/_span.pxd``) in symbolic form
(the ``(eps, eps**2)`` nudge, ``owns_edge_f``, over the rows' candidate windows of
``row_window_f``, as the model search's kernels), plus a *closed* cover within a tolerance for
border points (an arbitrary mesh may leave gaps or fold), and the plane is ``plane_f``. The
edge functions stay precomputed per triangle here (a tolerance test needs their length too).

:func:`triangle_counts` and :func:`edges_jump` decide which triangles of a grid mesh to export
(see :mod:`surfopt.mesh`); their slow, obvious twins live in ``tests/test_range.py``.
Triangles are walked by the one rasteriser. Boolean arrays may be numpy bool or uint8.
"""

cimport cython
import numpy as np

from libc.math cimport NAN, ceil, fabs, floor, sqrt
from libc.stdint cimport int32_t, int64_t, uint8_t

from surfopt.engine._span cimport (Spans, max_f, min_f, owns_edge_f, plane_f, row_window_f,
                                   span_next, span_start)

from surfopt.engine._raster import as_u8


cdef int64_t _rasterize_mesh(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                             const double[::1] vx, const double[::1] vy, const double[::1] vz,
                             const int64_t[:, ::1] tris, double tol, double[:, ::1] height,
                             int32_t[:, ::1] count, uint8_t[:, ::1] closed) noexcept nogil:
    cdef int64_t H = z.shape[0]
    cdef int64_t W = z.shape[1]
    cdef int64_t n_degenerate = 0
    cdef int64_t ia[3]
    cdef double ex[3]  # canonical start vertex of each edge
    cdef double ey[3]
    cdef double edx[3]  # canonical direction
    cdef double edy[3]
    cdef double sgn[3]  # +1 when the oriented edge runs the canonical way
    cdef bint tie[3]  # a nudged point on this edge falls inside
    cdef double elen[3]
    cdef double lim[3]  # -tol * elen: below it a point is off the closed cover
    cdef Py_ssize_t t
    cdef int e
    cdef int64_t i0, i1, i2, a, b, p, q, y, x, lo, hi, ylo, yhi
    cdef int32_t c
    cdef double x0, y0, x1, y1, x2, y2, z0, z1, z2, area2, gx, gy, s, ymin, ymax, fy, fx, h
    cdef double E, ry0, ry1, ry2
    cdef double cx0, cx1, cx2
    cdef bint own
    cdef const double* zr
    cdef const uint8_t* vr
    cdef double* hr
    cdef int32_t* cr
    cdef uint8_t* clr
    for t in range(tris.shape[0]):
        i0 = tris[t, 0]
        i1 = tris[t, 1]
        i2 = tris[t, 2]
        x0 = vx[i0]; y0 = vy[i0]; x1 = vx[i1]; y1 = vy[i1]; x2 = vx[i2]; y2 = vy[i2]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if not (area2 != 0.0) or i0 == i1 or i1 == i2 or i0 == i2:
            n_degenerate += 1
            continue
        z0 = vz[i0]; z1 = vz[i1]; z2 = vz[i2]
        if area2 < 0:  # orient counter-clockwise in (x, y)
            i1, i2 = i2, i1
            x1, y1, x2, y2 = x2, y2, x1, y1
            z1, z2 = z2, z1
            area2 = -area2
        gx, gy = plane_f(x0, y0, z0, x1, y1, z1, x2, y2, z2)
        ia[0] = i0
        ia[1] = i1
        ia[2] = i2
        for e in range(3):
            a = ia[e]
            b = ia[0 if e == 2 else e + 1]
            if a < b:
                p = a; q = b; s = 1.0
            else:
                p = b; q = a; s = -1.0
            ex[e] = vx[p]
            ey[e] = vy[p]
            edx[e] = vx[q] - vx[p]
            edy[e] = vy[q] - vy[p]
            sgn[e] = s
            tie[e] = owns_edge_f(False, s * edx[e], s * edy[e])
            elen[e] = sqrt(edx[e] * edx[e] + edy[e] * edy[e])
            lim[e] = (-tol) * elen[e]
        ymin = min_f(y0, min_f(y1, y2))
        ymax = max_f(y0, max_f(y1, y2))
        ylo = max(<int64_t>floor(ymin), 0)
        yhi = min(<int64_t>ceil(ymax), H - 1)
        for y in range(ylo, yhi + 1):
            fy = <double>y
            lo, hi = row_window_f(x0, y0, x1, y1, x2, y2, fy, W)
            if lo > hi:
                continue
            # Row pointers: the pixel loop is memory-bound.
            zr = &z[y, 0]
            vr = &valid[y, 0]
            hr = &height[y, 0]
            cr = &count[y, 0]
            clr = &closed[y, 0]
            # Row constants (the same products the per-point expressions would compute).
            ry0 = edx[0] * (fy - ey[0])
            ry1 = edx[1] * (fy - ey[1])
            ry2 = edx[2] * (fy - ey[2])
            # A corner's column on its own row, NaN on the others (which no fx equals).
            cx0 = x0 if fy == y0 else NAN
            cx1 = x1 if fy == y1 else NAN
            cx2 = x2 if fy == y2 else NAN
            for x in range(lo, hi + 1):
                fx = <double>x
                # Per edge: owned when E > 0 or (E == 0 and tied in); off the closed cover
                # (skipped) when E < -tol * elen. Unrolled, with the loop's early exits.
                own = True
                E = sgn[0] * (ry0 - edy[0] * (fx - ex[0]))
                if not E > 0:
                    if E == 0:
                        if not tie[0]:
                            own = False
                    else:
                        own = False
                        if E < lim[0]:
                            continue
                E = sgn[1] * (ry1 - edy[1] * (fx - ex[1]))
                if not E > 0:
                    if E == 0:
                        if not tie[1]:
                            own = False
                    else:
                        own = False
                        if E < lim[1]:
                            continue
                E = sgn[2] * (ry2 - edy[2] * (fx - ex[2]))
                if not E > 0:
                    if E == 0:
                        if not tie[2]:
                            own = False
                    else:
                        own = False
                        if E < lim[2]:
                            continue
                if fx == cx0:
                    h = z0
                elif fx == cx1:
                    h = z1
                elif fx == cx2:
                    h = z2
                else:
                    h = (z0 + gy * (fy - y0)) + gx * (fx - x0)
                if own:
                    c = cr[x]
                    cr[x] = c + 1
                    # The first owner outranks a border-only cover; later owners (overlap)
                    # replace it only when they err more.
                    if c == 0 or (vr[x] and fabs(zr[x] - h) > fabs(zr[x] - hr[x])):
                        hr[x] = h
                    clr[x] = 1
                elif clr[x] == 0:
                    hr[x] = h
                    clr[x] = 1
    return n_degenerate


def rasterize_mesh(z, valid, vx, vy, vz, tris, double tol, double[:, ::1] height,
                   int32_t[:, ::1] count, closed):
    """Mesh heights over the grid for a triangle mesh with arbitrary (float) vertices.

    Each grid point is tested against every triangle whose rows it lies in. A point is *owned*
    by a triangle when the point nudged by an infinitesimal ``(eps, eps**2)`` lies inside it
    (the symbolic form of the top-left fill rule): in a mesh that tiles the plane without
    overlap every point of its interior is owned exactly once, shared edges and vertices
    included, so ``count > 1`` means overlapping (folded) triangles. Each edge function is
    computed from the edge's endpoints in a fixed order (lower vertex index first), so the two
    triangles sharing an edge see bit-identical values of opposite sign and never both claim,
    or both miss, a point on it. Points on the mesh border (owned by no triangle, since the
    nudge leaves the mesh) are still *closed*-covered: within ``tol`` grid units of a triangle.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
        Grid heights (NaN where invalid).
    valid : ndarray of shape (H, W), bool
    vx, vy, vz : ndarray of shape (k,), float64
        Vertex columns, rows (grid units) and heights.
    tris : ndarray of shape (m, 3), int64
        Vertex indices; either orientation.
    tol : float
        Distance (grid units) within which a point still counts as on a triangle's border.
    height : ndarray of shape (H, W), float64
        Output (initialise to NaN): the mesh height at every covered point. Where several
        triangles own a valid point, the one farthest from ``z`` wins (pessimistic); a point
        owned by none but on a border gets the first bordering triangle's height.
    count : ndarray of shape (H, W), int32
        In/out (start at 0): how many triangles own each point.
    closed : ndarray of shape (H, W), uint8 (or bool)
        In/out (start at 0): 1 where a triangle, border included, covers the point.

    Returns
    -------
    n_degenerate : int
        Triangles of zero (x, y) area, which cover nothing.
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const double[::1] vxv = np.ascontiguousarray(vx)
    cdef const double[::1] vyv = np.ascontiguousarray(vy)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef const int64_t[:, ::1] tv = np.ascontiguousarray(tris)
    cdef uint8_t[:, ::1] cv = closed.view(np.uint8)
    cdef int64_t H = zv.shape[0]
    cdef int64_t W = zv.shape[1]
    if (vv.shape[0] != H or vv.shape[1] != W or height.shape[0] != H or height.shape[1] != W
            or count.shape[0] != H or count.shape[1] != W or cv.shape[0] != H
            or cv.shape[1] != W):
        raise ValueError("valid, height, count and closed must be (H, W) like z")
    cdef int64_t n
    with nogil:
        n = _rasterize_mesh(zv, vv, vxv, vyv, vzv, tv, tol, height, count, cv)
    return n


cdef inline int64_t _gcd(int64_t a, int64_t b) noexcept nogil:
    # np.gcd of non-negative ints (0 when both are 0).
    cdef int64_t r
    while b != 0:
        r = a % b
        a = b
        b = r
    return a


cdef (int64_t, int64_t) _segment_counts(const uint8_t[:, ::1] mask, int64_t x0, int64_t y0,
                                        int64_t x1, int64_t y1, int64_t x2,
                                        int64_t y2) noexcept nogil:
    # Grid points (in the grid, and in mask) on the segment spanned by three collinear points.
    cdef int64_t H = mask.shape[0]
    cdef int64_t W = mask.shape[1]
    cdef int64_t ax = x0, ay = y0, bx = x0, by = y0
    cdef int64_t x, y, dx, dy, g, steps, sx, sy, i
    cdef int k
    cdef int64_t n_in = 0, n_mask = 0
    for k in range(1, 3):
        if k == 1:
            x = x1; y = y1
        else:
            x = x2; y = y2
        if x < ax or (x == ax and y < ay):
            ax = x; ay = y
        if x > bx or (x == bx and y > by):
            bx = x; by = y
    dx = bx - ax
    dy = by - ay
    g = _gcd(dx if dx >= 0 else -dx, dy if dy >= 0 else -dy)
    steps = g if g > 0 else 0
    sx = dx // g if g > 0 else 0
    sy = dy // g if g > 0 else 0
    for i in range(steps + 1):
        x = ax + i * sx
        y = ay + i * sy
        if 0 <= y < H and 0 <= x < W:
            n_in += 1
            if mask[y, x]:
                n_mask += 1
    return n_in, n_mask


cdef void _triangle_counts(const uint8_t[:, ::1] mask, const int64_t[::1] rows,
                           const int64_t[::1] cols, const int64_t[:, ::1] tris,
                           int64_t[:, ::1] out) noexcept nogil:
    cdef int64_t H = mask.shape[0]
    cdef int64_t W = mask.shape[1]
    cdef Py_ssize_t t
    cdef int k
    cdef int64_t a, b, c, area, x0, y0, x1, y1, x2, y2, n_in, n_mask, y, x, lo, hi
    cdef Spans w
    for t in range(tris.shape[0]):
        a = tris[t, 0]
        b = tris[t, 1]
        c = tris[t, 2]
        area = ((cols[b] - cols[a]) * (rows[c] - rows[a])
                - (cols[c] - cols[a]) * (rows[b] - rows[a]))
        if area < 0:
            b, c = c, b
        x0 = cols[a]; y0 = rows[a]; x1 = cols[b]; y1 = rows[b]; x2 = cols[c]; y2 = rows[c]
        if area == 0:  # degenerate: the closed triangle is the segment between its extremes
            n_in, n_mask = _segment_counts(mask, x0, y0, x1, y1, x2, y2)
            out[t, 0] = n_in
            out[t, 1] = n_mask
            continue
        n_in = 0
        n_mask = 0
        # The closed triangle: what the rasteriser gives a triangle that owns all its edges,
        # plus its corners.
        w = span_start(x0, y0, x1, y1, x2, y2, True, True, True, H, W)
        for y in range(w.ylo, w.yhi + 1):
            lo, hi = span_next(x0, y0, x1, y1, x2, y2, y, &w)
            for x in range(max(lo, 0), min(hi, W - 1) + 1):  # corners may be off the grid
                n_in += 1
                if mask[y, x]:
                    n_mask += 1
        for k in range(3):
            if k == 0:
                y = y0; x = x0
            elif k == 1:
                y = y1; x = x1
            else:
                y = y2; x = x2
            if 0 <= y < H and 0 <= x < W:
                n_in += 1
                if mask[y, x]:
                    n_mask += 1
        out[t, 0] = n_in
        out[t, 1] = n_mask


def triangle_counts(mask, rows, cols, tris):
    """For each triangle: how many grid points it covers, and how many of them are in ``mask``.

    Parameters
    ----------
    mask : ndarray of shape (H, W), bool
    rows, cols : ndarray of shape (n,), int64
        Vertex grid coordinates.
    tris : ndarray of shape (m, 3), int64
        Either winding; points on edges and vertices count as covered (exact integer tests).

    Returns
    -------
    ndarray of shape (m, 2), int64
        ``[covered, covered and in mask]``.
    """
    cdef const uint8_t[:, ::1] mv = as_u8(mask)
    cdef const int64_t[::1] rv = np.ascontiguousarray(rows)
    cdef const int64_t[::1] cv = np.ascontiguousarray(cols)
    cdef const int64_t[:, ::1] tv = np.ascontiguousarray(tris)
    out = np.zeros((tv.shape[0], 2), dtype=np.int64)
    cdef int64_t[:, ::1] ov = out
    with nogil:
        _triangle_counts(mv, rv, cv, tv, ov)
    return out


@cython.cdivision(True)  # divides only by steps > 0; no % or //
cdef void _edges_jump(const double[:, ::1] z, const uint8_t[:, ::1] valid, const int64_t[::1] r0,
                      const int64_t[::1] c0, const int64_t[::1] r1, const int64_t[::1] c1,
                      double tau, uint8_t[::1] out) noexcept nogil:
    cdef Py_ssize_t k
    cdef int64_t dr, dc, steps, s, last, y, x
    cdef double za, zb, step_len, last_z, zz, lo
    for k in range(r0.shape[0]):
        dr = r1[k] - r0[k]
        dc = c1[k] - c0[k]
        steps = max(dr if dr >= 0 else -dr, dc if dc >= 0 else -dc)
        if steps == 0:
            continue
        za = z[r0[k], c0[k]]
        zb = z[r1[k], c1[k]]
        if not fabs(za - zb) > tau * min_f(fabs(za), fabs(zb)):
            continue
        step_len = sqrt(<double>(dr * dr + dc * dc)) / <double>steps
        last = -1
        last_z = 0.0
        for s in range(steps + 1):
            y = <int64_t>floor(<double>r0[k] + <double>(dr * s) / <double>steps + 0.5)
            x = <int64_t>floor(<double>c0[k] + <double>(dc * s) / <double>steps + 0.5)
            if not valid[y, x]:
                continue
            zz = z[y, x]
            if last >= 0:
                lo = min_f(zz, last_z)
                if fabs(zz - last_z) > tau * fabs(lo) * <double>(s - last) * step_len:
                    out[k] = True
                    break
            last = s
            last_z = zz


def edges_jump(z, valid, r0, c0, r1, c1, double tau):
    """For each segment: do its ends lie on two surfaces separated by a depth jump?

    The segment is walked one grid step at a time along its major axis (points rounded half
    up). Between consecutive valid samples i and j, a distance ``dist`` pixels apart, the
    surface jumps when ``|z_i - z_j| > tau * min(z_i, z_j) * dist``: a relative jump per pixel,
    MVE's depth-discontinuity test. Invalid samples are skipped. The segment crosses a
    discontinuity when it meets such a jump and its ends differ by more than one pixel's worth,
    ``|z_a - z_b| > tau * min(z_a, z_b)``: an edge of the background that passes behind a thin
    foreground object (a spoke, a cable) has both ends on the background and is kept.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    r0, c0, r1, c1 : ndarray of shape (e,), int64
        Segment ends.
    tau : float
        Relative depth change per pixel allowed.

    Returns
    -------
    ndarray of shape (e,), bool
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] r0v = np.ascontiguousarray(r0)
    cdef const int64_t[::1] c0v = np.ascontiguousarray(c0)
    cdef const int64_t[::1] r1v = np.ascontiguousarray(r1)
    cdef const int64_t[::1] c1v = np.ascontiguousarray(c1)
    if not (c0v.shape[0] == r1v.shape[0] == c1v.shape[0] == r0v.shape[0]):
        raise ValueError("r0, c0, r1, c1 must have one length")
    out = np.zeros(r0v.shape[0], dtype=np.bool_)
    cdef uint8_t[::1] ov = out.view(np.uint8)
    with nogil:
        _edges_jump(zv, vv, r0v, c0v, r1v, c1v, tau, ov)
    return out
