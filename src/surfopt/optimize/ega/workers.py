"""The default ``ega`` entry point: budgets, the "until stalled" default, worker threads.

When to stop
------------
With ``time_limit`` or ``max_evaluations`` (or ``generations``) given, the run stops at the
first one reached (a time limit counts from the call, any set-up included). With none,
it stops when it has **stalled**: the best SSE improved by less than ``STALL_RTOL`` (0.1 %)
relative over the last ``STALL_PER_VERTEX * n`` evaluations (4000 trial moves per vertex;
:class:`surfopt.optimize.budget.Stall`), or at the default time cap, whichever comes first:
:func:`surfopt.optimize.budget.default_time_cap` seconds (5 s up to 5 M grid points, then 1 s
per million points, at most 60 s; the tiled path has the same cap), less what is kept for
the final evaluation that follows the search (:func:`surfopt.optimize.budget.final_reserve`:
0.12 s at 1 M points, 4.2 s at 8192²; an explicit time limit keeps the same).
``Result.info["stopped_by"]`` says which rule ended it.

Why a cap and not only the stall rule: the iterated local search still finds gains of
about 1 % a second at 5 s on the inputs of ``benchmarks/bench_time_to_quality.py``, so no
relative-gain window fires there, and windows short enough to fire also fire on the plateaus
of the first seconds. Small problems still stop earlier by the stall rule. The measurements
behind the cap are on the manual's benchmarks page.

Workers
-------
``workers`` (default: :data:`DEFAULT_WORKERS`, 2, whatever the machine) threads share the
first relocation and the iterated local search: each round cuts the surface into ``workers``
stripes and polishes each in its own thread (:mod:`surfopt.optimize.ega.regions`). Same seed
and same worker count give the same mesh when the run is bounded by evaluations or stalls; a
different worker count gives a different (equally good) mesh, which is why the default is a
fixed number and not the core count.

The stall rule counts evaluations, not seconds, so a stalled run is, like an evaluation-bounded
one, a function of the seed: the same mesh on a fast or a slow machine (only the time cap
reads the clock).
"""

from __future__ import annotations

import numpy as np

from ...exceptions import ParameterError
from ..budget import Stall, default_time_cap, final_reserve
from ..problem import Problem, Result
from .practical import DECIMATE, Practical

#: Relative gain of the best SSE that counts as progress for the stall rule.
STALL_RTOL = 1e-3
#: Stall window, in evaluations per vertex of the budget n: on the paper's function it stops
#: a run late enough that it is within about 2 % of a 20-s run's SSE.
STALL_PER_VERTEX = 4000


def default_search_limit(n_points: int) -> float:
    """Seconds the search of a run without a budget gets: the size-scaled cap less what is
    kept for the final evaluation (see the module docstring).

    Examples
    --------
    >>> round(default_search_limit(10**6), 3), round(default_search_limit(8192 * 8192), 2)
    (4.88, 55.81)
    """
    cap = default_time_cap(n_points)
    return cap - final_reserve(n_points, cap)


#: Threads of a run that does not say ``workers``: a fixed number, not the machine's cores.
#: The regions each round polishes are cut by the worker count, so the mesh depends on it;
#: fixed, the same command gives the same mesh on a laptop and on a 64-core server.
DEFAULT_WORKERS = 2


def default_workers() -> int:
    """:data:`DEFAULT_WORKERS`; 1 in a child process of :mod:`multiprocessing` (``surfopt
    batch``'s pool, the tiles, the paper runs), whose parent already runs one process per
    core. Both are fixed numbers, so the default result never depends on the machine."""
    import multiprocessing

    if multiprocessing.parent_process() is not None:
        return 1
    return DEFAULT_WORKERS


def _whole(name, v, lo):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) or int(v) != v or v < lo:
        raise ParameterError(f"{name}: must be a whole number >= {lo}, got {v!r}")
    return int(v)


def _positive(name, v):
    try:
        f = float(v)
    except (TypeError, ValueError):
        f = -1.0
    if isinstance(v, (bool, str)) or not (np.isfinite(f) and f > 0):
        raise ParameterError(f"{name}: must be a positive number, got {v!r}")
    return f


