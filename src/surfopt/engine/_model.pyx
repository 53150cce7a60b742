"""Kernels of the model search: a mesh with real-valued vertex positions and heights, edited by
local moves (vertex relocation, edge flips, per-vertex height updates).

Ownership rule (each valid grid point counted once, whatever the vertex positions):

- a grid point at a *boundary vertex* (a vertex on the hull's edge chain; those never move and
  always sit on grid points) is owned by no triangle: its error ``z - h_v`` is a vertex term;
- a point on a hull edge (strictly between its end points) is owned by the edge's triangle;
- any other point is owned by the triangle that contains the point nudged by
  ``(eps, eps**2)`` in (x, y) = (col, row): the rule of :mod:`surfopt.engine.raster` in its
  float form (``inside_edge`` over the rows' candidate windows, ``row_window``), so the two
  triangles of an interior edge test bit-identical numbers and exactly one of them claims a
  point on it, even with fractional end points. Interpolation is continuous across edges, so
  on grid-point vertices this is the Eq. (1) of :func:`surfopt.evaluation.eq1.evaluate`, only
  split differently between triangles.

State arrays: ``x, y, h`` (n,) float64 positions (col, row) and heights; ``tv`` (m, 3) int64
counter-clockwise triangles; ``tn`` (m, 3) the triangle across the edge opposite each corner
(-1 on the hull); ``vt`` (n,) one triangle of each vertex; ``t_sse`` (m,) each triangle's SSE;
``bmap`` (H, W) uint8, 1 at boundary-vertex grid points. Boolean arrays (``valid``,
``movable``, ``vterm``) may be given as numpy bool or uint8. The walk over a triangle's points
is header-only in ``_model_walk.pxd``, the flip topology (shared with ``_ddt``) in ``_flips.pxd``.
"""

import numpy as np

from libc.math cimport INFINITY, floor
from libc.stdint cimport int64_t, uint8_t

from surfopt.engine._flips cimport Quad, flip_edge, pop_edge, push_outer, quad
from surfopt.engine._model_walk cimport Walk, orient_f, stats_of_w, tri_stats_w, walk
from surfopt.engine._span cimport store_block


cdef struct Eval:
    double S
    double A
    double B


cdef int64_t _all_sse(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                      const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y, double[::1] h,
                      int64_t[:, ::1] tv, int64_t[:, ::1] tn, double[::1] t_sse) noexcept nogil:
    cdef int64_t total = 0, t
    cdef Walk s
    for t in range(tv.shape[0]):
        s = stats_of_w(z, valid, bmap, x, y, h, tv, tn, t, -1)
        t_sse[t] = s.sse
        total += s.cnt
    return total


cdef void _blocks(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                  const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y, int64_t[:, ::1] tv,
                  int64_t[:, ::1] tn, double[:, :, ::1] G, double[:, ::1] bvec) noexcept nogil:
    cdef int64_t t
    cdef Walk s
    for t in range(tv.shape[0]):
        # h: unused (only the moments are kept)
        s = walk(z, valid, bmap, x, y, x, tv[t, 0], tv[t, 1], tv[t, 2], tn[t, 0] < 0,
                 tn[t, 1] < 0, tn[t, 2] < 0, -1, False, True)
        store_block(s.mom, G, bvec, t)


# ---------------------------------------------------------------------------- topology


cdef inline int64_t _corner(int64_t[:, ::1] tv, int64_t t, int64_t v) noexcept nogil:
    cdef int64_t j
    for j in range(3):
        if tv[t, j] == v:
            return j
    return -1


cdef inline void _reverse(int64_t[::1] out, int64_t i, int64_t j) noexcept nogil:
    # out[i:j] reversed in place
    cdef int64_t tmp
    j -= 1
    while i < j:
        tmp = out[i]
        out[i] = out[j]
        out[j] = tmp
        i += 1
        j -= 1


