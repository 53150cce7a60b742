"""One evaluator for any triangle mesh over a grid: ours, greedy meshers and 3-D decimators alike.

Decimators move vertices off the grid, choose their heights and do not keep a height field, so
Eq. (1) on a Delaunay triangulation (:mod:`surfopt.evaluation.eq1`) cannot score them. This module
measures the vertical error of an arbitrary mesh at every valid grid point, with rules for what
a height field may lack:

Coverage
    Each triangle's (x, y) = (col, row) projection is rasterised over the grid
    (:func:`surfopt.engine._mesh_kernels.rasterize_mesh`). A grid point within ``tol`` grid units of a
    triangle is *covered* and takes that triangle's linearly interpolated height.
Overlaps (pessimistic)
    Where several triangles cover a point (a fold or overlap, not a shared edge or vertex:
    those are owned once by a top-left style fill rule), the point takes the height of the
    triangle that errs most there, and is counted in ``overlaps``.
Gaps (penalised)
    A valid grid point no triangle covers (a shrunken border, a hole) is counted in ``gaps``
    and gets the mesh height of the nearest covered grid point (Euclidean distance in grid
    units; the mesh extended outwards at constant height, as a renderer clamping to the
    border would show it). Its squared error is part of ``sse`` and also reported alone as
    ``gap_sse``. If nothing at all is covered, the nearest vertex's height is used.
Folds
    Triangles whose (x, y) orientation is opposite to the mesh's net orientation (the sign of
    the summed signed areas) are counted in ``folds``; triangles of zero (x, y) area in
    ``degenerate``.

For a mesh whose vertices are grid points and whose triangles tile the hull of the valid points
(every surfopt result), the figures are those of :func:`surfopt.evaluation.eq1.evaluate`: same SSE, same
max error, no gaps, no folds, no overlaps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine._mesh_kernels import rasterize_mesh
from ..exceptions import ParameterError
from ..grid import GridSurface

#: Grid units within which a point on a triangle's border counts as covered.
BORDER_TOL = 1e-9


@dataclass(frozen=True)
class MeshScore:
    """Vertical-error figures of one mesh over a grid.

    Attributes
    ----------
    sse : float
        Sum over all valid grid points of the squared vertical error, gap penalties included.
    rmse : float
        ``sqrt(sse / valid_points)``.
    max_error : float
        Largest absolute vertical error (gap points included).
    valid_points : int
    n_vertices : int
        Vertices the triangles use.
    n_triangles : int
    gaps : int
        Valid grid points no triangle covers.
    gap_sse : float
        The part of ``sse`` from gap points.
    folds : int
        Triangles oriented against the mesh's net (x, y) orientation.
    overlaps : int
        Valid grid points covered by more than one triangle.
    degenerate : int
        Triangles of zero (x, y) area.
    error_map : ndarray of shape (H, W), float64, or None
        Signed error ``z - mesh`` at valid points (gap points included), NaN elsewhere.
    gap_mask : ndarray of shape (H, W), bool, or None
        True at gap points (with ``error_map``).
    """

    sse: float
    rmse: float
    max_error: float
    valid_points: int
    n_vertices: int
    n_triangles: int
    gaps: int
    gap_sse: float
    folds: int
    overlaps: int
    degenerate: int
    error_map: np.ndarray | None = None
    gap_mask: np.ndarray | None = None

    def as_dict(self) -> dict:
        """The scalar figures, JSON-ready."""
        return {
            "sse": float(self.sse),
            "rmse": float(self.rmse),
            "max_error": float(self.max_error),
            "vertices": int(self.n_vertices),
            "triangles": int(self.n_triangles),
            "gaps": int(self.gaps),
            "gap_sse": float(self.gap_sse),
            "folds": int(self.folds),
            "overlaps": int(self.overlaps),
            "degenerate": int(self.degenerate),
        }


def mesh_heights(surface: GridSurface, vertices, triangles, *, tol: float = BORDER_TOL):
    """Rasterise a mesh's (x, y) projection over the grid.

    Parameters
    ----------
    surface : GridSurface
    vertices : ndarray of shape (k, 3), float64
        ``(x, y, z)`` = (col, row, height) in grid units and the surface's height units.
    triangles : ndarray of shape (m, 3), int64
    tol : float
        Border tolerance, grid units.

    Returns
    -------
    height : ndarray of shape (H, W), float64
        Mesh height at covered points, NaN elsewhere.
    count : ndarray of shape (H, W), int32
        Triangles owning each point (> 1: overlap).
    covered : ndarray of shape (H, W), bool
    n_degenerate : int
    """
    v, tris = _check_mesh(vertices, triangles)
    H, W = surface.shape
    height = np.full((H, W), np.nan)
    count = np.zeros((H, W), dtype=np.int32)
    closed = np.zeros((H, W), dtype=np.uint8)
    n_deg = rasterize_mesh(
        surface.z,
        surface.valid,
        v[:, 0].copy(),
        v[:, 1].copy(),
        v[:, 2].copy(),
        tris,
        float(tol),
        height,
        count,
        closed,
    )
    return height, count, closed.astype(bool), int(n_deg)


def score_mesh(
    surface: GridSurface, vertices, triangles, *, error_map: bool = False, tol: float = BORDER_TOL
) -> MeshScore:
    """Score a triangle mesh by its vertical error at every valid grid point.

    Parameters
    ----------
    surface : GridSurface
    vertices : array_like of shape (k, 3), float
        ``(x, y, z)`` = (col, row, height): grid units, the surface's height units. Vertices
        may lie anywhere, also off the grid or outside it.
    triangles : array_like of shape (m, 3), int
        Vertex indices, either orientation.
    error_map : bool
        Also return the signed error map and the gap mask.
    tol : float
        Border tolerance in grid units.

    Returns
    -------
    MeshScore

    Examples
    --------
    >>> s = GridSurface.from_array(np.add.outer(np.arange(3.0), np.arange(4.0)))  # a plane
    >>> v = [[0, 0, 0], [3, 0, 3], [0, 2, 2], [3, 2, 5]]
    >>> r = score_mesh(s, v, [[0, 1, 2], [1, 3, 2]])
    >>> r.sse, r.gaps, r.folds
    (0.0, 0, 0)
    """
    v, tris = _check_mesh(vertices, triangles)
    height, count, covered, n_deg = mesh_heights(surface, v, tris, tol=tol)
    valid = surface.valid
    gap_mask = valid & ~covered
    n_gaps = int(np.count_nonzero(gap_mask))
    if n_gaps:
        height = _fill_gaps(height, covered, gap_mask, v)
    resid = np.where(valid, surface.z - height, np.nan)
    d = resid[valid]
    sq = d * d
    total = float(sq.sum())
    gap_sse = float((resid[gap_mask] ** 2).sum()) if n_gaps else 0.0
    n_valid = surface.n_valid
    folds = _count_folds(v, tris)
    used = np.unique(tris).size if len(tris) else 0
    return MeshScore(
        sse=total,
        rmse=float(np.sqrt(total / n_valid)),
        max_error=float(np.abs(d).max(initial=0.0)),
        valid_points=n_valid,
        n_vertices=int(used),
        n_triangles=int(len(tris)),
        gaps=n_gaps,
        gap_sse=gap_sse,
        folds=folds,
        overlaps=int(np.count_nonzero(valid & (count > 1))),
        degenerate=n_deg,
        error_map=resid if error_map else None,
        gap_mask=gap_mask if error_map else None,
    )


def score_result(surface: GridSurface, result, *, error_map: bool = False) -> MeshScore:
    """:func:`score_mesh` of an optimizer's :class:`~surfopt.optimize.Result`.

    Vertex k sits at grid point ``result.vertices_rc[k]`` with the grid's height there (or
    ``result.vertices_z[k]``).
    """
    return score_mesh(
        surface, grid_vertices(surface, result), result.triangles, error_map=error_map
    )


def grid_vertices(surface: GridSurface, result) -> np.ndarray:
    """(n, 3) float64 ``(col, row, z)`` of a result's vertices (fractional with free
    positions, which always carry their heights)."""
    rc = np.asarray(result.vertices_rc, dtype=np.float64).reshape(-1, 2)
    z = result.vertices_z
    if z is None:
        ri = rc.astype(np.int64)
        z = surface.z[ri[:, 0], ri[:, 1]]
    return np.c_[rc[:, 1], rc[:, 0], np.asarray(z, dtype=np.float64)]


def _check_mesh(vertices, triangles) -> tuple[np.ndarray, np.ndarray]:
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise ParameterError(f"vertices: must have shape (k >= 3, 3), got {v.shape}")
    if not np.isfinite(v).all():
        raise ParameterError("vertices: must all be finite")
    t = np.asarray(triangles)
    if t.size == 0:
        raise ParameterError("triangles: the mesh has none")
    if t.ndim != 2 or t.shape[1] != 3 or not np.issubdtype(t.dtype, np.integer):
        raise ParameterError(f"triangles: must be an (m, 3) integer array, got {t.shape} {t.dtype}")
    t = t.astype(np.int64)
    if t.min() < 0 or t.max() >= len(v):
        raise ParameterError("triangles: index vertices that do not exist")
    return v, t


def _fill_gaps(height, covered, gap_mask, v) -> np.ndarray:
    """Give each gap point the mesh height of its nearest covered grid point."""
    height = height.copy()
    if covered.any():
        from scipy.ndimage import distance_transform_edt

        _, (ir, ic) = distance_transform_edt(~covered, return_indices=True)
        height[gap_mask] = height[ir[gap_mask], ic[gap_mask]]
    else:
        from scipy.spatial import cKDTree

        rr, cc = np.nonzero(gap_mask)
        _, nearest = cKDTree(v[:, :2]).query(np.c_[cc, rr])
        height[gap_mask] = v[nearest, 2]
    return height


def _count_folds(v: np.ndarray, tris: np.ndarray) -> int:
    p = v[tris][:, :, :2]
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    net = 1.0 if area2.sum() >= 0 else -1.0
    return int(np.count_nonzero(area2 * net < 0))
