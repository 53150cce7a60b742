"""Greedy insertion (Garland & Heckbert 1995): add the worst grid point until n vertices.

Start from the fixed points (the hull of the valid points), keep the Delaunay triangulation and
each triangle's candidate in a :class:`surfopt.engine.Tin`, and repeatedly insert the candidate
of the triangle with the highest priority. Each insertion re-rasterises only the triangles it
creates, so a run costs O((N + n) log n) for N grid points, as in hmm / pydelatin / delatin.

Variants
--------
``max_error``
    Priority = the triangle's largest abs error; the inserted point is that worst point. This
    is exactly what hmm, pydelatin and delatin do.
``sse``
    Priority = the triangle's SSE (its share of Eq. (1)); the inserted point is still its
    worst point. The SSE a split can remove is bounded by, and on smooth error roughly
    proportional to, the triangle's SSE, so this orders triangles by the reduction to expect.
    We first tried the exact local gain (SSE minus the SSE of the 3-way split at the worst
    point) and rejected it: the worst point of a noisy patch is an outlier whose split makes
    the rest of the triangle worse, so large triangles starve and never get split (2.6x the
    SSE of ``max_error`` on a noisy synthetic 256x256 surface), and Delaunay flips made 29 %
    of its predicted gains wrong in sign on jacksboro. Ordering by SSE gives 0.85-0.97x the
    SSE of ``max_error`` on the same surfaces, at a larger max error.

Greedy honours the budget (:class:`~surfopt.optimize.budget.Termination`; one insertion is
one evaluation): it inserts in chunks (about 1/24 of the points, at most ``CHUNK`` at a time)
and checks the budget between chunks. When the budget ends first it still returns exactly
``n`` points, by the cheap rule of :func:`surfopt.optimize.fill.top_up`: the missing points
are the free valid points of largest absolute error on the mesh reached, in one batch
(``info["topped_up"]`` says how many; ``info["stopped_by"]`` why). The optional
``max_error`` threshold stops once no valid point errs by more, returning fewer than ``n``
points (``stopped_by = "target"``).
"""

from __future__ import annotations

import time

import numpy as np

from ..engine import Tin
from ..exceptions import ParameterError
from ..grid import GridSurface
from .fill import top_up
from .problem import Problem, Result, non_negative
from .registry import register

VARIANTS = ("max_error", "sse")
CHECKPOINTS = 24
#: Most insertions between two budget checks (a fraction of a second of work).
CHUNK = 20_000


def _check_options(variant, max_error):
    if variant not in VARIANTS:
        raise ParameterError(f"variant: must be one of {', '.join(VARIANTS)}, got {variant!r}")
    return non_negative(max_error, "max_error")


def run_greedy(
    problem: Problem,
    variant: str = "max_error",
    max_error=None,
    progress=None,
    termination=None,
    ties=None,
):
    """Greedy insertion on a :class:`Problem`, keeping the TIN.

    Parameters
    ----------
    problem : Problem
    variant : {"max_error", "sse"}
    max_error : float, optional
        Stop early once the largest abs error is at most this (in height units).
    progress : callable, optional
        ``progress(fraction, message)``.
    termination : Termination, optional
        Checked between chunks of insertions (each insertion spends one evaluation); the TIN
        may then hold fewer than ``n`` vertices.
    ties : {"sse", "max_error"}, optional
        Break cocircular ties by the data *during* insertion too (each Delaunay cell of
        cocircular vertices triangulated to the least SSE, or the least max abs error, after
        every insertion), and end with that triangulation. By default insertion keeps ties
        as they come (pydelatin's picks) and the TIN ends with the "max_error" triangulation
        with a ``max_error`` stop (so the bound met on the way holds on the mesh reported),
        else the "sse" one (the evaluator's). With "max_error" a threshold stop needs 3-5 %
        fewer points than pydelatin on Jacksboro and moon (benchmarks/bench_error_bound.py).

    Returns
    -------
    tin : surfopt.engine.Tin
        The final TIN (vertices in insertion order: fixed points first).
    history : list of [inserted, seconds, sse]
        At about 24 checkpoints, SSE summed from the TIN's per-triangle sums.
    """
    max_error = _check_options(variant, max_error)
    t0 = time.perf_counter()
    tin = Tin(
        problem.surface, problem.fixed, capacity=problem.n, variant=variant, canonical=ties or False
    )
    k0 = tin.n_vertices
    history = [[0, time.perf_counter() - t0, tin.sse()]]
    todo = problem.n - k0
    checkpoints = np.unique(np.round(np.linspace(k0, problem.n, CHECKPOINTS + 1)).astype(int))
    # Budget checks at the checkpoints and at least every CHUNK insertions between them.
    marks = np.unique(np.r_[checkpoints, np.arange(k0, problem.n, CHUNK)])
    marks = marks[marks > k0]
    marked = set(checkpoints.tolist())
    got = k0
    for m in marks.tolist():
        if termination is not None:
            m = min(m, got + termination.left_evaluations())
            if m <= got or termination.done():
                termination.done()  # names the budget that ended it
                break
        before = got
        got = tin.run(m, max_error)
        if termination is not None:
            termination.spend(got - before)
        if got in marked or got < m:
            history.append([got - k0, time.perf_counter() - t0, tin.sse()])
            if progress is not None and todo > 0:
                progress((got - k0) / todo, f"greedy: {got}/{problem.n} points")
        if got < m:  # threshold reached, or every valid point is a vertex
            break
    if history[-1][0] != got - k0:
        history.append([got - k0, time.perf_counter() - t0, tin.sse()])
    if termination is not None and termination.stopped_by is not None:
        return tin, history  # cut short by the budget: the caller completes the selection
    if max_error is None and tin.n_vertices < problem.n:
        raise ParameterError(
            f"n = {problem.n} exceeds the {tin.n_vertices} valid points the fixed points' hull covers"
        )
    # Insertion keeps cocircular ties as they come (pydelatin's picks); the mesh reported is the
    # vertex set's Delaunay triangulation that fits best (each cocircular cell triangulated to
    # the least SSE, or max error), so it is no worse than the ties greedy kept.
    tin.canonicalize(ties or ("sse" if max_error is None else "max_error"))
    history[-1][2] = tin.sse()
    return tin, history