cdef (int64_t, bint) _star(int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] vt, int64_t v,
                           int64_t[::1] out) noexcept nogil:
    # Triangles around v, counter-clockwise, into out: (count, closed).
    cdef int64_t t0 = vt[v], t = t0, k = 0, j, u, back = 0
    cdef int64_t cap = out.shape[0]
    while True:
        out[k] = t
        k += 1
        j = _corner(tv, t, v)
        u = tn[t, (j + 1) % 3]  # across v -> corner j+2: the next triangle counter-clockwise
        if u == t0:
            return k, True
        if u < 0 or k >= cap:
            break
        t = u
    # open fan: from t0 clockwise, then that part reversed in front (two reversals rotate
    # out[:k + back] to the order the fan runs in)
    t = t0
    while True:
        j = _corner(tv, t, v)
        u = tn[t, (j + 2) % 3]
        if u < 0 or k + back >= cap:
            break
        out[k + back] = u
        back += 1
        t = u
    if back:
        _reverse(out, 0, k + back)
        _reverse(out, back, k + back)
    return k + back, False


cdef inline (double, double, double) _flip_gain(
        const double[:, ::1] z, const uint8_t[:, ::1] valid, const uint8_t[:, ::1] bmap,
        double[::1] x, double[::1] y, double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn,
        double[::1] t_sse, int64_t t, int64_t e, double min_area) noexcept nogil:
    cdef Quad q
    cdef Walk w1, w2
    if tn[t, e] < 0:
        return -INFINITY, 0.0, 0.0
    q = quad(tv, tn, t, e)
    if orient_f(x, y, q.a, q.b, q.d) <= min_area or orient_f(x, y, q.a, q.d, q.c) <= min_area:
        return -INFINITY, 0.0, 0.0
    w1 = tri_stats_w(z, valid, bmap, x, y, h, q.a, q.b, q.d, q.n_bd < 0, False, q.n_ab < 0, -1)
    w2 = tri_stats_w(z, valid, bmap, x, y, h, q.a, q.d, q.c, q.n_dc < 0, q.n_ca < 0, False, -1)
    return t_sse[t] + t_sse[q.u] - (w1.sse + w2.sse), w1.sse, w2.sse


cdef inline int64_t _do_flip(int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] vt,
                             double[::1] t_sse, int64_t t, int64_t e, double s1,
                             double s2) noexcept nogil:
    cdef Quad q = flip_edge(tv, tn, t, e)
    t_sse[t] = s1
    t_sse[q.u] = s2
    vt[q.a] = t
    vt[q.b] = t
    vt[q.d] = t
    vt[q.c] = q.u
    return q.u


cdef int64_t _lop(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                  const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y, double[::1] h,
                  int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] vt, double[::1] t_sse,
                  int64_t[::1] stack, int64_t top, uint8_t[::1] in_stack, double floor_,
                  double min_area, int64_t max_flips) noexcept nogil:
    cdef int64_t flips = 0, t, e, u
    cdef double gain, s1, s2
    while top > 0 and flips < max_flips:
        top, t, e = pop_edge(stack, top, in_stack)
        if tn[t, e] < 0:
            continue
        gain, s1, s2 = _flip_gain(z, valid, bmap, x, y, h, tv, tn, t_sse, t, e, min_area)
        if gain <= floor_:
            continue
        u = _do_flip(tv, tn, vt, t_sse, t, e, s1, s2)
        flips += 1
        top = push_outer(tn, t, u, stack, top, in_stack)
    return flips


# ---------------------------------------------------------------------------- moves


cdef Eval _star_eval(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                     const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y, double[::1] h,
                     int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] st, int64_t k,
                     int64_t v, double min_area) noexcept nogil:
    # SSE of v's star at v's position and the quadratic in h_v (A, B); a star triangle
    # thinner than min_area makes the position invalid (S = inf).
    cdef Eval o
    cdef int64_t i, t
    cdef Walk s
    o.S = 0.0
    o.A = 0.0
    o.B = 0.0
    for i in range(k):
        t = st[i]
        if orient_f(x, y, tv[t, 0], tv[t, 1], tv[t, 2]) <= min_area:
            o.S = INFINITY
            return o
    for i in range(k):
        t = st[i]
        s = stats_of_w(z, valid, bmap, x, y, h, tv, tn, t, v)
        o.S += s.sse
        o.A += s.A
        o.B += s.B
    return o


cdef struct Moves:
    int64_t trials
    int64_t kept
    int64_t flips
    int64_t done


