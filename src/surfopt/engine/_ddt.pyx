"""Kernels of the data-dependent triangulation (:mod:`surfopt.engine.ddt`): edge flips on a
fixed vertex set that lower Eq. (1), on a plane or a full-turn cylinder.

State: ``tv`` (m, 3) int64 counter-clockwise vertex ids; ``tn`` (m, 3) int64 the triangle
across the edge opposite each corner (-1 on the hull); ``t_sse`` (m,) float64 each triangle's
SSE under the order-free ownership rule of :mod:`surfopt.engine.raster`. Grid arguments: ``z``
(H, W) float64, ``valid`` (H, W) bool or uint8; on a cylinder both are the grid tiled three
times (H, 3W) (:func:`surfopt.engine.periodic.raster.tiled`) and ``W`` is the period.
"""

import numpy as np

from libc.math cimport INFINITY
from libc.stdint cimport int64_t, uint8_t

from surfopt.engine._flips cimport Quad, flip_edge, orient_i, pop_edge, push_outer, quad
from surfopt.engine._span cimport owns_edge_i, tri_sse, tri_sum


cdef inline (double, double, double) _flip_gain(
        const double[:, ::1] z, const uint8_t[:, ::1] valid, const int64_t[::1] vr,
        const int64_t[::1] vc, const double[::1] vz, int64_t[:, ::1] tv, int64_t[:, ::1] tn,
        double[::1] t_sse, int64_t t, int64_t e) noexcept nogil:
    cdef Quad q
    cdef double s1, s2
    cdef int64_t n
    if tn[t, e] < 0:
        return -INFINITY, 0.0, 0.0
    q = quad(tv, tn, t, e)
    # Strictly convex quad a, b, d, c  <=>  both new triangles counter-clockwise.
    if orient_i(vr, vc, q.a, q.b, q.d) <= 0 or orient_i(vr, vc, q.a, q.d, q.c) <= 0:
        return -INFINITY, 0.0, 0.0
    # New triangle (a, b, d): edge opposite a is b-d, opposite b is d-a (interior), opposite d
    # is a-b. New triangle (a, d, c): opposite a is d-c, opposite d is c-a, opposite c is a-d.
    s1, n = tri_sse(z, valid, vr, vc, vz, q.a, q.b, q.d, q.n_bd < 0, False, q.n_ab < 0)
    s2, n = tri_sse(z, valid, vr, vc, vz, q.a, q.d, q.c, q.n_dc < 0, q.n_ca < 0, False)
    return t_sse[t] + t_sse[q.u] - (s1 + s2), s1, s2


# ---------------------------------------------------------------- the same on a cylinder


cdef inline int64_t _near(int64_t x, int64_t c, int64_t W) noexcept nogil:
    # The unwrapped column of real column c nearest x (within W/2); Python's // and %.
    cdef int64_t half = W // 2
    return x + (c - x % W + half) % W - half


cdef inline double _ptri_sse(const double[:, ::1] z3, const uint8_t[:, ::1] valid3,
                             const int64_t[::1] vr, const int64_t[::1] vc, const double[::1] vz,
                             int64_t a, int64_t b, int64_t c, bint h0, bint h1, bint h2,
                             int64_t W) noexcept nogil:
    # The triangle in its minimal unwrap from a, shifted by +W; not counter-clockwise there:
    # it owns nothing.
    cdef int64_t x0 = vc[a] + W
    cdef int64_t x1 = _near(x0, vc[b], W)
    cdef int64_t x2 = _near(x0, vc[c], W)
    cdef int64_t y0 = vr[a], y1 = vr[b], y2 = vr[c]
    cdef bint i0, i1, i2
    if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) <= 0:
        return 0.0
    i0 = owns_edge_i(h2, x1 - x0, y1 - y0)
    i1 = owns_edge_i(h0, x2 - x1, y2 - y1)
    i2 = owns_edge_i(h1, x0 - x2, y0 - y2)
    return tri_sum(z3, valid3, x0, y0, vz[a], x1, y1, vz[b], x2, y2, vz[c], i0, i1, i2, NULL,
                   False).sse


