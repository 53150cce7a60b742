"""Beyond the paper's model: data-dependent triangulation, least-squares heights, and a selection
optimised for them.

The paper scores a selection on its Delaunay triangulation with the grid's heights at the
vertices. Two relaxations keep the mesh a fold-free height field with exactly the selected
vertices, and lower Eq. (1) at the same n:

``triangulation="ddt"``
    Edge flips that lower the SSE (:mod:`surfopt.engine.ddt`, Dyn-Levin-Rippa), started from
    Delaunay.
``heights="lsq"``
    Vertex heights solving the least-squares problem on the triangulation
    (:mod:`surfopt.optimize.lsq`).

With both, flips and heights alternate (flips judged with the current heights, then heights
re-solved on the new triangulation) until a round gains less than :data:`ROUND_RTOL`; each step
can only lower Eq. (1), so the result is never worse than either alone from the same start.

``in_loop`` (seconds) also moves the selection under that model, instead of only polishing the
method's selection at the end; never worse than the polished start. With DDT flips the moves
are vertex relocations judged with local updates (:mod:`surfopt.optimize.model_search`: the
moved star re-rasterised, its height re-solved, its edges re-flipped: ~10^5 trials a second);
with least-squares heights on Delaunay alone, the exchanges of :mod:`surfopt.optimize.exchange`
(a full re-fit a trial).

``positions="free"`` (beyond the paper) then lets the vertices leave the grid points: the same
local search over real positions (:func:`surfopt.optimize.model_search.model_search`); it
implies DDT flips and least-squares heights. ``vertices_rc`` then holds fractional (row, col).

``refine(problem, result, ...)`` is applied by :func:`surfopt.optimize.optimize` after the
method when any of these options is set; method spec strings such as ``greedy+ddt+lsq+loop`` in
``surfopt compare`` map onto them (:func:`surfopt.optimize.spec.parse_spec`). The in-loop
exchanges are their own optimizer: :func:`surfopt.optimize.exchange.exchange_loop`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..engine.ddt import Ddt
from ..evaluation.eq1 import delaunay
from ..exceptions import ParameterError
from .budget import Termination
from .lsq import lsq_heights
from .problem import Problem, Result

TRIANGULATIONS = ("delaunay", "ddt")
HEIGHTS = ("grid", "lsq")
POSITIONS = ("grid", "free")
#: With a time limit and a model search after the method, the method's share of the limit, and
#: the grid-position search's share of the rest when positions are free (the rest goes to the
#: free search); measured on jacksboro and moon at 9 s (benchmarks/bench_vs_cgal.py).
METHOD_SHARE = 0.35
GRID_SHARE = 0.5
#: Alternation of flips and heights stops once a round gains less than this share of the SSE.
ROUND_RTOL = 1e-4
MAX_ROUNDS = 8
#: In-loop budget (seconds) when ``in_loop=True`` and the run has no time limit.
DEFAULT_LOOP_SECONDS = 5.0


def check_options(triangulation="delaunay", heights="grid", in_loop=None, positions="grid"):
    """Validate the refinement options; returns ``(triangulation, heights, loop_seconds)``.

    ``in_loop``: None / False / 0 (off), True (the default budget), or seconds.
    ``positions="free"`` implies ``triangulation="ddt"`` and ``heights="lsq"`` (and a loop:
    the default budget when ``in_loop`` is off).
    """
    if positions is None:
        positions = "grid"
    if positions not in POSITIONS:
        raise ParameterError(f"positions: must be one of {', '.join(POSITIONS)}, got {positions!r}")
    if triangulation is None:
        triangulation = "delaunay"
    if heights is None:
        heights = "grid"
    if triangulation not in TRIANGULATIONS:
        raise ParameterError(
            f"triangulation: must be one of {', '.join(TRIANGULATIONS)}, got {triangulation!r}"
        )
    if heights not in HEIGHTS:
        raise ParameterError(f"heights: must be one of {', '.join(HEIGHTS)}, got {heights!r}")
    if positions == "free":
        triangulation, heights = "ddt", "lsq"
        if in_loop is None or in_loop is False or in_loop == 0:
            in_loop = True
    if in_loop is None or in_loop is False:
        loop = None
    elif in_loop is True:
        loop = True
    else:
        try:
            loop = float(in_loop)
        except (TypeError, ValueError):
            raise ParameterError(f"in_loop: must be a number of seconds, got {in_loop!r}") from None
        if not np.isfinite(loop) or loop < 0:
            raise ParameterError(
                f"in_loop: must be a non-negative number of seconds, got {in_loop!r}"
            )
        loop = loop or None
    if loop is not None and triangulation == "delaunay" and heights == "grid":
        raise ParameterError(
            "in_loop: needs --triangulation ddt and/or --heights lsq (the plain model is what "
            "the methods themselves optimise)"
        )
    return triangulation, heights, loop


def is_active(triangulation="delaunay", heights="grid", in_loop=None, positions="grid") -> bool:
    """Whether these options change anything over the paper's model."""
    t, h, loop = check_options(triangulation, heights, in_loop, positions)
    return t != "delaunay" or h != "grid" or loop is not None


