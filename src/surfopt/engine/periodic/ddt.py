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
never change, and the vertex set is the one given. The kernels (``all_ptri_sse``, the flips'
``pflip_gain``) are compiled in :mod:`surfopt.engine._ddt`.
"""

from __future__ import annotations

import numpy as np

from ...exceptions import ParameterError
from .._ddt import all_ptri_sse
from ..ddt import Ddt, adjacency
from .raster import tiled, unwrapped_ccw

__all__ = ["PeriodicDdt"]


class PeriodicDdt(Ddt):
    """:class:`surfopt.engine.ddt.Ddt` on a full-turn cylinder (same attributes and methods;
    the flips judged by :func:`surfopt.engine.ddt.pflip_gain`).

    Parameters
    ----------
    surface : GridSurface
        ``surface.periodic`` is True (W columns, one turn).
    vertices_rc : ndarray of shape (n, 2), int
        Distinct grid points, columns in [0, W).
    triangles : ndarray of shape (m, 3), int
        A periodic triangulation of them (e.g.
        :func:`surfopt.evaluation.periodic.periodic_triangles`), each triangle spanning less
        than half the turn; either orientation (turned to counter-clockwise in its unwrap),
        returned by :meth:`triangles` counter-clockwise in each triangle's minimal unwrap.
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
        self.vmap = np.empty((0, 0), dtype=np.int64)  # the flips on a cylinder need none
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

    def _measure(self, vz) -> np.ndarray:
        return all_ptri_sse(
            self.z3, self.valid3, self.vr, self.vc, vz, self.tv, self.tn < 0, self.W
        )

    def _grid(self):
        return self.z3, self.valid3, self.W