cdef Moves _relocate(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                     const uint8_t[:, ::1] bmap, const uint8_t[::1] movable, double[::1] x,
                     double[::1] y, double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn,
                     int64_t[::1] vt, double[::1] t_sse, const int64_t[::1] order,
                     const double[::1] steps, const double[::1] dirs_x, const double[::1] dirs_y,
                     bint lsq, bint integer, bint flip, int64_t max_trials, double min_area,
                     double tol, int64_t[::1] st, int64_t[::1] stack,
                     uint8_t[::1] in_stack) noexcept nogil:
    cdef Moves o
    cdef int64_t H = z.shape[0], W = z.shape[1], nd = dirs_x.shape[0]
    cdef int64_t oi, v, k, i, si, di, ri, ci, t, e, cd, top
    cdef bint closed, improved
    cdef double S_old, x0, y0, h0, best_S, bx, by, bh, S, A, B, step, cx, cy, nx, ny, hn
    cdef Eval ev
    o.trials = 0
    o.kept = 0
    o.flips = 0
    for oi in range(order.shape[0]):
        if o.trials >= max_trials:
            o.done = oi
            return o
        v = order[oi]
        if not movable[v]:
            continue
        k, closed = _star(tv, tn, vt, v, st)
        if not closed:
            continue
        S_old = 0.0
        for i in range(k):
            S_old += t_sse[st[i]]
        x0 = x[v]
        y0 = y[v]
        h0 = h[v]
        best_S = S_old
        bx = x0
        by = y0
        bh = h0
        if lsq:
            ev = _star_eval(z, valid, bmap, x, y, h, tv, tn, st, k, v, -1.0)
            S = ev.S
            A = ev.A
            B = ev.B
            o.trials += 1
            if A > 0.0 and S - B * B / A < best_S - tol:
                best_S = S - B * B / A
                bh = h0 + B / A
        for si in range(steps.shape[0]):
            step = steps[si]
            improved = True
            while improved and o.trials < max_trials:
                improved = False
                cx = bx
                cy = by
                for di in range(nd):
                    nx = cx + step * dirs_x[di]
                    ny = cy + step * dirs_y[di]
                    ri = <int64_t>floor(ny + 0.5)
                    ci = <int64_t>floor(nx + 0.5)
                    if ri < 0 or ri >= H or ci < 0 or ci >= W or not valid[ri, ci]:
                        continue
                    x[v] = nx
                    y[v] = ny
                    if integer:
                        h[v] = bh if lsq else z[ri, ci]
                    else:
                        h[v] = bh
                    ev = _star_eval(z, valid, bmap, x, y, h, tv, tn, st, k, v, min_area)
                    S = ev.S
                    A = ev.A
                    B = ev.B
                    o.trials += 1
                    if lsq and A > 0.0 and S < INFINITY:
                        S = S - B * B / A
                        hn = h[v] + B / A
                    else:
                        hn = h[v]
                    if S < best_S - tol:
                        best_S = S
                        bx = nx
                        by = ny
                        bh = hn
                        improved = True
                        break
                x[v] = x0
                y[v] = y0
                h[v] = h0
        if best_S < S_old - tol:
            x[v] = bx
            y[v] = by
            h[v] = bh
            o.kept += 1
            top = 0
            for i in range(k):
                t = st[i]
                t_sse[t] = stats_of_w(z, valid, bmap, x, y, h, tv, tn, t, -1).sse
                if flip:
                    for e in range(3):
                        cd = 3 * t + e
                        if tn[t, e] >= 0 and not in_stack[cd]:
                            in_stack[cd] = 1
                            stack[top] = cd
                            top += 1
            if flip and top:
                o.flips += _lop(z, valid, bmap, x, y, h, tv, tn, vt, t_sse, stack, top,
                                in_stack, tol, min_area, 1 << 20)
    o.done = order.shape[0]
    return o


cdef double _height_sweep(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                          const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y,
                          double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] vt,
                          double[::1] t_sse, const int64_t[::1] order, int64_t[::1] st,
                          const uint8_t[::1] vterm) noexcept nogil:
    cdef double gained = 0.0, A, B, r, d
    cdef int64_t oi, v, k, i, t
    cdef bint closed
    cdef Eval ev
    for oi in range(order.shape[0]):
        v = order[oi]
        k, closed = _star(tv, tn, vt, v, st)
        ev = _star_eval(z, valid, bmap, x, y, h, tv, tn, st, k, v, -1.0)
        A = ev.A
        B = ev.B
        if vterm[v]:
            r = z[<int64_t>y[v], <int64_t>x[v]] - h[v]
            A += 1.0
            B += r
        if A <= 0.0:
            continue
        d = B / A
        h[v] += d
        gained += B * B / A
        for i in range(k):
            t = st[i]
            t_sse[t] = stats_of_w(z, valid, bmap, x, y, h, tv, tn, t, -1).sse
    return gained