def method_share(triangulation="delaunay", heights="grid", in_loop=None, positions="grid"):
    """Share of a time limit the method gets before the refinement: :data:`METHOD_SHARE` when
    ``in_loop`` is True (the loop takes the rest of the limit), else 1."""
    if positions == "free" and in_loop in (None, False, 0):
        in_loop = True
    return METHOD_SHARE if in_loop is True else 1.0


def fit_model(
    surface,
    vertices_rc,
    triangles=None,
    *,
    triangulation="ddt",
    heights="lsq",
    max_rounds=MAX_ROUNDS,
):
    """The best mesh of a fixed vertex set under the chosen model.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int
    triangles : ndarray of shape (m, 3), int, optional
        Starting triangulation (default: Delaunay; on a full-turn cylinder the cylinder's,
        and the flips and heights then work on the cylinder: :mod:`surfopt.optimize.periodic`).
    triangulation : {"delaunay", "ddt"}
    heights : {"grid", "lsq"}
    max_rounds : int
        Flip/height alternations at most (with both).

    Returns
    -------
    triangles : ndarray of shape (m, 3), int64
    vertices_z : ndarray of shape (n,), float64, or None (grid heights)
    sse : float
        Eq. (1) of that mesh (the order-free per-triangle sum; equal to
        :func:`surfopt.evaluation.eq1.evaluate` up to rounding).
    stages : dict
        SSE after each stage, and the flips and rounds spent.
    """
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    mesh, flips = (lambda p: delaunay(p, surface)), Ddt  # the evaluator's ties (fitted)
    if surface.periodic:  # a full-turn cylinder: the mesh, its flips and heights wrap round
        from .periodic import periodic_model

        mesh, flips = periodic_model(surface)
    tris = mesh(v) if triangles is None or len(triangles) == 0 else np.asarray(triangles)
    d = flips(surface, v, tris)
    stages = {"start": d.sse(), "flips": 0, "rounds": 0}
    h = None
    if triangulation == "ddt":
        stages["flips"] += d.optimize()
        stages["ddt"] = d.sse()
    if heights == "lsq":
        for _ in range(max_rounds):
            before = d.sse()
            h = lsq_heights(surface, v, d.tv, hull=d.tn < 0)
            d.set_heights(h)
            stages["rounds"] += 1
            if triangulation != "ddt":
                break
            stages["flips"] += d.optimize()
            if before - d.sse() <= ROUND_RTOL * before:
                break
        stages["lsq"] = d.sse()
    return d.triangles(), h, d.sse(), stages


