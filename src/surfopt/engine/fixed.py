"""Kernels on a fixed, arbitrary planar triangulation of grid points (not necessarily Delaunay).

Used by the data-dependent flips (:mod:`surfopt.engine.ddt`) and the selection exchanges of
:mod:`surfopt.optimize.refine`. Every grid point is owned by the rule of
:mod:`surfopt.engine.raster` (order-free, so a local change, an edge flip, is judged exactly
by re-rasterising only the triangles it touches); a vertex's own point is owned by the vertex,
and its error ``z - h_v``, which does not depend on the triangulation, is added once, apart.

Conventions: x = col, y = row; triangles are counter-clockwise in (x, y); edge e of a triangle
is the one *opposite* its corner e (from corner e+1 to corner e+2), and ``hull[e]`` says
whether that edge is on the hull. ``vmap`` arguments (vertex id per grid cell) are accepted
for the callers' convenience; the rule needs only the triangles.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .predicates import _orient, pick_ear
from .raster import tri_setup, tri_sum


@njit(cache=True)
def tri_sse(z, valid, vmap, vr, vc, vz, a, b, c, h0, h1, h2):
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
    x0, y0, x1, y1, x2, y2, i0, i1, i2 = tri_setup(vr, vc, a, b, c, h2, h0, h1)
    if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) <= 0:
        return 0.0, 0
    s, n, _, _, _ = tri_sum(
        z, valid, x0, y0, vz[a], x1, y1, vz[b], x2, y2, vz[c], i0, i1, i2, np.empty((0, 0)), False
    )
    return s, n


@njit(cache=True)
def all_tri_sse(z, valid, vmap, vr, vc, vz, tris, hull):
    """:func:`tri_sse` of every triangle: (m,) float64 SSE and (m,) int64 owned points."""
    m = tris.shape[0]
    out = np.zeros(m, dtype=np.float64)
    npts = np.zeros(m, dtype=np.int64)
    for t in range(m):
        out[t], npts[t] = tri_sse(
            z, valid, vmap, vr, vc, vz, tris[t, 0], tris[t, 1], tris[t, 2],
            hull[t, 0], hull[t, 1], hull[t, 2],
        )  # fmt: skip
    return out, npts


@njit(cache=True)
def tri_worst(z, valid, vmap, vr, vc, vz, a, b, c, h0, h1, h2):
    """The owned valid point of triangle (a, b, c) with the largest abs error.

    Same ownership as :func:`tri_sse`. Returns ``(abs_error, row, col)``; ``(-1.0, -1, -1)``
    when the triangle owns no valid point.
    """
    x0, y0, x1, y1, x2, y2, i0, i1, i2 = tri_setup(vr, vc, a, b, c, h2, h0, h1)
    if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) <= 0:
        return -1.0, -1, -1
    _, _, best, br, bc = tri_sum(
        z, valid, x0, y0, vz[a], x1, y1, vz[b], x2, y2, vz[c], i0, i1, i2, np.empty((0, 0)), True
    )
    return best, br, bc


@njit(cache=True)
def removal_cost(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, v, t0, ring, rflag, tris_out):
    """Change of Eq. (1) if vertex v were removed and its star re-triangulated.

    The star polygon (v's neighbours in counter-clockwise order; an open chain closed by a hull
    edge when v is on the hull) is triangulated by ear clipping with the one ear rule of vertex
    removal (:func:`surfopt.engine.predicates.pick_ear`: the Delaunay criterion, canonical ties,
    as the engine's own removal); the neighbours keep their heights. The removed vertex's own
    point becomes an ordinary grid point.

    Why a second removal cost beside :func:`surfopt.engine.search.removal_cost`: that one works
    on the engine's half-edge :class:`~surfopt.engine.state.TinState` (it really removes the
    vertex, lets the state's accounting re-rasterise the hole, and re-inserts it), for vertex
    sets whose heights are the grid's. This one prices a removal on the fixed-triangulation
    arrays ``tv, tn`` (m, 3) of :mod:`surfopt.engine.ddt` with any heights ``vz`` (least-squares
    heights after ``+lsq``), without changing anything and returning the new triangles, which a
    TinState cannot hold. Both clip the same ears (:func:`~surfopt.engine.predicates.pick_ear`)
    and rasterise by the one rule of :mod:`surfopt.engine.raster`; only the walk over the
    star differs with the data layout.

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
    cap = ring.shape[0]
    # Rotate clockwise to the hull (or all the way round): the first triangle of the walk.
    t = t0
    closed = False
    for _ in range(cap):
        i = 0
        while tv[t, i] != v:
            i += 1
        prev = tn[t, (i + 2) % 3]  # across edge v-p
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
        i = 0
        while tv[t, i] != v:
            i += 1
        if k >= cap - 1:
            return np.inf, 0
        ring[k] = tv[t, (i + 1) % 3]
        rflag[k] = tn[t, i] < 0  # edge p -> q opposite v
        k += 1
        old += t_sse[t]
        nxt = tn[t, (i + 1) % 3]  # across edge v-q
        if nxt < 0:
            ring[k] = tv[t, (i + 2) % 3]
            rflag[k] = True  # the closing edge q_last -> p_first replaces two hull edges
            k += 1
            break
        t = nxt
        if t == start:
            break
    if not closed and (
        k < 3
        or _orient(vc[ring[k - 1]], vr[ring[k - 1]], vc[v], vr[v], vc[ring[0]], vr[ring[0]]) != 0
    ):
        return np.inf, 0  # a hull corner: removing it would shrink the hull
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
        j1 = (j + 1) % k
        a, b, c = ring[j], ring[j1], ring[(j + 2) % k]
        s, _ = tri_sse(z, valid, vmap, vr, vc, vz, a, b, c, rflag[j1], False, rflag[j])
        tris_out[nt, 0], tris_out[nt, 1], tris_out[nt, 2] = a, b, c
        tris_out[nt, 3] = (1 if rflag[j1] else 0) | (4 if rflag[j] else 0)
        nt += 1
        new += s
        for i in range(j1, k - 1):  # drop ring vertex b and its edge
            ring[i] = ring[i + 1]
            rflag[i] = rflag[i + 1]
        k -= 1
        rflag[j if j1 > j else j - 1] = False  # the new diagonal a -> c is interior
    if ok:
        p, q, r = ring[0], ring[1], ring[2]
        if _orient(vc[p], vr[p], vc[q], vr[q], vc[r], vr[r]) <= 0:
            ok = False
        else:
            s, _ = tri_sse(z, valid, vmap, vr, vc, vz, p, q, r, rflag[1], rflag[2], rflag[0])
            tris_out[nt, 0], tris_out[nt, 1], tris_out[nt, 2] = p, q, r
            tris_out[nt, 3] = (
                (1 if rflag[1] else 0) | (2 if rflag[2] else 0) | (4 if rflag[0] else 0)
            )
            nt += 1
            new += s
    if not ok:
        return np.inf, 0
    return new - old, nt


@njit(cache=True)
def removal_costs(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, removable, out):
    """:func:`removal_cost` of every vertex (inf where not ``removable``)."""
    n = vr.shape[0]
    vt = np.full(n, -1, dtype=np.int64)
    for t in range(tv.shape[0]):
        for i in range(3):
            vt[tv[t, i]] = t
    ring = np.empty(256, dtype=np.int64)
    rflag = np.empty(256, dtype=np.bool_)
    tris_out = np.empty((256, 4), dtype=np.int64)
    for v in range(n):
        if not removable[v] or vt[v] < 0:
            out[v] = np.inf
            continue
        out[v], _ = removal_cost(
            z, valid, vmap, vr, vc, vz, tv, tn, t_sse, v, vt[v], ring, rflag, tris_out
        )


@njit(cache=True)
def worst_points(z, valid, vmap, vr, vc, vz, tv, tn, out_err, out_r, out_c):
    """:func:`tri_worst` of every triangle."""
    for t in range(tv.shape[0]):
        out_err[t], out_r[t], out_c[t] = tri_worst(
            z,
            valid,
            vmap,
            vr,
            vc,
            vz,
            tv[t, 0],
            tv[t, 1],
            tv[t, 2],
            tn[t, 0] < 0,
            tn[t, 1] < 0,
            tn[t, 2] < 0,
        )