# ---------------------------------------------------------------------------- Python API


cdef inline object _u8(a):
    """A C-contiguous uint8 view of a bool (or uint8) array, for the ``uint8_t`` memoryviews
    (numpy bool does not export a uint8 buffer)."""
    return np.ascontiguousarray(a).view(np.uint8)


def orient(double[::1] x, double[::1] y, int64_t a, int64_t b, int64_t c):
    """Twice the signed area of (a, b, c) in (x, y) (float)."""
    return orient_f(x, y, a, b, c)


def tri_stats(z, valid, const uint8_t[:, ::1] bmap, double[::1] x,
              double[::1] y, double[::1] h, int64_t a, int64_t b, int64_t c, bint hull_a,
              bint hull_b, bint hull_c, int64_t k):
    """SSE of the points triangle (a, b, c) owns, and the quadratic in vertex k's height.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool or uint8
    bmap : ndarray of shape (H, W), uint8
        1 at boundary-vertex grid points (owned by no triangle).
    x, y, h : ndarray of shape (n,), float64
        Vertex columns, rows and heights.
    a, b, c : int
        Counter-clockwise vertex ids.
    hull_a, hull_b, hull_c : bool
        Whether the edge opposite a (b->c), b, c is on the hull.
    k : int
        A vertex (-1: none).

    Returns
    -------
    sse : float
    A, B : float
        For k one of a, b, c: ``A = sum w_k^2`` and ``B = sum w_k r`` over the owned points
        (r the residual, w_k the barycentric weight of k), so that moving h_k by d changes the
        SSE by ``-2 d B + d^2 A``. Zero when k is not a corner.
    count : int
        Points owned.
    """
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    cdef Walk s = tri_stats_w(zc, vd, bmap, x, y, h, a, b, c, hull_a, hull_b, hull_c, k)
    return s.sse, s.A, s.B, s.cnt


def stats_of(z, valid, const uint8_t[:, ::1] bmap, double[::1] x,
             double[::1] y, double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t t,
             int64_t k):
    """:func:`tri_stats` of triangle t of the mesh (its hull edges from ``tn``, (m, 3))."""
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    cdef Walk s = stats_of_w(zc, vd, bmap, x, y, h, tv, tn, t, k)
    return s.sse, s.A, s.B, s.cnt


def all_sse(z, valid, const uint8_t[:, ::1] bmap, double[::1] x,
            double[::1] y, double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn,
            double[::1] t_sse):
    """Fill ``t_sse`` (m,) with every triangle's SSE; returns the points owned in all (int)."""
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    cdef int64_t n
    with nogil:
        n = _all_sse(zc, vd, bmap, x, y, h, tv, tn, t_sse)
    return n


def blocks(z, valid, const uint8_t[:, ::1] bmap, double[::1] x,
           double[::1] y, int64_t[:, ::1] tv, int64_t[:, ::1] tn, double[:, :, ::1] G,
           double[:, ::1] bvec):
    """Per-triangle least-squares blocks: ``G[t] = sum w w^T`` (m, 3, 3) and
    ``bvec[t] = sum w z`` (m, 3), both overwritten."""
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    with nogil:
        _blocks(zc, vd, bmap, x, y, tv, tn, G, bvec)


def star(int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] vt, int64_t v,
         int64_t[::1] out):
    """Triangles around vertex v, counter-clockwise, into ``out``; returns ``(count, closed)``
    (closed: v is interior; otherwise the fan from one hull edge to the other)."""
    cdef int64_t k
    cdef bint closed
    k, closed = _star(tv, tn, vt, v, out)
    return k, bool(closed)


def flip_gain(z, valid, const uint8_t[:, ::1] bmap, double[::1] x,
              double[::1] y, double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn,
              double[::1] t_sse, int64_t t, int64_t e, double min_area):
    """Gain of flipping the edge opposite corner e of t, and the two new triangles' SSE
    (``(-inf, 0, 0)`` on the hull or when the quad is not strictly convex by ``min_area``)."""
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    return _flip_gain(zc, vd, bmap, x, y, h, tv, tn, t_sse, t, e, min_area)


