"""Eq. (1) of a selection on a full-turn cylinder (θ periodic): the seam is part of the mesh.

The mesh of a vertex set is its Delaunay triangulation on the cylinder
(:func:`surfopt.engine.periodic.periodic_delaunay`); every valid grid point counts once
(:func:`surfopt.engine.periodic.periodic_rasterize`). :func:`surfopt.evaluation.eq1.evaluate` comes
here for every surface whose ``periodic`` is True, so ``surfopt.sse`` and the reports agree.
"""

from __future__ import annotations

import numpy as np

from ..engine.periodic import PeriodicTriangulationError, periodic_delaunay, periodic_rasterize
from ..exceptions import ParameterError
from ..grid import GridSurface


def periodic_triangles(surface: GridSurface, vertices_rc) -> np.ndarray:
    """The cylinder's Delaunay triangulation of ``vertices_rc`` (ParameterError if none)."""
    try:
        return periodic_delaunay(vertices_rc, surface.shape[1], surface.shape[0])
    except PeriodicTriangulationError as exc:
        raise ParameterError(str(exc)) from None


def lone_edges(tris: np.ndarray) -> np.ndarray:
    """``out[t, k]``: edge k (corner k -> k + 1) of t belongs to no other triangle, shape (m, 3).

    By vertex ids, whatever the orientation (a caller's triangles need not be consistent: the
    rasteriser's ``covered`` guard then still counts each point at most once).
    """
    m = len(tris)
    if m == 0:
        return np.zeros((0, 3), dtype=bool)
    ends = np.stack([tris, tris[:, [1, 2, 0]]], axis=2)  # (m, 3, 2): edge k's end points
    lo, hi = ends.min(axis=2), ends.max(axis=2)
    key = lo * (int(tris.max()) + 1) + hi
    _, inv, cnt = np.unique(key.ravel(), return_inverse=True, return_counts=True)
    return (cnt[inv] == 1).reshape(m, 3)


def evaluate_periodic(surface: GridSurface, v, triangles=None, *, vertices_z=None, error_map=False):
    """:func:`surfopt.evaluation.eq1.evaluate` on a periodic surface (same arguments, checked).

    Parameters
    ----------
    surface : GridSurface
        ``surface.periodic`` is True.
    v : ndarray of shape (n, 2), int64
        Checked (row, col) vertices.
    triangles : array_like of shape (m, 3), int, optional
        Periodic triangles (minimal unwrap); the cylinder's Delaunay triangulation by default.

    Returns
    -------
    Evaluation
    """
    from .eq1 import Evaluation

    if triangles is None:
        tris = periodic_triangles(surface, v)
    else:
        tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if len(tris) and (tris.min() < 0 or tris.max() >= len(v)):
            raise ParameterError("triangles index vertices that do not exist")
    if vertices_z is None:
        vz = surface.z[v[:, 0], v[:, 1]]
    else:
        vz = np.asarray(vertices_z, dtype=np.float64).reshape(-1)
        if vz.shape != (len(v),) or not np.isfinite(vz).all():
            raise ParameterError(f"vertices_z must hold {len(v)} finite heights")
    H, W = surface.shape
    covered = np.zeros((H, W), dtype=np.uint8)
    resid = np.full((H, W), np.nan) if error_map else np.empty((0, 0))
    hull = lone_edges(tris)
    per_tri, vertex_sse, max_abs = periodic_rasterize(
        surface.z, surface.valid, v[:, 0].copy(), v[:, 1].copy(), vz, tris, hull, resid, covered
    )
    total = float(per_tri.sum()) + vertex_sse
    uncovered = np.count_nonzero(surface.valid & (covered == 0))
    return Evaluation.of(
        surface, total, max_abs, per_tri, uncovered, resid if error_map else None, tris
    )
