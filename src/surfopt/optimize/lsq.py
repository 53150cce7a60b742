"""Least-squares vertex heights for a fixed triangulation.

With the triangulation fixed, the mesh height at a grid point p in triangle (a, b, c) is
``w_a(p) h_a + w_b(p) h_b + w_c(p) h_c`` (barycentric weights), linear in the vertex heights h.
Eq. (1) is then a linear least-squares problem,

    minimise  sum over valid grid points p of (z_p - sum_k w_k(p) h_k)^2,

whose normal equations ``G h = b`` are sparse (G couples only vertices sharing a triangle) and
symmetric positive definite: every vertex on a valid cell contributes its own point, a unit row.
The blocks of G and b are summed per triangle by :func:`surfopt.engine._raster.tri_blocks`
(each grid point counted once, whatever the triangulation) and the system is solved by a sparse
LU factorisation (SuperLU via :func:`scipy.sparse.linalg.spsolve`): the graph of a planar
triangulation has small separators, so this is a few milliseconds for thousands of vertices.

The least-squares heights are the minimiser: Eq. (1) with them is never above Eq. (1) with the
grid's heights on the same triangulation. They are generally off the grid values (a vertex on a
ridge sinks, one in a valley rises, so the facets pass through the data rather than through a
few of its points).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from ..engine._raster import tri_blocks
from ..engine.ddt import adjacency, oriented
from ..exceptions import ParameterError
from ..grid import GridSurface


def normal_equations(surface: GridSurface, vertices_rc, triangles, hull=None):
    """The sparse normal equations of the least-squares heights.

    Parameters
    ----------
    surface : GridSurface
        On a full-turn cylinder (``surface.periodic``) the triangles are periodic (each in its
        minimal unwrap, :func:`surfopt.engine.periodic.unwrap_columns`) and every grid point of
        the cylinder counts once, by the periodic rasteriser's rule
        (:func:`surfopt.engine.periodic.raster.periodic_tri_blocks`).
    vertices_rc : ndarray of shape (n, 2), int
        Distinct grid points.
    triangles : ndarray of shape (m, 3), int
        A planar (or periodic) triangulation of them, counter-clockwise in (col, row)
        (clockwise ones are turned).
    hull : ndarray of shape (m, 3), bool, optional
        Which edges are on the hull: ``hull[t, k]`` for the edge opposite corner k (computed
        from the triangles when not given).

    Returns
    -------
    G : scipy.sparse.csc_matrix of shape (n, n)
    b : ndarray of shape (n,), float64
    zz : float
        Sum of z^2 over the valid points, so that Eq. (1) = ``zz - 2 b.h + h.G h``.
    """
    if surface.periodic:
        return _assemble(
            surface, vertices_rc, *_periodic_blocks(surface, vertices_rc, triangles, hull)
        )
    vr, vc, tris, area, vmap = oriented(surface, vertices_rc, triangles)
    cw = area < 0
    if hull is None:
        hull = adjacency(tris) < 0
    elif cw.any():
        hull = np.asarray(hull).copy()
        hull[cw] = hull[cw][:, [0, 2, 1]]
    m = len(tris)
    Gt = np.empty((m, 3, 3))
    bt = np.empty((m, 3))
    # tri_blocks indexes edge k (corner k -> k + 1); ``hull`` the edge opposite each corner.
    own = np.ascontiguousarray(np.asarray(hull, bool)[:, [2, 0, 1]])
    tri_blocks(surface.z, surface.valid, vr, vc, tris, own, Gt, bt)
    return _assemble(surface, vertices_rc, tris, Gt, bt)


def _periodic_blocks(surface: GridSurface, vertices_rc, triangles, hull):
    """:func:`normal_equations`' per-triangle blocks on a cylinder: (tris, Gt, bt)."""
    from ..engine.periodic.raster import periodic_tri_blocks
    from ..evaluation.periodic import lone_edges

    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    # The rasteriser's flags are per edge k (corner k -> k + 1), the edge opposite corner k + 2.
    own = lone_edges(tris) if hull is None else np.asarray(hull, bool)[:, [2, 0, 1]]
    return periodic_tri_blocks(surface.z, surface.valid, v[:, 0].copy(), v[:, 1].copy(), tris, own)


def _assemble(surface: GridSurface, vertices_rc, tris, Gt, bt):
    """Scatter per-triangle blocks (m, 3, 3), (m, 3) into the system, plus one unit row per
    vertex on a valid cell (its own point); returns (G, b, zz)."""
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    vr, vc = v[:, 0], v[:, 1]
    n = len(vr)
    on_valid = surface.valid[vr, vc]
    rows = np.concatenate([np.repeat(tris, 3, axis=1).ravel(), np.flatnonzero(on_valid)])
    cols = np.concatenate([np.tile(tris, (1, 3)).ravel(), np.flatnonzero(on_valid)])
    data = np.concatenate([Gt.ravel(), np.ones(int(on_valid.sum()))])
    G = sp.csc_matrix((data, (rows, cols)), shape=(n, n))
    bvec = np.bincount(tris.ravel(), weights=bt.ravel(), minlength=n)
    zv = np.where(on_valid, surface.z[vr, vc], 0.0)
    bvec = bvec + zv
    zz = float(np.square(surface.z[surface.valid]).sum())
    return G, bvec, zz


def lsq_heights(surface: GridSurface, vertices_rc, triangles, *, hull=None) -> np.ndarray:
    """Vertex heights minimising Eq. (1) on a fixed triangulation.

    Parameters
    ----------
    surface, vertices_rc, triangles, hull
        As :func:`normal_equations` (the triangles e.g. from
        :func:`surfopt.evaluation.eq1.delaunay`, or on a full-turn cylinder
        :func:`surfopt.evaluation.periodic.periodic_triangles`).

    Returns
    -------
    vertices_z : ndarray of shape (n,), float64
        In the surface's height units.

    Raises
    ------
    ParameterError
        When a vertex touches no valid grid point at all (on a no-data cell and alone in
        no-data triangles): its height is then not determined.

    Examples
    --------
    >>> import numpy as np
    >>> from surfopt import GridSurface
    >>> from surfopt.evaluation.eq1 import delaunay, evaluate
    >>> s = GridSurface.from_array(np.sin(np.arange(400.0).reshape(20, 20) / 7))
    >>> v = np.array([[0, 0], [0, 19], [19, 0], [19, 19], [8, 9], [12, 4]])
    >>> t = delaunay(v)
    >>> h = lsq_heights(s, v, t)
    >>> bool(evaluate(s, v, t, vertices_z=h).sse <= evaluate(s, v, t).sse)
    True
    """
    G, b, _ = normal_equations(surface, vertices_rc, triangles, hull)
    diag = G.diagonal()
    if (diag <= 0).any():
        raise ParameterError(
            f"vertices_rc: {int((diag <= 0).sum())} vertices touch no valid grid point; "
            "their least-squares height is undetermined"
        )
    h = spsolve(G, b)
    if not np.isfinite(h).all():  # singular in practice only for degenerate inputs
        raise ParameterError("the least-squares system is singular for this triangulation")
    return np.asarray(h, dtype=np.float64)
