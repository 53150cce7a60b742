"""Kernels on a fixed, arbitrary planar triangulation of grid points (not necessarily Delaunay).

Used by the data-dependent flips (:mod:`surfopt.engine.ddt`) and the selection exchanges of
:mod:`surfopt.optimize.refine`. Every grid point is owned by the rule of the rasteriser
(``surfopt/engine/_span.pxd``; order-free, so a local change, an edge flip, is judged exactly
by re-rasterising only the triangles it touches); a vertex's own point is owned by the vertex,
and its error ``z - h_v``, which does not depend on the triangulation, is added once, apart.

Conventions: x = col, y = row; triangles are counter-clockwise in (x, y); edge e of a triangle
is the one *opposite* its corner e (from corner e+1 to corner e+2), and ``hull[e]`` says
whether that edge is on the hull. ``vmap`` arguments (vertex id per grid cell) are accepted
for the callers' convenience; the rule needs only the triangles. Compiled code cimports
``tri_sse`` / ``tri_worst`` from ``surfopt.engine._span`` (inline, without ``vmap``). Boolean
arrays (``valid``, ``hull``, ``removable``, ``rflag``) may be numpy bool or uint8.
"""

import numpy as np

from libc.math cimport INFINITY
from libc.stdint cimport int64_t, uint8_t

from surfopt.engine._predicates cimport _orient, pick_ear
from surfopt.engine._span cimport tri_sse as _tri_sse, tri_worst as _tri_worst

from surfopt.engine._raster import as_u8


def tri_sse(z, valid, vmap, vr, vc, vz, int64_t a, int64_t b, int64_t c, bint h0, bint h1,
            bint h2):
    """SSE of the valid grid points triangle (a, b, c) owns (its corners excluded).

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vmap : ndarray of shape (H, W), int64
        Vertex id at each grid point, -1 elsewhere (unused by the rule).
    vr, vc : ndarray of shape (n,), int64
    vz : ndarray of shape (n,), float64
        Vertex heights.
    a, b, c : int
        Counter-clockwise vertex ids.
    h0, h1, h2 : bool
        Whether the edge opposite corner a, b, c is a hull edge.

    Returns
    -------
    sse : float
    npts : int
        Valid points owned.
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef double s
    cdef int64_t n
    with nogil:
        s, n = _tri_sse(zv, vv, vrv, vcv, vzv, a, b, c, h0, h1, h2)
    return s, n


def tri_worst(z, valid, vmap, vr, vc, vz, int64_t a, int64_t b, int64_t c, bint h0, bint h1,
              bint h2):
    """The owned valid point of triangle (a, b, c) with the largest abs error.

    Same ownership and arguments as :func:`tri_sse`. Returns ``(abs_error, row, col)``;
    ``(-1.0, -1, -1)`` when the triangle owns no valid point.
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef double e
    cdef int64_t r, col
    with nogil:
        e, r, col = _tri_worst(zv, vv, vrv, vcv, vzv, a, b, c, h0, h1, h2)
    return e, r, col


cdef void _all_tri_sse(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                       const int64_t[::1] vr, const int64_t[::1] vc, const double[::1] vz,
                       const int64_t[:, ::1] tris, const uint8_t[:, ::1] hull, double[::1] out,
                       int64_t[::1] npts) noexcept nogil:
    cdef Py_ssize_t t
    for t in range(tris.shape[0]):
        out[t], npts[t] = _tri_sse(z, valid, vr, vc, vz, tris[t, 0], tris[t, 1], tris[t, 2],
                                   hull[t, 0], hull[t, 1], hull[t, 2])