def greedy_insert(surface_or_problem, n=None, variant="max_error", *, max_error=None):
    """Greedy insertion as a plain function, for seeding other optimizers.

    Parameters
    ----------
    surface_or_problem : GridSurface or Problem
        A surface (fixed points: the hull of its valid points) or a ready problem.
    n : int, optional
        Vertex budget (required with a surface; defaults to ``problem.n``).
    variant : {"max_error", "sse"}
    max_error : float, optional
        Stop early once no valid point errs by more than this.

    Returns
    -------
    vertices_rc : ndarray of shape (n, 2), int64
        Fixed points first, then the inserted points in insertion order.
    triangles : ndarray of shape (m, 3), int64
        The TIN's Delaunay triangulation, counter-clockwise in (col, row).
    sse : float
        Eq. (1) of that triangulation.

    Examples
    --------
    >>> import numpy as np
    >>> s = GridSurface.from_array(np.random.default_rng(0).random((20, 20)))
    >>> v, t, e = greedy_insert(s, 30)
    >>> v.shape, bool(e > 0)
    ((30, 2), True)
    """
    if isinstance(surface_or_problem, Problem):
        problem = surface_or_problem
        if n is not None and int(n) != problem.n:
            problem = Problem(problem.surface, n, problem.fixed)
    elif isinstance(surface_or_problem, GridSurface):
        if n is None:
            raise ParameterError("n: required when a surface is given")
        problem = Problem(surface_or_problem, n)
    else:
        raise ParameterError(
            f"surface_or_problem: expected a GridSurface or Problem, got {type(surface_or_problem).__name__}"
        )
    tin, _ = run_greedy(problem, variant, max_error)
    return tin.vertices_rc(), tin.triangles(), tin.sse()


@register("greedy", "greedy insertion of the worst point (Garland-Heckbert; variant=max_error|sse)")
def greedy(
    problem: Problem,
    *,
    rng,
    termination,
    progress=None,
    variant="max_error",
    max_error=None,
    ties=None,
):
    """Registered method ``greedy``; deterministic, so ``rng`` is unused. One insertion is one
    evaluation; a budget that ends first is completed to ``n`` points by
    :func:`surfopt.optimize.fill.top_up` (see the module docstring). ``ties``: as
    :func:`run_greedy`."""
    if ties is not None and ties not in ("sse", "max_error"):
        raise ParameterError(f"ties: must be 'sse' or 'max_error', got {ties!r}")
    tin, history = run_greedy(problem, variant, max_error, progress, termination, ties)
    inserted = tin.n_vertices - len(problem.fixed)
    info = {"variant": variant}
    if ties is not None:
        info["ties"] = ties
    if max_error is not None:
        info["max_error"] = float(max_error)
        info["stopped_early"] = tin.n_vertices < problem.n
        if info["stopped_early"] and termination.stopped_by is None:
            termination.stop("target")
    if termination.stopped_by in (None, "target"):
        termination.stop("target" if info.get("stopped_early") else "completed")
        return Result(
            tin.vertices_rc(),
            tin.triangles(),
            history[-1][2],
            history=history,
            evaluations=inserted,
            info=info,
        )
    # The budget ended first: the largest-error points of the mesh reached make up n.
    W = problem.shape[1]
    v = tin.vertices_rc()
    flat, added = top_up(problem, v[:, 0] * W + v[:, 1], tin.triangles())
    info["topped_up"] = int(added)
    if "stopped_early" in info:
        info["stopped_early"] = False  # n points after all
    return Result(
        np.c_[flat // W, flat % W].astype(np.int64),
        None,
        np.nan,
        history=history,
        evaluations=inserted,
        info=info,
    )
