"""The approximation error of the paper, Eq. (1), and the figures derived from it.

The mesh of a set of selected grid points is the 2-D Delaunay triangulation of those points in
the (col, row) plane. Grid points are often cocircular, so a point set has many; the one
measured (:func:`surfopt.engine.build`) triangulates each cell of four or more cocircular
vertices (the Delaunay subdivision is unique) to the least SSE over the grid points it covers,
so a vertex set has exactly one mesh and one SSE, the least of all its Delaunay triangulations. Its error is the sum, over every valid grid
point, of the squared difference between the grid height and the linear interpolation on the
triangle that owns the point (the rasteriser's rule, ``surfopt/engine/_span.pxd``: each point counted once; a vertex
owns its own point).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..engine import build, check_points, sse_all, state_hull, state_triangles
from ..engine._raster import rasterize
from ..engine.ddt import adjacency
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
    triangles : ndarray of shape (m, 3), int64, or None
        The triangles measured, aligned with ``per_triangle`` (indices into the vertices).
    """

    sse: float
    rmse: float
    max_error: float
    per_triangle: np.ndarray
    valid_points: int
    uncovered: int
    error_map: np.ndarray | None = None
    triangles: np.ndarray | None = None

    @classmethod
    def of(cls, surface, total, max_abs, per_tri, uncovered, resid, triangles):
        """The figures from a rasterisation's totals (``resid``: the error map, or None)."""
        n_valid = surface.n_valid
        return cls(
            sse=float(total),
            rmse=float(np.sqrt(total / n_valid)),
            max_error=float(max_abs),
            per_triangle=per_tri,
            valid_points=n_valid,
            uncovered=int(uncovered),
            error_map=resid,
            triangles=triangles,
        )


def delaunay(vertices_rc, surface=None, ties="sse") -> np.ndarray:
    """The Delaunay triangulation of grid points: the engine's, canonical tie-break.

    Grid points are often cocircular, so a Delaunay triangulation is not unique. Given the
    ``surface``, each cell of cocircular vertices is triangulated to fit it (``ties``: "sse",
    least SSE, the triangulation :func:`evaluate` and :func:`sse` measure; "max_error", least
    max abs error, then SSE); without one, ties are broken by a fixed per-cell perturbation
    (``surfopt/engine/_predicates.pxd``). Either way the same set gets the same triangles
    whatever the points' order.

    Parameters
    ----------
    vertices_rc : ndarray of shape (n, 2), int
        Distinct (row, col) grid points, not all on one line.
    surface : GridSurface, optional
    ties : {"sse", "max_error"}

    Returns
    -------
    triangles : ndarray of shape (m, 3), int64
        Indices into ``vertices_rc``, counter-clockwise in the (col, row) plane.
    """
    v = np.asarray(vertices_rc)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ParameterError(f"vertices_rc: must have shape (n >= 3, 2), got {v.shape}")
    v = v.astype(np.int64)
    if v.min() < 0:
        raise ParameterError("vertices_rc: points outside the grid (negative coordinates)")
    if surface is not None:
        pts = check_points(surface.shape, v, None, "vertices_rc")
        st, order = build(surface, pts, canonical=ties, name="vertices_rc", checked=True)
        return order[state_triangles(st)]
    shape = (int(v[:, 0].max()) + 1, int(v[:, 1].max()) + 1)
    st, order = build(_Shape(shape), v, name="vertices_rc")
    return order[state_triangles(st)]


def same_triangles(a, b) -> bool:
    """Whether two (m, 3) triangle arrays hold the same triangles, in any order and rotation."""
    a = np.sort(np.asarray(a, dtype=np.int64).reshape(-1, 3), axis=1)
    b = np.sort(np.asarray(b, dtype=np.int64).reshape(-1, 3), axis=1)
    if a.shape != b.shape:
        return False
    return bool((a[np.lexsort(a.T[::-1])] == b[np.lexsort(b.T[::-1])]).all())