def all_tri_sse(z, valid, vmap, vr, vc, vz, tris, hull):
    """:func:`tri_sse` of every triangle.

    Parameters
    ----------
    z, valid, vmap, vr, vc, vz
        As :func:`tri_sse`.
    tris : ndarray of shape (m, 3), int64
    hull : ndarray of shape (m, 3), bool
        ``hull[t, e]``: the edge opposite corner e of t is on the hull.

    Returns
    -------
    sse : ndarray of shape (m,), float64
    npts : ndarray of shape (m,), int64
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef const int64_t[:, ::1] tv = np.ascontiguousarray(tris)
    cdef const uint8_t[:, ::1] hv = as_u8(hull)
    m = tv.shape[0]
    if hv.shape[0] < m:
        raise ValueError("hull needs a row per triangle")
    out = np.zeros(m, dtype=np.float64)
    npts = np.zeros(m, dtype=np.int64)
    cdef double[::1] ov = out
    cdef int64_t[::1] nv = npts
    with nogil:
        _all_tri_sse(zv, vv, vrv, vcv, vzv, tv, hv, ov, nv)
    return out, npts


cdef inline int64_t _corner(const int64_t[:, ::1] tv, int64_t t, int64_t v) noexcept nogil:
    cdef int64_t i = 0
    while tv[t, i] != v:
        i += 1
    return i


cdef (double, int64_t) _removal_cost(
        const double[:, ::1] z, const uint8_t[:, ::1] valid, const int64_t[::1] vr,
        const int64_t[::1] vc, const double[::1] vz, const int64_t[:, ::1] tv,
        const int64_t[:, ::1] tn, const double[::1] t_sse, int64_t v, int64_t t0,
        int64_t[::1] ring, uint8_t[::1] rflag, int64_t[:, ::1] tris_out) noexcept nogil:
    # See removal_cost. Indices into rings are >= 0 and k > 0, so C's % gives Python's.
    cdef int64_t cap = ring.shape[0]
    cdef int64_t t = t0
    cdef bint closed = False
    cdef int64_t it, i, prev, nxt, start, k, j, j1, a, b, c, p, q, r, nt
    cdef double old, new, s, d
    cdef bint ok
    # Rotate clockwise to the hull (or all the way round): the first triangle of the walk.
    for it in range(cap):
        i = _corner(tv, t, v)
        prev = tn[t, 0 if i == 1 else (1 if i == 2 else 2)]  # across edge v-p: (i + 2) % 3
        if prev < 0:
            break
        t = prev
        if t == t0:
            closed = True
            break
    start = t
    old = 0.0
    k = 0
    while True:
        i = _corner(tv, t, v)
        if k >= cap - 1:
            return INFINITY, 0
        ring[k] = tv[t, 0 if i == 2 else i + 1]
        rflag[k] = tn[t, i] < 0  # edge p -> q opposite v
        k += 1
        old += t_sse[t]
        nxt = tn[t, 0 if i == 2 else i + 1]  # across edge v-q
        if nxt < 0:
            ring[k] = tv[t, 0 if i == 1 else (1 if i == 2 else 2)]
            rflag[k] = True  # the closing edge q_last -> p_first replaces two hull edges
            k += 1
            break
        t = nxt
        if t == start:
            break
    if not closed and (
            k < 3 or _orient(vc[ring[k - 1]], vr[ring[k - 1]], vc[v], vr[v], vc[ring[0]],
                             vr[ring[0]]) != 0):
        return INFINITY, 0  # a hull corner: removing it would shrink the hull
    if valid[vr[v], vc[v]]:
        d = z[vr[v], vc[v]] - vz[v]
        old += d * d
    new = 0.0
    nt = 0
    ok = True
    while k > 3:
        j = pick_ear(vr, vc, 1, ring, k)
        if j < 0:
            ok = False
            break
        j1 = j + 1
        if j1 == k:
            j1 = 0
        a = ring[j]
        b = ring[j1]
        c = ring[j1 + 1 if j1 + 1 < k else 0]
        s = _tri_sse(z, valid, vr, vc, vz, a, b, c, rflag[j1], False, rflag[j])[0]
        tris_out[nt, 0] = a
        tris_out[nt, 1] = b
        tris_out[nt, 2] = c
        tris_out[nt, 3] = (1 if rflag[j1] else 0) | (4 if rflag[j] else 0)
        nt += 1
        new += s
        for i in range(j1, k - 1):  # drop ring vertex b and its edge
            ring[i] = ring[i + 1]
            rflag[i] = rflag[i + 1]
        k -= 1
        rflag[j if j1 > j else j - 1] = False  # the new diagonal a -> c is interior
    if ok:
        p = ring[0]
        q = ring[1]
        r = ring[2]
        if _orient(vc[p], vr[p], vc[q], vr[q], vc[r], vr[r]) <= 0:
            ok = False
        else:
            s = _tri_sse(z, valid, vr, vc, vz, p, q, r, rflag[1], rflag[2], rflag[0])[0]
            tris_out[nt, 0] = p
            tris_out[nt, 1] = q
            tris_out[nt, 2] = r
            tris_out[nt, 3] = ((1 if rflag[1] else 0) | (2 if rflag[2] else 0)
                               | (4 if rflag[0] else 0))
            nt += 1
            new += s
    if not ok:
        return INFINITY, 0
    return new - old, nt


def removal_cost(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, int64_t v, int64_t t0,
                 int64_t[::1] ring, rflag, int64_t[:, ::1] tris_out):
    """Change of Eq. (1) if vertex v were removed and its star re-triangulated.

    The star polygon (v's neighbours in counter-clockwise order; an open chain closed by a hull
    edge when v is on the hull) is triangulated by ear clipping with the one ear rule of vertex
    removal (``pick_ear`` of ``surfopt/engine/_predicates.pxd``: the Delaunay criterion,
    canonical ties, as the engine's own removal); the neighbours keep their heights. The
    removed vertex's own point becomes an ordinary grid point.

    Why a second removal cost beside :func:`surfopt.engine.search.removal_cost`: that one works
    on the engine's half-edge state (it really removes the vertex, lets the state's accounting
    re-rasterise the hole, and re-inserts it), for vertex sets whose heights are the grid's.
    This one prices a removal on the fixed-triangulation arrays ``tv, tn`` (m, 3) of
    :mod:`surfopt.engine.ddt` with any heights ``vz`` (least-squares heights after ``+lsq``),
    without changing anything and returning the new triangles, which the state cannot hold.
    Both clip the same ears and rasterise by the one rule; only the walk over the star differs
    with the data layout.

    Parameters
    ----------
    z, valid, vmap, vr, vc, vz, tv, tn, t_sse
        As :func:`surfopt.engine.ddt.lop`.
    v : int
    t0 : int
        A triangle with corner v.
    ring : ndarray of shape (>= max degree + 1,), int64
        Work space.
    rflag : ndarray of the same shape, bool
        Work space.
    tris_out : ndarray of shape (>= max degree, 4), int64
        Output: the new triangles ``(a, b, c, hull bits)`` (bit e: edge opposite corner e is on
        the hull), ``deg - 2`` of them (``deg - 1`` ring vertices minus one on the hull).

    Returns
    -------
    cost : float
        New SSE minus old over the star (inf when the ring overflows the work space or no ear
        is found).
    k : int
        Triangles written to ``tris_out``.
    """
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef const int64_t[:, ::1] tvv = np.ascontiguousarray(tv)
    cdef const int64_t[:, ::1] tnv = np.ascontiguousarray(tn)
    cdef const double[::1] sv = np.ascontiguousarray(t_sse)
    cdef uint8_t[::1] fv = rflag.view(np.uint8)
    if fv.shape[0] < ring.shape[0]:
        raise ValueError("rflag must be as long as ring")
    cdef double cost
    cdef int64_t k
    with nogil:
        cost, k = _removal_cost(zv, vv, vrv, vcv, vzv, tvv, tnv, sv, v, t0, ring, fv, tris_out)
    return cost, k


def removal_costs(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, removable, double[::1] out):
    """:func:`removal_cost` of every vertex into ``out`` (n,) (inf where not ``removable``)."""
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef const int64_t[:, ::1] tvv = np.ascontiguousarray(tv)
    cdef const int64_t[:, ::1] tnv = np.ascontiguousarray(tn)
    cdef const double[::1] sv = np.ascontiguousarray(t_sse)
    cdef const uint8_t[::1] rm = as_u8(removable)
    cdef Py_ssize_t n = vrv.shape[0]
    cdef int64_t[::1] vt = np.full(n, -1, dtype=np.int64)
    cdef int64_t[::1] ring = np.empty(256, dtype=np.int64)
    cdef uint8_t[::1] rflag = np.empty(256, dtype=np.uint8)
    cdef int64_t[:, ::1] tris_out = np.empty((256, 4), dtype=np.int64)
    cdef Py_ssize_t t, v
    cdef int i
    if out.shape[0] < n or rm.shape[0] < n:
        raise ValueError("removable and out need an entry per vertex")
    with nogil:
        for t in range(tvv.shape[0]):
            for i in range(3):
                vt[tvv[t, i]] = t
        for v in range(n):
            if not rm[v] or vt[v] < 0:
                out[v] = INFINITY
                continue
            out[v] = _removal_cost(zv, vv, vrv, vcv, vzv, tvv, tnv, sv, v, vt[v], ring, rflag,
                                   tris_out)[0]


def worst_points(z, valid, vmap, vr, vc, vz, tv, tn, double[::1] out_err, int64_t[::1] out_r,
                 int64_t[::1] out_c):
    """:func:`tri_worst` of every triangle of ``tv`` (m, 3) (``tn < 0``: hull edges) into
    ``out_err`` (m,) float64 and ``out_r``, ``out_c`` (m,) int64."""
    cdef const double[:, ::1] zv = np.ascontiguousarray(z)
    cdef const uint8_t[:, ::1] vv = as_u8(valid)
    cdef const int64_t[::1] vrv = np.ascontiguousarray(vr)
    cdef const int64_t[::1] vcv = np.ascontiguousarray(vc)
    cdef const double[::1] vzv = np.ascontiguousarray(vz)
    cdef const int64_t[:, ::1] tvv = np.ascontiguousarray(tv)
    cdef const int64_t[:, ::1] tnv = np.ascontiguousarray(tn)
    cdef Py_ssize_t t
    cdef Py_ssize_t m = tvv.shape[0]
    if out_err.shape[0] < m or out_r.shape[0] < m or out_c.shape[0] < m or tnv.shape[0] < m:
        raise ValueError("tn and the outputs need an entry per triangle")
    with nogil:
        for t in range(m):
            out_err[t], out_r[t], out_c[t] = _tri_worst(
                zv, vv, vrv, vcv, vzv, tvv[t, 0], tvv[t, 1], tvv[t, 2], tnv[t, 0] < 0,
                tnv[t, 1] < 0, tnv[t, 2] < 0)