def solve(
    problem: Problem,
    *,
    rng,
    termination,
    progress=None,
    population=1,
    radius=1,
    crossover=True,
    block=2,
    default_time_limit=None,
    stall_rtol=STALL_RTOL,
    stall_window=STALL_PER_VERTEX,
    workers=None,
    exchange_kicks=True,
    ruin_kicks=True,
    decimate=None,
):
    """The default ``ega`` (``preset="practical"``); see :mod:`surfopt.optimize.ega.practical`.

    Options: ``population`` (1, per worker; >= 2 turns the OAX generations on: measured
    slower to quality, see the module docstring), ``radius`` (1), ``crossover`` (True),
    ``block`` (2); when ``termination`` has no budget, the run stops when stalled
    (``stall_rtol``, 1e-3; ``stall_window``, 4000 evaluations per vertex) or after
    ``default_time_limit`` seconds (default: the size-scaled cap of the module docstring);
    ``workers`` (default: :data:`DEFAULT_WORKERS`, a fixed 2 whatever the machine):
    threads of the region-parallel iterated local search; ``exchange_kicks`` (True):
    the ILS also kicks by exchanges (:func:`surfopt.engine.ils_mixed`; False: local
    kicks only); ``ruin_kicks`` (True): a share of the ILS slices are ruin-and-recreate
    kicks (:func:`surfopt.engine._tin.ils_ruin`; False: none); ``decimate``
    (:data:`~surfopt.optimize.ega.practical.DECIMATE`): the lone individual's seed is greedy
    insertion to that many times n decimated back to n (<= 1: plain greedy).
    """
    population = _whole("population", population, 1)
    radius = _whole("radius", radius, 1)
    block = _whole("block", block, 1)
    workers = default_workers() if workers is None else _whole("workers", workers, 1)
    stall_window = _whole("stall_window", stall_window, 1)
    if default_time_limit is None:
        cap = default_time_cap(problem.surface.z.size)
        search_limit = default_search_limit(problem.surface.z.size)
    else:
        cap = search_limit = _positive("default_time_limit", default_time_limit)
    stall_rtol = float(stall_rtol)
    if not (0 <= stall_rtol < 1):
        raise ParameterError(f"stall_rtol: must lie in [0, 1), got {stall_rtol!r}")
    budget = termination.with_defaults(
        time_limit=search_limit, stall=Stall(stall_window * problem.n, stall_rtol)
    )
    decimate = DECIMATE if decimate is None else float(decimate)
    opt = Practical(problem, rng, budget, population=population, radius=radius,
                    crossover=bool(crossover), block=block, workers=workers,
                    decimate=decimate)  # fmt: skip
    if not exchange_kicks:
        opt.exchange_share, opt.adaptive = 0.0, False
    if not ruin_kicks:
        opt.ruin_share = 0.0
    best, generations = opt.run(progress)
    v, t, e, origin = best.tin.vertices_rc(), best.tin.triangles(), best.sse, best.origin
    gv, gt, gsse = opt.greedy_best
    info = {
        "generations": generations,
        "greedy_sse": float(gsse),
        "origin": origin,
        "workers": workers,
        "stopped_by": budget.stopped_by or "converged",
    }
    if budget is not termination:
        info["default_budget"] = {
            "time_cap": cap,
            "stall_rtol": stall_rtol,
            "stall_window": stall_window * problem.n,
        }
    info.update({key: int(count) for key, count in opt.stats.items()})
    if not e < gsse:  # anytime guarantee: never worse than the best greedy seed, on its own mesh
        v, t, e = gv, gt, gsse
        info["origin"] = "greedy (seed kept)"
    searched = info["relocated"] + info["exchanged"] + info["ils_iterations"] + info["oax"]
    if info["stopped_by"] == "time_limit" and (searched == 0 or "topped up" in origin):
        # Say so instead of silently handing back the seed.
        info["note"] = (
            "the time limit ended during set-up or seeding, before any search: the mesh is "
            "the greedy seed; give a larger --time-limit for an optimized one"
        )
    if termination is not budget:
        termination.spend(budget.evaluations - termination.evaluations)
    termination.stop(info["stopped_by"])
    return Result(v, t, e, history=opt.history, evaluations=budget.evaluations, info=info)
