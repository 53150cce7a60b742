"""What a worker does with one tile: survey it (pass 1), then mesh it (pass 2).

Both read only their own window from the :class:`~surfopt.tiles.source.RasterSource`, so a
worker's memory is bounded by the tile, whatever the raster's size.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ParameterError
from ..grid import GridSurface
from .errors import ErrorSample
from .plan import TilePlan
from .source import RasterSource

#: Coarse grid points per expected vertex in the survey's greedy run.
SURVEY_POINTS_PER_VERTEX = 10
#: The survey's curve runs to this many times a tile's share by area.
SURVEY_REACH = 4.0


@dataclass
class SurveyTask:
    source: RasterSource
    plan: TilePlan
    ij: tuple[int, int]
    share: float  # expected extra vertices of this tile (its share of n by valid area)


@dataclass
class Survey:
    """Pass 1 of tile ``ij``: its hull, free points and a cheap SSE-vs-vertices curve."""

    ij: tuple[int, int]
    hull: np.ndarray  # (k, 2) global (row, col) of the hull of the tile's valid points
    degenerate: bool  # fewer than 3 valid points, or all on one line
    free_valid: int  # valid points off the shared sides
    curve_k: np.ndarray
    curve_e: np.ndarray


def survey_tile(task: SurveyTask) -> Survey:
    """Pass 1: the tile's valid hull and an SSE curve from greedy on a strided copy.

    The curve is that of greedy on every ``s``-th row and column, its SSE times ``s**2`` (each
    coarse point stands for ``s**2`` fine ones) at the same vertex count: about ``1/s**2`` of
    the cost of the real run, and it ranks rough tiles above smooth ones, which is all the
    allocation needs.
    """
    from ..optimize.greedy import run_greedy
    from ..optimize.problem import Problem, hull_points

    i, j = task.ij
    r0, r1, c0, c1 = task.plan.window(i, j)
    z, valid = task.source.read((r0, r1, c0, c1))
    free_valid = int(np.count_nonzero(valid & ~task.plan.line_mask(i, j)))
    hull = hull_points(valid) if valid.any() else np.zeros((0, 2), np.int64)
    degenerate = len(hull) < 3 or _collinear(hull)
    empty = np.zeros(1)
    if degenerate:
        return Survey(task.ij, hull + [r0, c0], True, free_valid, np.zeros(1), empty)
    share = max(1.0, task.share)
    s = int(np.clip(np.sqrt(valid.sum() / (SURVEY_POINTS_PER_VERTEX * share)), 1, 16))
    zc, vc = z[::s, ::s], valid[::s, ::s]
    k_curve = np.array([0.0])
    e_curve = np.array([0.0])
    ch = hull_points(vc) if vc.sum() >= 3 else np.zeros((0, 2), np.int64)
    if len(ch) >= 3 and not _collinear(ch):
        coarse = GridSurface(np.where(vc, zc, np.nan), vc.copy())
        reach = int(min(vc.sum() - len(ch), np.ceil(SURVEY_REACH * share) + 8))
        if reach > 0:
            _, hist = run_greedy(Problem(coarse, len(ch) + reach, ch))
            h = np.asarray(hist, dtype=np.float64)
            k_curve, e_curve = h[:, 0], h[:, 2] * s * s
    return Survey(task.ij, hull + [r0, c0], False, free_valid, k_curve, e_curve)


def _collinear(pts: np.ndarray) -> bool:
    if len(pts) < 3:
        return True
    d = pts[1:] - pts[0]
    return bool(np.all(d[:, 0] * d[0, 1] - d[:, 1] * d[0, 0] == 0))


@dataclass
class MeshTask:
    source: RasterSource
    plan: TilePlan
    ij: tuple[int, int]
    fixed: np.ndarray  # (k, 2) global (row, col): shared-side vertices and the tile's hull
    extra: int  # vertices to add beyond ``fixed``
    method: str = "greedy"
    seed: int | None = 0
    run: dict = field(default_factory=dict)  # other optimize() keywords
    #: Face cuts (:func:`surfopt.mesh.faces_to_keep`'s ``max_nodata`` and ``max_depth_jump``).
    cuts: dict = field(default_factory=dict)


@dataclass
class TileMesh:
    """Pass 2 of tile ``ij``: its triangulation, in global grid coordinates."""

    ij: tuple[int, int]
    vertices_rc: np.ndarray  # (n_t, 2) int64, global, row-major sorted
    vertices_z: np.ndarray  # (n_t,) float64 grid heights
    triangles: np.ndarray  # (m_t, 3) int64 into vertices_rc, counter-clockwise in (col, row)
    keep: np.ndarray  # (m_t,) bool: faces to export (not over no-data)
    sse: float  # Eq. (1) over the tile's valid points off its shared sides
    max_error: float
    uncovered: int
    seconds: float
    evaluations: int
    errors: ErrorSample  # |error| of the tile's valid points off its shared sides
    stopped_by: str | None = None


def tile_seed(seed, ij) -> int | None:
    """A tile's own seed, from the run's seed and the tile's index (not from the worker)."""
    if seed is None:
        return None
    return int(
        np.random.SeedSequence(int(seed), spawn_key=tuple(int(v) for v in ij)).generate_state(1)[0]
    )


