"""Data-dependent triangulation: edge flips on a fixed vertex set that lower Eq. (1).

Dyn, Levin & Rippa (1990) replace the Delaunay triangulation of a vertex set by one adapted to
the data: starting from any triangulation, an interior edge whose two triangles form a strictly
convex quadrilateral is flipped to the other diagonal whenever that lowers the cost; flips are
repeated until none helps (their local optimisation procedure, LOP). Here the cost is the SSE of
the grid points over the two triangles, so the result is a local minimum of Eq. (1) over
triangulations of the vertex set, and never worse than its start.

Only strictly convex quadrilaterals are flipped, so every triangle stays counter-clockwise with
positive area, the triangles keep tiling the hull, the hull edges never change, and the vertex
set is exactly the one given: the mesh is a fold-free height field.

State in flat arrays (:class:`Ddt`): ``tv`` (m, 3) vertex ids, counter-clockwise; ``tn`` (m, 3)
the triangle across edge e (the edge opposite corner e), -1 on the hull; ``t_sse`` (m,) each
triangle's SSE under the order-free ownership rule of :mod:`surfopt.engine.raster`, so that
re-rasterising the two triangles of a quad gives the exact change a flip makes: the points of
the quad's outer edges keep their owner and their interpolated value, the points inside (the
diagonal included) are each counted once before and once after.

On a full-turn cylinder (:class:`surfopt.engine.periodic.ddt.PeriodicDdt`) the same loop
(:func:`lop` with the period ``W``) judges each flip by :func:`pflip_gain`: the triangles in
their minimal unwrap on the grid tiled three times (:func:`ptri_sse`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..exceptions import ParameterError
from .fixed import all_tri_sse, tri_sse
from .raster import owns_edge, tri_sum


def adjacency(tris: np.ndarray) -> np.ndarray:
    """Neighbour of each triangle across each edge.

    Parameters
    ----------
    tris : ndarray of shape (m, 3), int64
        Counter-clockwise triangles of a planar triangulation.

    Returns
    -------
    tn : ndarray of shape (m, 3), int64
        ``tn[t, e]``: the triangle sharing the edge opposite corner e of t, or -1 (hull edge).

    Raises
    ------
    ParameterError
        When an edge is used by more than two triangles, or twice in the same direction (the
        triangles overlap or are not consistently oriented).
    """
    tris = np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    m = len(tris)
    a = tris[:, [1, 2, 0]].reshape(-1)  # edge e runs from corner e+1 to corner e+2
    b = tris[:, [2, 0, 1]].reshape(-1)
    nv = int(tris.max()) + 1 if m else 0
    directed = a * nv + b
    if len(np.unique(directed)) != len(directed):
        raise ParameterError("triangles: an edge is used twice in the same direction")
    undirected = np.minimum(a, b) * nv + np.maximum(a, b)
    order = np.argsort(undirected, kind="stable")
    key = undirected[order]
    tn = np.full(3 * m, -1, dtype=np.int64)
    same = key[1:] == key[:-1]
    if (same[1:] & same[:-1]).any():
        raise ParameterError("triangles: an edge is shared by more than two triangles")
    i = np.flatnonzero(same)
    e1, e2 = order[i], order[i + 1]
    tn[e1] = e2 // 3
    tn[e2] = e1 // 3
    return tn.reshape(m, 3)


@njit(cache=True)
def _corner_of(tv, u, t_from):
    """Corner of triangle u whose opposite edge is shared with t_from (via the vertex set)."""
    for j in range(3):
        w = tv[u, j]
        if w != tv[t_from, 0] and w != tv[t_from, 1] and w != tv[t_from, 2]:
            return j
    return -1


@njit(cache=True)
def _orient(vr, vc, a, b, c):
    return (vc[b] - vc[a]) * (vr[c] - vr[a]) - (vc[c] - vc[a]) * (vr[b] - vr[a])


@njit(cache=True)
def _set_nbr(tv, tn, u, old, new):
    """In triangle u (may be -1), the neighbour ``old`` becomes ``new``."""
    if u < 0:
        return
    for j in range(3):
        if tn[u, j] == old:
            tn[u, j] = new
            return


@njit(cache=True, inline="always")
def quad(tv, tn, t, e):
    """The quadrilateral around the edge opposite corner e of t (t must have a neighbour u there).

    Returns ``u, a, b, c, d, n_ab, n_ca, n_bd, n_dc``: t = (a, b, c), u holds b, c and d, and
    ``n_xy`` is the triangle across the outer edge x-y (-1 on the hull).
    """
    u = tn[t, e]
    a = tv[t, e]
    b = tv[t, (e + 1) % 3]
    c = tv[t, (e + 2) % 3]
    d = tv[u, _corner_of(tv, u, t)]
    jb = 0
    jc = 0
    for k in range(3):
        if tv[u, k] == b:
            jb = k
        elif tv[u, k] == c:
            jc = k
    return u, a, b, c, d, tn[t, (e + 2) % 3], tn[t, (e + 1) % 3], tn[u, jc], tn[u, jb]


@njit(cache=True)
def flip_gain(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, t, e):
    """Evaluate flipping the edge opposite corner e of triangle t.

    Returns
    -------
    gain : float
        SSE before minus after (positive: the flip helps); -inf when the edge is on the hull
        or its quadrilateral is not strictly convex.
    s1, s2 : float
        SSE of the two new triangles (a, b, d) and (a, d, c).
    """
    if tn[t, e] < 0:
        return -np.inf, 0.0, 0.0
    u, a, b, c, d, n_ab, n_ca, n_bd, n_dc = quad(tv, tn, t, e)
    # Strictly convex quad a, b, d, c  <=>  both new triangles counter-clockwise.
    if _orient(vr, vc, a, b, d) <= 0 or _orient(vr, vc, a, d, c) <= 0:
        return -np.inf, 0.0, 0.0
    # New triangle (a, b, d): edge opposite a is b-d, opposite b is d-a (interior), opposite d
    # is a-b. New triangle (a, d, c): opposite a is d-c, opposite d is c-a, opposite c is a-d.
    s1, _ = tri_sse(z, valid, vmap, vr, vc, vz, a, b, d, n_bd < 0, False, n_ab < 0)
    s2, _ = tri_sse(z, valid, vmap, vr, vc, vz, a, d, c, n_dc < 0, n_ca < 0, False)
    return t_sse[t] + t_sse[u] - (s1 + s2), s1, s2


@njit(cache=True, inline="always")
def flip_edge(tv, tn, t, e):
    """Flip the edge opposite corner e of t in (m, 3) triangle arrays (the caller checked
    convexity): t becomes (a, b, d), its neighbour u becomes (a, d, c), for the flip
    optimizer here and the model search's (:mod:`surfopt.engine.model`). Returns
    ``(u, a, b, c, d)``."""
    u, a, b, c, d, n_ab, n_ca, n_bd, n_dc = quad(tv, tn, t, e)
    tv[t, 0], tv[t, 1], tv[t, 2] = a, b, d
    tn[t, 0], tn[t, 1], tn[t, 2] = n_bd, u, n_ab
    tv[u, 0], tv[u, 1], tv[u, 2] = a, d, c
    tn[u, 0], tn[u, 1], tn[u, 2] = n_dc, n_ca, t
    _set_nbr(tv, tn, n_bd, u, t)  # b-d used to border u, now borders t
    _set_nbr(tv, tn, n_ca, t, u)  # c-a used to border t, now borders u
    return u, a, b, c, d


@njit(cache=True, inline="always")
def push_outer(tn, t, u, stack, top, in_stack):
    """After flipping t's edge into (t, u) = ((a, b, d), (a, d, c)), push the quad's four
    outer edges (t's 0 and 2, u's 0 and 1) not on the hull and not yet stacked; returns the
    new stack top."""
    for tt, ee in ((t, 0), (t, 2), (u, 0), (u, 1)):
        if tn[tt, ee] < 0:
            continue
        cd = 3 * tt + ee
        if not in_stack[cd]:
            in_stack[cd] = 1
            stack[top] = cd
            top += 1
    return top


@njit(cache=True, inline="always")
def pop_edge(stack, top, in_stack):
    """Take the top ``3 t + e`` code off the edge stack; returns ``(top, t, e)``."""
    top -= 1
    code = stack[top]
    in_stack[code] = 0
    return top, code // 3, code % 3


# ---------------------------------------------------------------- the same on a cylinder


@njit(cache=True, _nrt=False, inline="always")
def _near(x, c, W):
    """The unwrapped column of real column c nearest x (within W/2)."""
    half = W // 2
    return x + (c - x % W + half) % W - half


@njit(cache=True)
def ptri_sse(z3, valid3, vr, vc, vz, a, b, c, h0, h1, h2, W):
    """SSE of the cylinder's grid points triangle (a, b, c) owns (corners excluded).

    ``z3, valid3``: the grid tiled three times (H, 3W); ``h0, h1, h2``: whether the edge
    opposite corner a, b, c is on the hull (the convention of :mod:`surfopt.engine.fixed`).
    The triangle is walked in its minimal unwrap from a, shifted by +W; one that is not
    counter-clockwise there owns nothing.
    """
    x0 = vc[a] + W
    x1 = _near(x0, vc[b], W)
    x2 = _near(x0, vc[c], W)
    y0, y1, y2 = vr[a], vr[b], vr[c]
    if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) <= 0:
        return 0.0
    i0 = owns_edge(h2, x1 - x0, y1 - y0)
    i1 = owns_edge(h0, x2 - x1, y2 - y1)
    i2 = owns_edge(h1, x0 - x2, y0 - y2)
    s, _, _, _, _ = tri_sum(
        z3, valid3, x0, y0, vz[a], x1, y1, vz[b], x2, y2, vz[c], i0, i1, i2,
        np.empty((0, 0)), False,
    )  # fmt: skip
    return s


@njit(cache=True)
def pflip_gain(z3, valid3, vr, vc, vz, tv, tn, t_sse, t, e, W):
    """:func:`flip_gain` on a full-turn cylinder (W columns, θ periodic).

    The quad a, b, d, c is placed in t's unwrap; d (a corner of the neighbour u) is placed
    next to b, across the shared edge b-c (an edge spans less than half the turn, so that is
    its place in u). Returns ``(gain, s1, s2)``; gain -inf when the edge is on the hull, the
    quad is not strictly convex, or a new triangle would span half the turn.
    """
    if tn[t, e] < 0:
        return -np.inf, 0.0, 0.0
    u, a, b, c, d, n_ab, n_ca, n_bd, n_dc = quad(tv, tn, t, e)
    xa = vc[a] + W
    xb = _near(xa, vc[b], W)
    xc = _near(xa, vc[c], W)
    xd = _near(xb, vc[d], W)
    ya, yb, yc, yd = vr[a], vr[b], vr[c], vr[d]
    if (xb - xa) * (yd - ya) - (xd - xa) * (yb - ya) <= 0:
        return -np.inf, 0.0, 0.0
    if (xd - xa) * (yc - ya) - (xc - xa) * (yd - ya) <= 0:
        return -np.inf, 0.0, 0.0
    for p, q, r in ((xa, xb, xd), (xa, xd, xc)):
        if 2 * (max(p, max(q, r)) - min(p, min(q, r))) >= W:
            return -np.inf, 0.0, 0.0
    s1 = ptri_sse(z3, valid3, vr, vc, vz, a, b, d, n_bd < 0, False, n_ab < 0, W)
    s2 = ptri_sse(z3, valid3, vr, vc, vz, a, d, c, n_dc < 0, n_ca < 0, False, W)
    return t_sse[t] + t_sse[u] - (s1 + s2), s1, s2


# ----------------------------------------------------------------


@njit(cache=True)
def do_flip(tv, tn, t_sse, t, e, s1, s2):
    """:func:`flip_edge` with the two new triangles' SSE stored. Returns u."""
    u, _, _, _, _ = flip_edge(tv, tn, t, e)
    t_sse[t] = s1
    t_sse[u] = s2
    return u


