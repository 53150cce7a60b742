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
triangle's SSE under the order-free ownership rule of the rasteriser (`engine/_span.pxd`), so that
re-rasterising the two triangles of a quad gives the exact change a flip makes: the points of
the quad's outer edges keep their owner and their interpolated value, the points inside (the
diagonal included) are each counted once before and once after.

On a full-turn cylinder (:class:`surfopt.engine.periodic.ddt.PeriodicDdt`) the same loop
(:func:`lop` with the period ``W``) judges each flip by :func:`pflip_gain`: the triangles in
their minimal unwrap on the grid tiled three times (:func:`ptri_sse`).

The kernels (:func:`lop`, :func:`flip_gain`, :func:`do_flip`, :func:`pflip_gain`,
:func:`ptri_sse`) are compiled in :mod:`surfopt.engine._ddt`; the edge-flip topology they share
with the model search (:mod:`surfopt.engine._model`) is header-only in ``_flips.pxd``.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from ._ddt import do_flip, flip_gain, lop, pflip_gain, ptri_sse
from ._fixed import all_tri_sse

__all__ = [
    "Ddt",
    "adjacency",
    "ddt",
    "do_flip",
    "flip_gain",
    "lop",
    "oriented",
    "pflip_gain",
    "ptri_sse",
]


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