class _Shape:
    """A stand-in surface for :func:`delaunay`, which has only points (geometry needs no z)."""

    def __init__(self, shape):
        self.shape = shape
        self.z = np.zeros(shape)
        self.valid = np.ones((1, 1), dtype=bool)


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
    v = check_points(
        surface.shape, vertices_rc, surface.valid if vertices_z is None else None, "vertices_rc"
    )
    if surface.periodic:  # a full-turn cylinder: the mesh and Eq. (1) wrap round the seam
        from .periodic import evaluate_periodic

        return evaluate_periodic(surface, v, triangles, vertices_z=vertices_z, error_map=error_map)
    if vertices_z is None:
        vz = surface.z[v[:, 0], v[:, 1]]
    else:
        vz = np.asarray(vertices_z, dtype=np.float64).reshape(-1)
        if vz.shape != (len(v),) or not np.isfinite(vz).all():
            raise ParameterError(f"vertices_z: must hold {len(v)} finite heights")
    if triangles is None:
        st, order = build(surface, v, name="vertices_rc", checked=True)
        tris = state_triangles(st)
        hull = state_hull(st)
        vr, vc, vz_in = st.vr, st.vc, vz[order]
        back = order
    else:
        tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if len(tris) and (tris.min() < 0 or tris.max() >= len(v)):
            raise ParameterError("triangles: index vertices that do not exist")
        vr, vc, vz_in = v[:, 0].copy(), v[:, 1].copy(), vz
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        cw = (vc[b] - vc[a]) * (vr[c] - vr[a]) - (vc[c] - vc[a]) * (vr[b] - vr[a]) < 0
        tris = tris.copy()
        tris[cw] = tris[cw][:, [0, 2, 1]]
        # hull[t, k]: edge k (corner k -> k + 1) has no triangle beyond; adjacency() indexes
        # the edge opposite each corner, i.e. edge k is its entry k + 2.
        hull = (adjacency(tris) < 0)[:, [2, 0, 1]] if len(tris) else np.zeros((0, 3), bool)
        back = None
    per_tri = np.empty(len(tris))
    resid = np.full(surface.shape, np.nan) if error_map else np.empty((0, 0))
    total, max_abs, owned = rasterize(
        surface.z, surface.valid, vr, vc, vz_in, tris, hull, per_tri, resid
    )
    # Each vertex a triangle uses owns its own point (error 0 with the grid's heights).
    used = np.zeros(len(v), dtype=bool)
    used[tris.ravel()] = True
    if back is not None:
        used = used[np.argsort(back)]
    on = used & surface.valid[v[:, 0], v[:, 1]]
    d = surface.z[v[on, 0], v[on, 1]] - vz[on]
    total = float(total) + float(d @ d)  # in triangle order, as sse() sums it
    if len(d):
        max_abs = max(float(max_abs), float(np.abs(d).max()))
        if error_map:
            resid[v[on, 0], v[on, 1]] = d
    uncovered = surface.n_valid - owned - int(on.sum())
    resid = resid if error_map else None
    tris = tris if back is None else back[tris]
    return Evaluation.of(surface, total, max_abs, per_tri, uncovered, resid, tris)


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

    Raises
    ------
    ParameterError
        When the triangulation leaves valid grid points uncovered (the points do not include
        the strict corners of the valid region's convex hull, :func:`surfopt.engine.hull.
        hull_points`; the four grid corners on a fully valid grid). Eq. (1) sums over every
        valid point: a sum over the covered ones only would look better than the truth, and
        no height is defined outside the mesh to account for the others.
    """
    v = check_points(surface.shape, vertices_rc, surface.valid, "vertices_rc")
    if surface.periodic:  # a full-turn cylinder: the cylinder's mesh (see evaluate)
        ev = evaluate(surface, v)
        _refuse_uncovered(surface, ev.uncovered)
        return ev.sse
    if not _covers_hull(surface, v):
        _refuse_uncovered(surface, evaluate(surface, v).uncovered)
    st, _ = build(surface, v, name="vertices_rc", checked=True)
    # As evaluate() sums it (the vertex points add exactly 0 with the grid's heights).
    return float(sse_all(st)) + 0.0


def _covers_hull(surface: GridSurface, v: np.ndarray) -> bool:
    """Whether the points ``v`` include every strict corner of the convex hull of the valid
    points: exactly when their triangulation covers every valid point (a corner of that hull
    is no convex combination of other valid points, so only itself covers it)."""
    from ..engine.hull import hull_points

    H, W = surface.shape
    corners = hull_points(surface.valid)
    have = np.zeros(H * W, dtype=bool)
    have[v[:, 0].astype(np.int64) * W + v[:, 1]] = True
    return bool(have[corners[:, 0] * W + corners[:, 1]].all())


def _refuse_uncovered(surface: GridSurface, uncovered: int) -> None:
    if uncovered > 0:
        raise ParameterError(
            f"vertices_rc: their triangulation leaves {uncovered} of the {surface.n_valid} "
            "valid grid points uncovered, and Eq. (1) is over every valid point; include the "
            "corners of the valid region's convex hull (surfopt.optimize.problem.hull_points("
            "surface.valid); the four grid corners on a grid without no-data)"
        )