@njit(cache=True)
def lop(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, rtol, max_flips, stack, in_stack, W):
    """Dyn-Levin-Rippa local optimisation: flip edges while a flip lowers the SSE.

    A flip is taken when it lowers the SSE of its quad by more than ``rtol`` times the quad's
    SSE (plus 1e-12 of the total, so rounding can never make flips cycle). Edges are kept in a
    stack (each once, by (triangle, corner)); after a flip the four outer edges of the quad are
    pushed again.

    Parameters
    ----------
    z, valid, vmap, vr, vc, vz
        As :func:`surfopt.engine.fixed.tri_sse`; on a cylinder (``W > 0``) ``z, valid`` are
        the grid tiled three times and ``vmap`` is unused.
    tv, tn : ndarray of shape (m, 3), int64
        In/out: the triangulation.
    t_sse : ndarray of shape (m,), float64
        In/out: per-triangle SSE under the same heights ``vz``.
    rtol : float
    max_flips : int
    stack : ndarray of shape (3 m,), int64
        Work space; its first entries (``stack[:k]``, k passed as ``in_stack.sum()``) hold
        ``3 t + e`` codes of the edges to examine, and ``in_stack`` (3 m,) uint8 marks them.
    W : int
        0 on a plane; on a full-turn cylinder its W columns (flips judged by
        :func:`pflip_gain`).

    Returns
    -------
    flips : int
    """
    m = tv.shape[0]
    top = 0
    for i in range(3 * m):
        if in_stack[i]:
            stack[top] = i
            top += 1
    total = 0.0
    for t in range(m):
        total += t_sse[t]
    floor = 1e-12 * total + 1e-300
    flips = 0
    while top > 0 and flips < max_flips:
        top, t, e = pop_edge(stack, top, in_stack)
        u = tn[t, e]
        if u < 0:
            continue
        if W > 0:
            gain, s1, s2 = pflip_gain(z, valid, vr, vc, vz, tv, tn, t_sse, t, e, W)
        else:
            gain, s1, s2 = flip_gain(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, t, e)
        if gain <= rtol * (t_sse[t] + t_sse[u]) + floor:
            continue
        do_flip(tv, tn, t_sse, t, e, s1, s2)
        flips += 1
        top = push_outer(tn, t, u, stack, top, in_stack)
    return flips