cdef inline (double, double, double) _pflip_gain(
        const double[:, ::1] z3, const uint8_t[:, ::1] valid3, const int64_t[::1] vr,
        const int64_t[::1] vc, const double[::1] vz, int64_t[:, ::1] tv, int64_t[:, ::1] tn,
        double[::1] t_sse, int64_t t, int64_t e, int64_t W) noexcept nogil:
    # The quad placed in t's unwrap, d next to b across the shared edge b-c.
    cdef Quad q
    cdef int64_t xa, xb, xc, xd, ya, yb, yc, yd
    cdef double s1, s2
    if tn[t, e] < 0:
        return -INFINITY, 0.0, 0.0
    q = quad(tv, tn, t, e)
    xa = vc[q.a] + W
    xb = _near(xa, vc[q.b], W)
    xc = _near(xa, vc[q.c], W)
    xd = _near(xb, vc[q.d], W)
    ya = vr[q.a]
    yb = vr[q.b]
    yc = vr[q.c]
    yd = vr[q.d]
    if (xb - xa) * (yd - ya) - (xd - xa) * (yb - ya) <= 0:
        return -INFINITY, 0.0, 0.0
    if (xd - xa) * (yc - ya) - (xc - xa) * (yd - ya) <= 0:
        return -INFINITY, 0.0, 0.0
    # neither new triangle may span half the turn
    if 2 * (max(xa, max(xb, xd)) - min(xa, min(xb, xd))) >= W:
        return -INFINITY, 0.0, 0.0
    if 2 * (max(xa, max(xd, xc)) - min(xa, min(xd, xc))) >= W:
        return -INFINITY, 0.0, 0.0
    s1 = _ptri_sse(z3, valid3, vr, vc, vz, q.a, q.b, q.d, q.n_bd < 0, False, q.n_ab < 0, W)
    s2 = _ptri_sse(z3, valid3, vr, vc, vz, q.a, q.d, q.c, q.n_dc < 0, q.n_ca < 0, False, W)
    return t_sse[t] + t_sse[q.u] - (s1 + s2), s1, s2


# ----------------------------------------------------------------


cdef inline int64_t _do_flip(int64_t[:, ::1] tv, int64_t[:, ::1] tn, double[::1] t_sse,
                             int64_t t, int64_t e, double s1, double s2) noexcept nogil:
    cdef Quad q = flip_edge(tv, tn, t, e)
    t_sse[t] = s1
    t_sse[q.u] = s2
    return q.u


cdef int64_t _lop(const double[:, ::1] z, const uint8_t[:, ::1] valid, const int64_t[::1] vr,
                  const int64_t[::1] vc, const double[::1] vz, int64_t[:, ::1] tv,
                  int64_t[:, ::1] tn, double[::1] t_sse, double rtol, int64_t max_flips,
                  int64_t[::1] stack, uint8_t[::1] in_stack, int64_t W) noexcept nogil:
    cdef int64_t m = tv.shape[0], top = 0, i, t, e, u, flips = 0
    cdef double total = 0.0, floor_, gain, s1, s2
    for i in range(3 * m):
        if in_stack[i]:
            stack[top] = i
            top += 1
    for t in range(m):
        total += t_sse[t]
    floor_ = 1e-12 * total + 1e-300
    while top > 0 and flips < max_flips:
        top, t, e = pop_edge(stack, top, in_stack)
        u = tn[t, e]
        if u < 0:
            continue
        if W > 0:
            gain, s1, s2 = _pflip_gain(z, valid, vr, vc, vz, tv, tn, t_sse, t, e, W)
        else:
            gain, s1, s2 = _flip_gain(z, valid, vr, vc, vz, tv, tn, t_sse, t, e)
        if gain <= rtol * (t_sse[t] + t_sse[u]) + floor_:
            continue
        _do_flip(tv, tn, t_sse, t, e, s1, s2)
        flips += 1
        top = push_outer(tn, t, u, stack, top, in_stack)
    return flips


# ---------------------------------------------------------------- Python API


cdef inline object _u8(a):
    """A C-contiguous uint8 view of a bool (or uint8) array, for the ``uint8_t`` memoryviews
    (numpy bool does not export a uint8 buffer)."""
    return np.ascontiguousarray(a).view(np.uint8)


def flip_gain(z, valid, vmap, const int64_t[::1] vr,
              const int64_t[::1] vc, const double[::1] vz, int64_t[:, ::1] tv,
              int64_t[:, ::1] tn, double[::1] t_sse, int64_t t, int64_t e):
    """Evaluate flipping the edge opposite corner e of triangle t.

    ``vmap`` is accepted for the callers' convenience (unused by the ownership rule).

    Returns
    -------
    gain : float
        SSE before minus after (positive: the flip helps); -inf when the edge is on the hull
        or its quadrilateral is not strictly convex.
    s1, s2 : float
        SSE of the two new triangles (a, b, d) and (a, d, c).
    """
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    return _flip_gain(zc, vd, vr, vc, vz, tv, tn, t_sse, t, e)


