"""Optimizers: choose n grid points of a surface so that their mesh has the least Eq. (1) error.

``optimize(surface, n, method=...)`` is the entry point; methods live in their own modules and
plug in through :mod:`surfopt.optimize.registry`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..evaluation.eq1 import evaluate, same_triangles
from ..exceptions import ParameterError
from ..grid import GridSurface
from . import registry
from .budget import Stall, Termination, final_reserve
from .problem import Problem, Result

DEFAULT_METHOD = "ega"

__all__ = [
    "DEFAULT_METHOD",
    "Problem",
    "Result",
    "Stall",
    "Termination",
    "finalize",
    "optimize",
]


def optimize(
    surface: GridSurface,
    n: int,
    method: str = DEFAULT_METHOD,
    seed: int | None = 0,
    time_limit: float | None = None,
    max_evaluations: int | None = None,
    generations: int | None = None,
    progress=None,
    fixed=None,
    triangulation: str = "delaunay",
    heights: str = "grid",
    in_loop=None,
    positions: str = "grid",
    **options,
) -> Result:
    """Select ``n`` grid points of ``surface`` with ``method``.

    Parameters
    ----------
    surface : GridSurface
    n : int
        Vertex budget (the hull of the valid points, four corners on a full grid, included).
    method : str
        A registered method: see ``surfopt.optimize.registry.names()``.
    seed : int, optional
        Seeds the ``numpy.random.Generator`` every random choice goes through.
    time_limit, max_evaluations, generations : optional
        Budgets (:class:`~surfopt.optimize.budget.Termination`); the method stops at the first
        reached and returns its best so far. With none, each method's default applies (the
        default ``ega`` stops when it has stalled, at most 5 s up to 5 M grid points and 1 s per
        million points above, 60 s at most: :func:`surfopt.optimize.budget.default_time_cap`).
        ``Result.info["stopped_by"]`` says why the run stopped.
    progress : callable, optional
        ``progress(fraction, message)``, called now and then.
    fixed : array_like of shape (k, 2), optional
        Points to keep (default: the hull vertices of the valid points).
    triangulation : {"delaunay", "ddt"}
        ``"ddt"``: after the method, flip edges to lower Eq. (1) (:mod:`surfopt.optimize.refine`).
    heights : {"grid", "lsq"}
        ``"lsq"``: after the method, least-squares vertex heights (``Result.vertices_z``).
    in_loop : None, bool or float
        Seconds of search under that richer model after the method (True: the rest of
        ``time_limit`` after the method's share, or 5 s).
    positions : {"grid", "free"}
        ``"free"`` (beyond the paper): vertices may leave the grid points, moved with their
        least-squares heights and DDT flips (:mod:`surfopt.optimize.model_search`);
        ``Result.vertices_rc`` is then fractional (row, col) and ``vertices_z`` set.
    **options
        Passed to the method; an option the method does not take is an error.

    Returns
    -------
    Result
        Vertices row-major sorted, triangles and SSE measured by :func:`surfopt.evaluation.eq1.evaluate`.

    Raises
    ------
    ParameterError
        A surface that is not a GridSurface, a bad budget, an unknown method or option.
    """
    from .refine import check_options, is_active, method_share, refine

    if not isinstance(surface, GridSurface):
        raise ParameterError(
            f"surface: expected a GridSurface, got {type(surface).__name__}; "
            "use GridSurface.from_array"
        )
    solve = registry.get(method)
    registry.check_options(method, options)
    check_options(triangulation, heights, in_loop, positions)
    Termination(time_limit, max_evaluations, generations)  # validate before any work
    share = method_share(triangulation, heights, in_loop, positions)
    problem = Problem(surface, n, fixed)
    if seed is not None and (
        isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0
    ):
        raise ParameterError(f"seed must be a non-negative whole number, got {seed!r}")
    rng = np.random.default_rng(seed)
    termination = Termination(time_limit, max_evaluations, generations)
    t0 = termination.start
    # With a search under the model after it, the method gets its share of the time limit.
    method_term = termination
    if share >= 1.0 and time_limit is not None:
        # The search ends early enough for the final evaluation to fit in the limit as well.
        method_term = Termination(
            time_limit - final_reserve(surface.z.size, time_limit), max_evaluations, generations
        )
        method_term.start = termination.start
    if share < 1.0 and time_limit is not None:
        method_term = Termination(
            max(time_limit * share - termination.elapsed(), 1e-3), max_evaluations, generations
        )
    if surface.periodic:  # a full-turn cylinder: the mesh wraps round the seam
        from .periodic import solve_periodic

        if check_options(triangulation, heights, in_loop, positions)[2] is not None:
            raise ParameterError(
                "--in-loop and --positions free do not handle a full-turn cylinder (θ periodic) "
                "yet; --triangulation ddt and --heights lsq do"
            )
        result = solve_periodic(
            problem, method, solve, rng=rng, termination=method_term, progress=progress, **options
        )
    else:
        result = solve(problem, rng=rng, termination=method_term, progress=progress, **options)
    stopped_by = result.info.get("stopped_by") or method_term.stopped_by or "completed"
    info = {**result.info, "stopped_by": stopped_by}
    result = dataclasses.replace(result, method=method, seed=seed, info=info)
    if is_active(triangulation, heights, in_loop, positions):
        result.seconds = time.perf_counter() - t0
        result = refine(
            problem,
            result,
            triangulation,
            heights,
            in_loop,
            positions=positions,
            termination=termination,
            rng=rng,
            progress=progress,
        )
    result.seconds = time.perf_counter() - t0
    return finalize(problem, result)


def finalize(problem: Problem, result: Result) -> Result:
    """Check a method's selection and measure it with the one evaluator.

    Sorts the vertices row-major (keeping ``triangles`` and ``vertices_z`` in step), triangulates
    them when the method gave no triangles, and sets ``sse``.

    Returns
    -------
    Result
        A new Result; ``result`` is left as it was.
    """
    if result.info.get("refine", {}).get("positions") == "free":
        return _finalize_free(problem, result)
    v = np.asarray(result.vertices_rc, dtype=np.int64).reshape(-1, 2)
    # A method may stop short of n when asked to (an error threshold was met first).
    if len(v) != problem.n and not (result.info.get("stopped_early") and 3 <= len(v) < problem.n):
        raise RuntimeError(f"{result.method} returned {len(v)} vertices, not {problem.n}")
    if len(np.unique(v, axis=0)) != len(v):
        raise RuntimeError(f"{result.method} returned repeated vertices")
    if not problem.surface.valid[v[:, 0], v[:, 1]].all():
        raise RuntimeError(f"{result.method} selected no-data cells")
    order = np.lexsort((v[:, 1], v[:, 0]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    v = v[order]
    vz = None if result.vertices_z is None else np.asarray(result.vertices_z, float)[order]
    # The vertex set's one triangulation, measured the one way, unless the method's mesh is
    # another triangulation (data-dependent flips).
    ev = evaluate(problem.surface, v, vertices_z=vz)
    if result.triangles is not None and len(result.triangles):
        tris = rank[np.asarray(result.triangles, dtype=np.int64)]
        if not same_triangles(tris, ev.triangles):
            ev = evaluate(problem.surface, v, tris, vertices_z=vz)
    history = [list(h) for h in result.history]
    if not history or history[-1][2] != ev.sse:
        history.append([int(result.evaluations), float(result.seconds), ev.sse])
    return dataclasses.replace(
        result,
        vertices_rc=v,
        triangles=ev.triangles,
        vertices_z=vz,
        sse=ev.sse,
        history=history,
        info=dict(result.info),
    )


def _finalize_free(problem: Problem, result: Result) -> Result:
    """:func:`finalize` for free vertex positions: same checks (exactly n distinct vertices,
    each on a valid cell's square, no fold), measured by the free-position evaluator."""
    from .free_positions import evaluate_free

    v = np.asarray(result.vertices_rc, dtype=np.float64).reshape(-1, 2)
    if len(v) != problem.n:
        raise RuntimeError(f"{result.method} returned {len(v)} vertices, not {problem.n}")
    if len(np.unique(v, axis=0)) != len(v):
        raise RuntimeError(f"{result.method} returned repeated vertices")
    ri = np.floor(v + 0.5).astype(np.int64)  # the nearest cell, halves up (as the search)
    if not problem.surface.valid[ri[:, 0], ri[:, 1]].all():
        raise RuntimeError(f"{result.method} placed vertices on no-data cells")
    order = np.lexsort((v[:, 1], v[:, 0]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    v = v[order]
    vz = np.asarray(result.vertices_z, float)[order]
    tris = rank[np.asarray(result.triangles, dtype=np.int64)]
    sse = evaluate_free(problem.surface, v, tris, vz)
    history = [list(h) for h in result.history]
    if not history or history[-1][2] != sse:
        history.append([int(result.evaluations), float(result.seconds), sse])
    return dataclasses.replace(
        result, vertices_rc=v, triangles=tris, vertices_z=vz, sse=sse, history=history,
        info=dict(result.info),
    )  # fmt: skip
