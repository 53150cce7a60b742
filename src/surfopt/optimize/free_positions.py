"""Free vertex positions (beyond the paper): Eq. (1) of a mesh whose vertices are off the grid.

``optimize(..., positions="free")`` / ``--positions free`` lets the vertices leave the grid
points: :func:`surfopt.optimize.model_search.model_search` moves them over real positions with
their least-squares heights and DDT flips. The mesh stays a height field: exactly n vertices,
every triangle counter-clockwise in (col, row) with positive area, tiling the same hull (the
boundary vertices, on the hull's edge chain, stay on their grid points), and every vertex
within half a cell of a valid grid point.

Eq. (1) is then the sum over the valid grid points the hull covers of
``(z_p - mesh(p))^2``, mesh(p) the linear interpolation of the owning triangle. Each point is
counted once, by the ownership rule of :mod:`surfopt.engine._model`: a point at a
boundary vertex is that vertex's own term; a point on a hull edge belongs to the edge's
triangle; any other point to the triangle containing it nudged by (eps, eps^2) in
(x, y) = (col, row) (on an interior edge exactly one of its two triangles claims it). On grid
vertices this is :func:`surfopt.evaluation.eq1.evaluate`'s Eq. (1), and for any mesh it is what
:func:`surfopt.evaluation.meshscore.score_mesh` measures (that one owns edge points by its own
fill rule; interpolation is continuous, so the sum is the same).
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from .model_search import ModelMesh

__all__ = ["evaluate_free", "free_mesh"]


def free_mesh(surface, vertices_rc, triangles, vertices_z) -> ModelMesh:
    """The :class:`~surfopt.optimize.model_search.ModelMesh` of a free-position mesh, checked.

    Raises
    ------
    ParameterError
        Triangles of both orientations (a fold), or points of the hull left uncovered.
    """
    v = np.asarray(vertices_rc, dtype=np.float64).reshape(-1, 2)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    x, y = v[:, 1], v[:, 0]
    ar = (x[t[:, 1]] - x[t[:, 0]]) * (y[t[:, 2]] - y[t[:, 0]]) - (x[t[:, 2]] - x[t[:, 0]]) * (
        y[t[:, 1]] - y[t[:, 0]]
    )
    if (ar > 0).any() and (ar < 0).any():
        raise ParameterError(f"triangles: {int(min((ar > 0).sum(), (ar < 0).sum()))} folded")
    return ModelMesh(surface, v, t, vertices_z)


def evaluate_free(surface, vertices_rc, triangles, vertices_z) -> float:
    """Eq. (1) of a mesh with real vertex positions and heights.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), float
        (row, col); vertices on the hull's boundary must be grid points.
    triangles : ndarray of shape (m, 3), int
        A fold-free planar triangulation of them (one orientation).
    vertices_z : ndarray of shape (n,), float

    Returns
    -------
    sse : float

    Examples
    --------
    >>> import numpy as np
    >>> from surfopt import GridSurface
    >>> s = GridSurface.from_array(np.add.outer(np.arange(5.0), np.arange(5.0)))
    >>> v = np.array([[0, 0], [0, 4], [4, 0], [4, 4], [1.5, 2.25]])
    >>> t = np.array([[0, 1, 4], [1, 3, 4], [3, 2, 4], [2, 0, 4]])
    >>> bool(evaluate_free(s, v, t, v.sum(1)) < 1e-20)  # a plane through the data
    True
    """
    return free_mesh(surface, vertices_rc, triangles, vertices_z).sse()


def evaluation_free(surface, vertices_rc, triangles, vertices_z, *, error_map=False):
    """:class:`surfopt.evaluation.eq1.Evaluation` of a free-position mesh (for reports).

    ``sse`` and ``per_triangle`` by the ownership rule above; ``max_error`` and the signed
    ``error_map`` (``z - mesh``) from :func:`surfopt.evaluation.meshscore.score_mesh` (the same
    interpolated heights). ``uncovered`` is 0: the mesh tiles the hull of the valid points.
    """
    from ..evaluation.eq1 import Evaluation
    from ..evaluation.meshscore import score_mesh

    mm = free_mesh(surface, vertices_rc, triangles, vertices_z)
    v = np.asarray(vertices_rc, dtype=np.float64).reshape(-1, 2)
    sc = score_mesh(
        surface, np.c_[v[:, 1], v[:, 0], np.asarray(vertices_z, float)], triangles,
        error_map=error_map,
    )  # fmt: skip
    sse = mm.sse()
    nv = int(surface.n_valid)
    return Evaluation(
        sse=sse, rmse=float(np.sqrt(sse / max(nv, 1))), max_error=float(sc.max_error),
        per_triangle=mm.t_sse.copy(), valid_points=nv, uncovered=int(sc.gaps),
        error_map=sc.error_map if error_map else None,
    )  # fmt: skip