def oriented(surface, vertices_rc, triangles):
    """Vertex rows/columns, counter-clockwise triangles and the grid-cell -> vertex map.

    The set-up both the flip optimizer and the least-squares solve start from.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int
    triangles : ndarray of shape (m, 3), int
        Any orientation.

    Returns
    -------
    vr, vc : ndarray of shape (n,), int64
    tris : ndarray of shape (m, 3), int64
        A copy, clockwise triangles turned.
    area : ndarray of shape (m,), int64
        Twice the signed area of each triangle as given (negative: it was turned).
    vmap : ndarray of shape (H, W), int64
        Vertex index at each selected cell, -1 elsewhere.
    """
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3).copy()
    vr, vc = v[:, 0].copy(), v[:, 1].copy()
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    area = (vc[b] - vc[a]) * (vr[c] - vr[a]) - (vc[c] - vc[a]) * (vr[b] - vr[a])
    cw = area < 0
    tris[cw] = tris[cw][:, [0, 2, 1]]
    vmap = np.full(surface.shape, -1, dtype=np.int64)
    vmap[vr, vc] = np.arange(len(v))
    return vr, vc, tris, area, vmap


class Ddt:
    """A triangulation of fixed vertices whose edges are flipped to lower Eq. (1).

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int
        Distinct grid points, the vertices.
    triangles : ndarray of shape (m, 3), int
        Any planar triangulation of those vertices, either orientation (turned to
        counter-clockwise).
    vertices_z : ndarray of shape (n,), float64, optional
        Vertex heights (default: the grid's).

    Examples
    --------
    >>> import numpy as np
    >>> from surfopt import GridSurface
    >>> from surfopt.evaluation.eq1 import delaunay, evaluate
    >>> s = GridSurface.from_array(np.random.default_rng(1).random((30, 30)).cumsum(0))
    >>> v = np.array([[0, 0], [0, 29], [29, 0], [29, 29], [10, 12], [20, 5], [15, 22]])
    >>> d = Ddt(s, v, delaunay(v))
    >>> before = d.sse()
    >>> flips = d.optimize()
    >>> bool(d.sse() <= before), bool(np.isclose(d.sse(), evaluate(s, v, d.triangles()).sse))
    (True, True)
    """

    def __init__(self, surface, vertices_rc, triangles, vertices_z=None):
        if len(np.asarray(triangles).reshape(-1, 3)) == 0:
            raise ParameterError("triangles: none given")
        self.surface = surface
        self.vr, self.vc, self.tv, area, self.vmap = oriented(surface, vertices_rc, triangles)
        if (area == 0).any():
            raise ParameterError("triangles: some have zero area")
        self.tn = adjacency(self.tv)
        self.set_heights(vertices_z)

    def set_heights(self, vertices_z=None) -> None:
        """Use other vertex heights (default: the grid's) and re-measure every triangle."""
        s = self.surface
        if vertices_z is None:
            vz = s.z[self.vr, self.vc].copy()
        else:
            vz = np.asarray(vertices_z, dtype=np.float64).reshape(-1).copy()
            if vz.shape != self.vr.shape or not np.isfinite(vz).all():
                raise ParameterError(f"vertices_z: must hold {len(self.vr)} finite heights")
        self.vz = vz
        self.t_sse = self._measure(vz)

    def _measure(self, vz) -> np.ndarray:
        """(m,) each triangle's SSE under heights ``vz``."""
        s = self.surface
        return all_tri_sse(s.z, s.valid, self.vmap, self.vr, self.vc, vz, self.tv, self.tn < 0)[0]

    def vertex_sse(self) -> float:
        """The vertex points' share of Eq. (1): 0 with grid heights."""
        s = self.surface
        ok = s.valid[self.vr, self.vc]
        d = s.z[self.vr[ok], self.vc[ok]] - self.vz[ok]
        return float(d @ d)

    def sse(self) -> float:
        """Eq. (1) of the current triangulation and heights."""
        return float(self.t_sse.sum()) + self.vertex_sse()

    def triangles(self) -> np.ndarray:
        """(m, 3) int64, counter-clockwise in (col, row)."""
        return self.tv.copy()

    def hull_mask(self) -> np.ndarray:
        """(m, 3) bool: edge opposite corner e of triangle t is on the hull."""
        return self.tn < 0

    def optimize(self, rtol: float = 1e-9, max_flips: int | None = None, edges=None) -> int:
        """Flip edges (LOP) until no flip lowers the SSE; returns the number of flips.

        Parameters
        ----------
        rtol : float
            A flip must lower its quad's SSE by more than this share.
        max_flips : int, optional
            Stop after this many flips (default: 50 per triangle, a bound never reached in
            practice; LOP terminates anyway since every flip lowers the SSE).
        edges : ndarray of shape (k,), int64, optional
            Codes ``3 t + e`` to start from (default: every interior edge).
        """
        m = len(self.tv)
        in_stack = np.zeros(3 * m, dtype=np.uint8)
        if edges is None:
            in_stack[:] = (self.tn.reshape(-1) >= 0).astype(np.uint8)
        else:
            in_stack[np.asarray(edges, dtype=np.int64)] = 1
        stack = np.empty(3 * m, dtype=np.int64)
        z, valid, W = self._grid()
        cap = 50 * m if max_flips is None else int(max_flips)
        return int(
            lop(
                z,
                valid,
                self.vmap,
                self.vr,
                self.vc,
                self.vz,
                self.tv,
                self.tn,
                self.t_sse,
                float(rtol),
                cap,
                stack,
                in_stack,
                W,
            )
        )

    def _grid(self):
        """The grid the flips are measured on, and its period (0: a plane)."""
        return self.surface.z, self.surface.valid, 0


def ddt(surface, vertices_rc, triangles, vertices_z=None, *, rtol: float = 1e-9):
    """Data-dependent triangulation of ``vertices_rc``, started from ``triangles``.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int
    triangles : ndarray of shape (m, 3), int
        Starting triangulation (e.g. :func:`surfopt.evaluation.eq1.delaunay`).
    vertices_z : ndarray of shape (n,), optional
        Vertex heights the SSE is judged with (default: the grid's).
    rtol : float
        Minimum relative gain of a flip.

    Returns
    -------
    triangles : ndarray of shape (m, 3), int64
        Counter-clockwise; same vertex set, same hull, SSE never above the start's.
    flips : int
    """
    d = Ddt(surface, vertices_rc, triangles, vertices_z)
    flips = d.optimize(rtol)
    return d.triangles(), flips