def ptri_sse(z3, valid3, const int64_t[::1] vr, const int64_t[::1] vc,
             const double[::1] vz, int64_t a, int64_t b, int64_t c, bint h0, bint h1, bint h2,
             int64_t W):
    """SSE of the cylinder's grid points triangle (a, b, c) owns (corners excluded).

    ``z3, valid3``: the grid tiled three times (H, 3W); ``h0, h1, h2``: whether the edge
    opposite corner a, b, c is on the hull. The triangle is walked in its minimal unwrap from
    a, shifted by +W; one that is not counter-clockwise there owns nothing.
    """
    cdef const uint8_t[:, ::1] vd = _u8(valid3)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z3)
    return _ptri_sse(zc, vd, vr, vc, vz, a, b, c, h0, h1, h2, W)


def pflip_gain(z3, valid3, const int64_t[::1] vr, const int64_t[::1] vc,
               const double[::1] vz, int64_t[:, ::1] tv, int64_t[:, ::1] tn, double[::1] t_sse,
               int64_t t, int64_t e, int64_t W):
    """:func:`flip_gain` on a full-turn cylinder (W columns, the grid tiled three times).

    Returns ``(gain, s1, s2)``; gain -inf when the edge is on the hull, the quad is not
    strictly convex, or a new triangle would span half the turn.
    """
    cdef const uint8_t[:, ::1] vd = _u8(valid3)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z3)
    return _pflip_gain(zc, vd, vr, vc, vz, tv, tn, t_sse, t, e, W)


def all_ptri_sse(z3, valid3, const int64_t[::1] vr,
                 const int64_t[::1] vc, const double[::1] vz, int64_t[:, ::1] tv, hull,
                 int64_t W):
    """:func:`ptri_sse` of every triangle of ``tv`` (m, 3), ``hull`` (m, 3) bool its hull
    edges (opposite each corner); returns (m,) float64."""
    cdef const uint8_t[:, ::1] vd = _u8(valid3)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z3)
    cdef const uint8_t[:, ::1] hl = _u8(np.ascontiguousarray(hull))
    cdef int64_t m = tv.shape[0], t
    out = np.zeros(m, dtype=np.float64)
    cdef double[::1] o = out
    with nogil:
        for t in range(m):
            o[t] = _ptri_sse(zc, vd, vr, vc, vz, tv[t, 0], tv[t, 1], tv[t, 2], hl[t, 0],
                             hl[t, 1], hl[t, 2], W)
    return out


def do_flip(int64_t[:, ::1] tv, int64_t[:, ::1] tn, double[::1] t_sse, int64_t t, int64_t e,
            double s1, double s2):
    """Flip the edge opposite corner e of t (the caller checked convexity): t becomes
    (a, b, d), its neighbour u becomes (a, d, c); their SSE become ``s1, s2``. Returns u."""
    return _do_flip(tv, tn, t_sse, t, e, s1, s2)


def lop(z, valid, vmap, const int64_t[::1] vr, const int64_t[::1] vc,
        const double[::1] vz, int64_t[:, ::1] tv, int64_t[:, ::1] tn, double[::1] t_sse,
        double rtol, int64_t max_flips, int64_t[::1] stack, uint8_t[::1] in_stack, int64_t W):
    """Dyn-Levin-Rippa local optimisation: flip edges while a flip lowers the SSE.

    A flip is taken when it lowers the SSE of its quad by more than ``rtol`` times the quad's
    SSE (plus 1e-12 of the total, so rounding can never make flips cycle). Edges are kept in a
    stack (each once, by (triangle, corner)); after a flip the four outer edges of the quad are
    pushed again.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
        On a cylinder (``W > 0``) the grid tiled three times, (H, 3W).
    valid : ndarray of the same shape, bool or uint8
    vmap : any
        Unused (kept for the callers' argument order).
    vr, vc : ndarray of shape (n,), int64
    vz : ndarray of shape (n,), float64
    tv, tn : ndarray of shape (m, 3), int64
        In/out: the triangulation.
    t_sse : ndarray of shape (m,), float64
        In/out: per-triangle SSE under the same heights ``vz``.
    rtol : float
    max_flips : int
    stack : ndarray of shape (3 m,), int64
        Work space.
    in_stack : ndarray of shape (3 m,), uint8
        Marks the ``3 t + e`` codes of the edges to examine first; all 0 on return unless
        ``max_flips`` ran out.
    W : int
        0 on a plane; on a full-turn cylinder its W columns.

    Returns
    -------
    flips : int
    """
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    cdef int64_t n
    with nogil:
        n = _lop(zc, vd, vr, vc, vz, tv, tn, t_sse, rtol, max_flips, stack, in_stack, W)
    return n
