"""Data-dependent edge flips on a cylinder (θ periodic): :mod:`surfopt.engine.ddt` round the seam.

The state is that of :class:`surfopt.engine.ddt.Ddt` (``tv`` counter-clockwise vertex ids,
``tn`` the neighbour across the edge opposite each corner, ``t_sse`` each triangle's SSE), with
the triangles periodic: each is placed in its minimal unwrap (columns within W/2 of its first
corner's, :func:`surfopt.engine.periodic.unwrap_columns`) and walked on the grid tiled three
times (:func:`surfopt.engine.periodic.raster.tiled`), so each grid point of the cylinder is
owned once, as :func:`surfopt.engine.periodic.periodic_rasterize` owns it, and a flip's gain is
the exact change of the cylinder's Eq. (1).

A flip is taken only when the quadrilateral, placed round the shared edge (the neighbour's far
corner moved by the shared corner's shift, not by its own minimal unwrap), is strictly convex
and both new triangles span less than half the turn. The triangles then keep tiling the
cylinder once, each with an unambiguous minimal unwrap, the two boundary chains (hull edges)
never change, and the vertex set is the one given.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ...exceptions import ParameterError
from ..ddt import adjacency, do_flip, pop_edge, push_outer, quad
from ..raster import owns_edge, tri_sum
from .raster import tiled, unwrapped_ccw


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
def all_ptri_sse(z3, valid3, vr, vc, vz, tv, hull, W):
    """:func:`ptri_sse` of every triangle, (m,) float64."""
    m = tv.shape[0]
    out = np.zeros(m, dtype=np.float64)
    for t in range(m):
        out[t] = ptri_sse(
            z3, valid3, vr, vc, vz, tv[t, 0], tv[t, 1], tv[t, 2], hull[t, 0], hull[t, 1],
            hull[t, 2], W,
        )  # fmt: skip
    return out


@njit(cache=True)
def pflip_gain(z3, valid3, vr, vc, vz, tv, tn, t_sse, t, e, W):
    """:func:`surfopt.engine.ddt.flip_gain` on the cylinder.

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


@njit(cache=True)
def plop(z3, valid3, vr, vc, vz, tv, tn, t_sse, rtol, max_flips, stack, in_stack, W):
    """:func:`surfopt.engine.ddt.lop` (Dyn-Levin-Rippa flips while one lowers the SSE) on the
    cylinder, flips judged by :func:`pflip_gain`. Returns the number of flips."""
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
        gain, s1, s2 = pflip_gain(z3, valid3, vr, vc, vz, tv, tn, t_sse, t, e, W)
        if gain <= rtol * (t_sse[t] + t_sse[u]) + floor:
            continue
        do_flip(tv, tn, t_sse, t, e, s1, s2)
        flips += 1
        top = push_outer(tn, t, u, stack, top, in_stack)
    return flips


class PeriodicDdt:
    """:class:`surfopt.engine.ddt.Ddt` on a full-turn cylinder (same attributes and methods).

    Parameters
    ----------
    surface : GridSurface
        ``surface.periodic`` is True (W columns, one turn).
    vertices_rc : ndarray of shape (n, 2), int
        Distinct grid points, columns in [0, W).
    triangles : ndarray of shape (m, 3), int
        A periodic triangulation of them (e.g.
        :func:`surfopt.evaluation.periodic.periodic_triangles`), each triangle spanning less
        than half the turn; either orientation (turned to counter-clockwise in its unwrap).
    vertices_z : ndarray of shape (n,), float64, optional
        Vertex heights (default: the grid's).
    """

    def __init__(self, surface, vertices_rc, triangles, vertices_z=None):
        tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if len(tris) == 0:
            raise ParameterError("triangles: none given")
        self.surface = surface
        self.W = int(surface.shape[1])
        v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
        self.vr, self.vc = v[:, 0].copy(), v[:, 1].copy()
        no_hull = np.zeros(tris.shape, dtype=bool)
        self.tv, _, rows, cols = unwrapped_ccw(self.vr, self.vc, tris, no_hull, self.W)
        area = (cols[:, 1] - cols[:, 0]) * (rows[:, 2] - rows[:, 0]) - (cols[:, 2] - cols[:, 0]) * (
            rows[:, 1] - rows[:, 0]
        )
        if (area == 0).any():
            raise ParameterError("triangles: some have zero area")
        if (2 * (cols.max(axis=1) - cols.min(axis=1)) >= self.W).any():
            raise ParameterError("triangles: some span half the turn")
        self.tn = adjacency(self.tv)
        self.z3, self.valid3 = tiled(surface.z, surface.valid)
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
        self.t_sse = all_ptri_sse(
            self.z3, self.valid3, self.vr, self.vc, vz, self.tv, self.tn < 0, self.W
        )

    def vertex_sse(self) -> float:
        """The vertex points' share of Eq. (1): 0 with grid heights."""
        s = self.surface
        ok = s.valid[self.vr, self.vc]
        d = s.z[self.vr[ok], self.vc[ok]] - self.vz[ok]
        return float(d @ d)

    def sse(self) -> float:
        """Eq. (1) over the cylinder of the current triangulation and heights."""
        return float(self.t_sse.sum()) + self.vertex_sse()

    def triangles(self) -> np.ndarray:
        """(m, 3) int64, counter-clockwise in (col, row) in each triangle's minimal unwrap."""
        return self.tv.copy()

    def hull_mask(self) -> np.ndarray:
        """(m, 3) bool: edge opposite corner e of triangle t is on the boundary."""
        return self.tn < 0

    def optimize(self, rtol: float = 1e-9, max_flips: int | None = None, edges=None) -> int:
        """Flip edges (LOP) until no flip lowers the SSE; returns the number of flips.

        As :meth:`surfopt.engine.ddt.Ddt.optimize`.
        """
        m = len(self.tv)
        in_stack = np.zeros(3 * m, dtype=np.uint8)
        if edges is None:
            in_stack[:] = (self.tn.reshape(-1) >= 0).astype(np.uint8)
        else:
            in_stack[np.asarray(edges, dtype=np.int64)] = 1
        stack = np.empty(3 * m, dtype=np.int64)
        cap = 50 * m if max_flips is None else int(max_flips)
        return int(
            plop(
                self.z3,
                self.valid3,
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
                self.W,
            )  # fmt: skip
        )