def refine(
    problem: Problem,
    result: Result,
    triangulation="delaunay",
    heights="grid",
    in_loop=None,
    *,
    positions="grid",
    termination=None,
    rng=None,
    progress=None,
) -> Result:
    """Re-fit a method's selection under the richer model (and optionally move it).

    Parameters
    ----------
    problem : Problem
    result : Result
        The method's answer; only its selection is used (flips start from Delaunay).
    triangulation : {"delaunay", "ddt"}
    heights : {"grid", "lsq"}
    in_loop : None, bool or float
        Seconds of search under the model (True: the remaining time limit of
        ``termination``, or :data:`DEFAULT_LOOP_SECONDS`).
    positions : {"grid", "free"}
        ``"free"``: the search also moves vertices off the grid points (implies ``"ddt"``,
        ``"lsq"`` and a loop).
    termination : Termination, optional
    rng : numpy.random.Generator, optional
        Orders the model search's passes (default: seeded with 0).
    progress : callable, optional

    Returns
    -------
    Result
        A new Result (``result`` is left as it was) with ``triangles``, ``vertices_z`` (None
        for grid heights) and ``sse`` replaced and ``info["refine"]`` describing the stages.
    """
    from .exchange import exchange_loop

    triangulation, heights, loop = check_options(triangulation, heights, in_loop, positions)
    t0 = time.perf_counter()
    v = np.asarray(result.vertices_rc, dtype=np.int64).reshape(-1, 2)
    # Always from the Delaunay triangulation, whatever the method triangulated: the same
    # selection then gets the same refined mesh.
    tris, h, e, stages = fit_model(
        problem.surface, v, None, triangulation=triangulation, heights=heights
    )
    info = {
        "triangulation": triangulation,
        "heights": heights,
        "sse_method": float(result.sse) if result.sse is not None else None,
        "sse_polished": float(e),
        "flips": int(stages["flips"]),
        "rounds": int(stages["rounds"]),
    }
    if loop is not None:
        left = None if termination is None else termination.left_seconds()
        if loop is True:
            loop = DEFAULT_LOOP_SECONDS if left is None else left
        elif left is not None:  # the run's time limit holds over the loop too
            loop = min(loop, left)
        if triangulation == "ddt":
            v, tris, h, e, stats = _model_loop(
                problem, v, tris, h, e, loop, heights, positions, rng
            )
        else:
            stats = {"iterations": 0, "accepted": 0, "exchanged": 0, "stopped_by": "time_limit"}
            if loop > 0:
                v, tris, h, e, stats = exchange_loop(
                    problem, v, tris, h, e, triangulation, heights,
                    termination=Termination(time_limit=loop), progress=progress,
                )  # fmt: skip
        info["in_loop"] = {"seconds": float(loop), **stats}
        info["sse_loop"] = float(e)
    info["positions"] = positions
    info["seconds"] = time.perf_counter() - t0
    history = [list(r) for r in result.history]
    history.append([int(result.evaluations), float(result.seconds + info["seconds"]), float(e)])
    return dataclasses.replace(
        result,
        vertices_rc=v,
        triangles=tris,
        vertices_z=h,
        sse=e,
        history=history,
        info={**result.info, "refine": info},
    )


def _model_loop(problem, v, tris, h, e, seconds, heights, positions, rng):
    """Grid-position model search, then (``positions="free"``) the free one, in ``seconds``."""
    from .model_search import model_search

    if seconds <= 0:
        return v, tris, h, float(e), {"iterations": 0, "accepted": 0, "exchanged": 0,
                                      "stopped_by": "time_limit"}  # fmt: skip
    fixed = problem.fixed_mask()[v[:, 0], v[:, 1]]
    rng = np.random.default_rng(0) if rng is None else rng
    t0 = time.perf_counter()
    stats = {}
    grid_s = seconds * (GRID_SHARE if positions == "free" else 1.0)
    if grid_s > 0:
        v, tris, h, e, st = model_search(
            problem.surface, v, tris, h, positions="grid", heights=heights, fixed=fixed,
            seconds=grid_s, rng=rng,
        )  # fmt: skip
        stats["grid"] = st
    if positions == "free":
        left = max(0.0, seconds - (time.perf_counter() - t0))
        v, tris, h, e, st = model_search(
            problem.surface, v, tris, h, positions="free", heights="lsq", fixed=fixed,
            seconds=left, rng=rng,
        )  # fmt: skip
        stats["free"] = st
    trials = sum(s["trials"] for s in stats.values())
    kept = sum(s["kept"] for s in stats.values())
    out = {"iterations": int(trials), "accepted": int(kept), "exchanged": int(kept),
           "stopped_by": "time_limit", "search": stats}  # fmt: skip
    return v, tris, h, float(e), out