def do_flip(int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] vt, double[::1] t_sse,
            int64_t t, int64_t e, double s1, double s2):
    """Flip the edge opposite corner e of t (convexity checked by the caller), store the new
    triangles' SSE ``s1, s2`` and keep ``vt`` pointing at a triangle of each corner.
    Returns u, the other triangle of the flip."""
    return _do_flip(tv, tn, vt, t_sse, t, e, s1, s2)


def lop(z, valid, const uint8_t[:, ::1] bmap, double[::1] x,
        double[::1] y, double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t[::1] vt,
        double[::1] t_sse, int64_t[::1] stack, int64_t top, uint8_t[::1] in_stack,
        double floor, double min_area, int64_t max_flips):
    """Flip edges while a flip lowers the SSE by more than ``floor``; ``stack[:top]`` holds
    the ``3 t + e`` codes to examine (marked in ``in_stack``, (3 m,) uint8). Returns the
    flips made."""
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    cdef int64_t n
    with nogil:
        n = _lop(zc, vd, bmap, x, y, h, tv, tn, vt, t_sse, stack, top, in_stack, floor,
                 min_area, max_flips)
    return n


def relocate(z, valid, const uint8_t[:, ::1] bmap, movable,
             double[::1] x, double[::1] y, double[::1] h, int64_t[:, ::1] tv,
             int64_t[:, ::1] tn, int64_t[::1] vt, double[::1] t_sse, const int64_t[::1] order,
             const double[::1] steps, const double[::1] dirs_x, const double[::1] dirs_y,
             bint lsq, bint integer, bint flip, int64_t max_trials, double min_area, double tol,
             int64_t[::1] st, int64_t[::1] stack, uint8_t[::1] in_stack):
    """Move vertices one at a time to lower the SSE, heights and flips updated locally.

    For each vertex of ``order`` (skipping those not ``movable``, (n,) bool): first its height
    alone (the exact 1-D least-squares step on its star, when ``lsq``), then trial positions
    ``p + step * dir`` for each step of ``steps`` (largest first; a step is kept while it
    pays); a position must keep every star triangle counter-clockwise with area above
    ``min_area`` (so the mesh stays a fold-free tiling of the same hull), lie on a valid cell
    (``integer``: be one; its height then the grid's unless ``lsq``), and the SSE of the star
    with the best height there must drop by more than ``tol``. After a kept move the star's
    edges are re-flipped (``flip``). ``st`` (>= max degree,), ``stack`` (3 m,) int64 and
    ``in_stack`` (3 m,) uint8 (all 0) are work space.

    Returns
    -------
    trials, kept, flips, done : int
        ``done`` is how many entries of ``order`` were finished (less than ``len(order)`` when
        ``max_trials`` ran out first).
    """
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    cdef const uint8_t[::1] mv = _u8(movable)
    cdef Moves o
    with nogil:
        o = _relocate(zc, vd, bmap, mv, x, y, h, tv, tn, vt, t_sse, order, steps, dirs_x, dirs_y,
                      lsq, integer, flip, max_trials, min_area, tol, st, stack, in_stack)
    return o.trials, o.kept, o.flips, o.done


def height_sweep(z, valid, const uint8_t[:, ::1] bmap, double[::1] x,
                 double[::1] y, double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn,
                 int64_t[::1] vt, double[::1] t_sse, const int64_t[::1] order, int64_t[::1] st,
                 vterm):
    """One Gauss-Seidel sweep of the heights: each vertex of ``order`` takes the exact
    least-squares height on its star with the others fixed (plus its own grid point's term
    when ``vterm[v]``, (n,) bool: a boundary vertex on a valid cell). Returns the SSE gained
    (float)."""
    cdef const uint8_t[:, ::1] vd = _u8(valid)
    cdef const double[:, ::1] zc = np.ascontiguousarray(z)
    cdef const uint8_t[::1] vtm = _u8(vterm)
    cdef double g
    with nogil:
        g = _height_sweep(zc, vd, bmap, x, y, h, tv, tn, vt, t_sse, order, st, vtm)
    return g