def mesh_tile(task: MeshTask) -> TileMesh:
    """Pass 2: optimise the tile with its shared-side vertices fixed.

    Grid points on the shared sides that are not vertices are marked no data for the
    optimiser: they are measured along the border polyline instead (both tiles interpolate them
    there), and no method can then put a vertex on a shared side, which would leave a
    T-junction in the neighbour.
    """
    from ..evaluation.eq1 import evaluate
    from ..optimize import optimize
    from ..optimize.greedy import run_greedy
    from ..optimize.problem import Problem

    i, j = task.ij
    r0, r1, c0, c1 = task.plan.window(i, j)
    z, valid = task.source.read((r0, r1, c0, c1))
    fixed = np.asarray(task.fixed, dtype=np.int64).reshape(-1, 2) - [r0, c0]
    opt_valid = valid & ~task.plan.line_mask(i, j)
    opt_valid[fixed[:, 0], fixed[:, 1]] = True
    if not valid[fixed[:, 0], fixed[:, 1]].all():
        raise RuntimeError("a fixed point sits on no data")
    surface = GridSurface(np.where(opt_valid, z, np.nan), opt_valid)
    n = len(fixed) + int(task.extra)
    t0 = time.perf_counter()
    options = {k: v for k, v in task.run.items() if v is not None}
    if task.method == "greedy" and set(options) <= {"time_limit", "max_evaluations", "variant"}:
        # greedy ignores budgets; its TIN already knows the SSE and the worst error, so skip
        # optimize()'s re-evaluation (a full pass over the tile's points)
        tin, _ = run_greedy(Problem(surface, n, fixed), options.get("variant", "max_error"))
        v, tris = tin.vertices_rc(), tin.triangles()
        sse, max_error, uncovered = tin.sse(), tin.max_error(), 0
        evaluations = tin.n_vertices - len(fixed)
        error_map = evaluate(surface, v, tris, error_map=True).error_map
        stopped_by = "completed"  # what greedy's Result says
    else:
        result = optimize(
            surface,
            n,
            method=task.method,
            seed=tile_seed(task.seed, task.ij),
            fixed=fixed,
            **options,
        )
        v = np.asarray(result.vertices_rc, dtype=np.int64)
        W = surface.shape[1]
        if not np.isin(fixed[:, 0] * W + fixed[:, 1], v[:, 0] * W + v[:, 1]).all():
            raise ParameterError(
                f"--method {task.method} dropped the tile's fixed border points; tiles need a "
                "method that keeps them (greedy, ega, fga)"
            )
        # collinear fixed points along the sides: the engine's TIN keeps them all as vertices
        v, tris = tin_triangulation(surface, v)
        ev = evaluate(surface, v, tris, error_map=True)
        sse, max_error, uncovered = ev.sse, ev.max_error, ev.uncovered
        evaluations, error_map = result.evaluations, ev.error_map
        stopped_by = result.info.get("stopped_by")
    err = error_map[~task.plan.line_mask(i, j)]
    del error_map
    errors = ErrorSample.of(np.abs(err[np.isfinite(err)], out=None))
    del err
    if valid.all() and task.cuts.get("max_depth_jump") is None:
        keep = np.ones(len(tris), dtype=bool)  # a height tile: nothing to cut
    else:
        from ..mesh import faces_to_keep  # trimesh: only tiles with no data need it

        keep = faces_to_keep(GridSurface(z, valid), v, tris, **task.cuts)
    return TileMesh(
        task.ij,
        v + [r0, c0],
        z[v[:, 0], v[:, 1]].copy(),
        tris,
        np.asarray(keep, dtype=bool),
        float(sse),
        float(max_error),
        int(uncovered),
        time.perf_counter() - t0,
        int(evaluations),
        errors,
        stopped_by,
    )


def tin_triangulation(surface: GridSurface, vertices_rc: np.ndarray):
    """The engine's Delaunay triangulation of ``vertices_rc`` (all kept, even collinear ones on
    the hull), vertices row-major sorted."""
    from ..engine import Tin

    tin = Tin(surface, vertices_rc)
    v = tin.vertices_rc()
    t = tin.triangles()
    order = np.lexsort((v[:, 1], v[:, 0]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    if len(v) != len(vertices_rc):
        raise ParameterError("the TIN dropped vertices")
    return v[order], rank[t]
