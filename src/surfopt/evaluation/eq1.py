"""The approximation error of the paper, Eq. (1), and the figures derived from it.

The mesh of a set of selected grid points is the 2-D Delaunay triangulation of those points in
the (col, row) plane. Its error is the sum, over every valid grid point, of the squared
difference between the grid height and the linear interpolation on the triangle that contains
the point, each point counted once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import Delaunay, QhullError

from .. import _kernels
from ..exceptions import ParameterError
from ..grid import GridSurface


@dataclass(frozen=True)
class Evaluation:
    """Error figures of one triangulated selection.

    Attributes
    ----------
    sse : float
        Eq. (1): sum of squared vertical errors over the covered valid grid points.
    rmse : float
        ``sqrt(sse / valid_points)``.
    max_error : float
        Largest absolute vertical error.
    per_triangle : ndarray of shape (m,), float64
        Each triangle's share of ``sse``.
    valid_points : int
        Valid grid points of the surface.
    uncovered : int
        Valid grid points that lie in no triangle (0 whenever the hull of the valid points is
        selected, as every surfopt method does).
    error_map : ndarray of shape (H, W), float64, or None
        Signed error ``z - mesh`` at valid covered points, NaN elsewhere (when asked for).
    """

    sse: float
    rmse: float
    max_error: float
    per_triangle: np.ndarray
    valid_points: int
    uncovered: int
    error_map: np.ndarray | None = None


def _as_vertices(surface: GridSurface, vertices_rc, *, need_valid: bool) -> np.ndarray:
    v = np.asarray(vertices_rc)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ParameterError(f"vertices_rc must have shape (n >= 3, 2), got {v.shape}")
    if not np.issubdtype(v.dtype, np.integer):
        if not np.all(np.asarray(v) == np.round(v)):
            raise ParameterError("vertices_rc must hold integer grid coordinates")
    v = v.astype(np.int64)
    H, W = surface.shape
    if v[:, 0].min() < 0 or v[:, 0].max() >= H or v[:, 1].min() < 0 or v[:, 1].max() >= W:
        raise ParameterError(f"vertices_rc has points outside the {H}x{W} grid")
    if need_valid and not surface.valid[v[:, 0], v[:, 1]].all():
        raise ParameterError("vertices_rc has points on no-data grid cells")
    return v


def delaunay(vertices_rc) -> np.ndarray:
    """2-D Delaunay triangulation of grid points, reproducible whatever their order.

    Grid points are often cocircular, so the triangulation is not unique. Qhull is given the
    points in row-major order, so the same set always gets the same triangles.

    Parameters
    ----------
    vertices_rc : ndarray of shape (n, 2), int
        Distinct (row, col) grid points, not all on one line.

    Returns
    -------
    triangles : ndarray of shape (m, 3), int64
        Indices into ``vertices_rc``, counter-clockwise in the (col, row) plane.
    """
    v = np.asarray(vertices_rc, dtype=np.int64)
    order = np.lexsort((v[:, 1], v[:, 0]))
    pts = v[order][:, ::-1].astype(np.float64)  # (x, y) = (col, row)
    if len(np.unique(v, axis=0)) != len(v):
        raise ParameterError("vertices_rc has repeated grid points")
    try:
        tri = Delaunay(pts)
    except QhullError as exc:
        raise ParameterError(
            "the selected points lie on one line; no triangle can be formed"
        ) from exc
    if len(tri.coplanar):
        raise ParameterError("Qhull dropped selected points from the triangulation")
    simp = tri.simplices.astype(np.int64)
    p = pts[simp]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    cw = area2 < 0
    simp[cw] = simp[cw][:, [0, 2, 1]]
    simp = simp[area2 != 0]
    return order[simp]


def evaluate(
    surface: GridSurface,
    vertices_rc,
    triangles=None,
    *,
    vertices_z=None,
    error_map: bool = False,
) -> Evaluation:
    """Eq. (1) and its companions for a selection of grid points.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : array_like of shape (n, 2), int
        Selected (row, col) grid points.
    triangles : array_like of shape (m, 3), int, optional
        The triangulation to measure; the Delaunay triangulation of ``vertices_rc`` by default.
    vertices_z : array_like of shape (n,), float, optional
        Vertex heights when they are not the grid's (least-squares heights, decimators). Then
        vertices may also sit on no-data cells.
    error_map : bool
        Also return the (H, W) map of signed errors.

    Returns
    -------
    Evaluation

    Examples
    --------
    >>> import numpy as np
    >>> s = GridSurface.from_array(np.add.outer(np.arange(4.0), np.arange(5.0)))  # a plane
    >>> evaluate(s, [[0, 0], [0, 4], [3, 0], [3, 4]]).sse
    0.0
    """
    v = _as_vertices(surface, vertices_rc, need_valid=vertices_z is None)
    if surface.periodic:  # a full-turn cylinder: the mesh and Eq. (1) wrap round the seam
        from .periodic import evaluate_periodic

        return evaluate_periodic(surface, v, triangles, vertices_z=vertices_z, error_map=error_map)
    if triangles is None:
        tris = delaunay(v)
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
    per_tri, max_abs = _kernels.rasterize_sse(
        surface.z, surface.valid, v[:, 0].copy(), v[:, 1].copy(), vz, tris, resid, covered
    )
    total = float(per_tri.sum())
    n_valid = surface.n_valid
    uncovered = int(np.count_nonzero(surface.valid & (covered == 0)))
    return Evaluation(
        sse=total,
        rmse=float(np.sqrt(total / n_valid)),
        max_error=float(max_abs),
        per_triangle=per_tri,
        valid_points=n_valid,
        uncovered=uncovered,
        error_map=resid if error_map else None,
    )


def sse(surface: GridSurface, vertices_rc) -> float:
    """Eq. (1) on the Delaunay triangulation of ``vertices_rc``.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : array_like of shape (n, 2), int
        Selected (row, col) grid points, in any order.

    Returns
    -------
    float
    """
    return evaluate(surface, vertices_rc).sse
