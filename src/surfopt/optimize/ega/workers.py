"""The default ``ega`` entry point: budgets, the "until stalled" default, worker processes.

When to stop
------------
With ``time_limit`` or ``max_evaluations`` (or ``generations``) given, the run stops at the
first one reached. With none, it stops when it has **stalled**: the best SSE improved by less
than ``STALL_RTOL`` (0.1 %) relative over the last ``STALL_PER_VERTEX * n`` evaluations (2000
trial moves per vertex; :class:`surfopt.optimize.budget.Stall`), or after ``DEFAULT_TIME_CAP``
seconds (20 s, the old fixed default, so a default run is never slower than it was), whichever
comes first. The window scales with the problem: a relocation pass over every vertex costs a
few dozen trials per vertex, so the run gets a fixed number of passes' worth of work without a
gain before it gives up. ``Result.info["stopped_by"]`` says which rule ended it.

Measured with ``benchmarks/bench_time_to_quality.py`` (2 seeds, 2-core machine at load 4-5):
the paper's function (n = 160) stalls after 10 s at 1.03x the SSE of a 20-s run (windows of
500 n and 1000 n would stop at 6 s, 1.05x; rtol 1e-4 .. 1e-3 made no difference); Jacksboro
(n = 1386) and the motorcycle map (n = 3432) did not stall within 60 s (with a 60-s cap they
ended at 0.96x and 0.98x the 20-s SSE; in their 20-s runs no window down to 500 n would have
fired), so they run to the cap.

The stall rule counts evaluations, not seconds, so a stalled run is, like an evaluation-bounded
one, a function of the seed: the same mesh on a fast or a slow machine (only the time cap
reads the clock).
"""

from __future__ import annotations

import multiprocessing as mp

import numpy as np

from ...exceptions import ParameterError
from ..budget import Stall
from ..problem import Problem, Result
from .practical import Practical

#: Seconds after which a run without a budget stops even if it has not stalled.
DEFAULT_TIME_CAP = 20.0
#: Relative gain of the best SSE that counts as progress for the stall rule.
STALL_RTOL = 1e-3
#: Stall window, in evaluations per vertex of the budget n.
STALL_PER_VERTEX = 2000


def _solve_one(problem, seed, budget, options, worker, workers):
    """One worker's run; returns a plain dict (it may cross a process boundary)."""
    options = dict(options)
    progress = options.pop("_progress", None)
    opt = Practical(
        problem, np.random.default_rng(seed), budget, worker=worker, workers=workers, **options
    )
    best, generations = opt.run(progress)
    gv, gt, gsse = opt.greedy_best
    return {
        "best": (best.tin.vertices_rc(), best.tin.triangles(), best.sse, best.origin),
        "greedy": (gv, gt, gsse),
        "history": opt.history,
        "evaluations": budget.evaluations,
        "generations": generations,
        "stats": opt.stats,
        "t0": budget.start,
        "stopped_by": budget.stopped_by or "converged",
    }


def _child(conn, args):
    try:
        conn.send(("ok", _solve_one(*args)))
    except BaseException as exc:  # report to the parent instead of dying silently
        conn.send(("error", repr(exc)))
    finally:
        conn.close()


def _merge_history(runs):
    """Best-so-far over all workers by wall time; evaluations summed over workers."""
    t0 = min(r["t0"] for r in runs)
    events = []
    for k, r in enumerate(runs):
        for ev, sec, best in r["history"]:
            events.append((r["t0"] - t0 + sec, k, ev, best))
    events.sort()
    counts = [0] * len(runs)
    out, best = [], np.inf
    for sec, k, ev, b in events:
        counts[k] = ev
        if b < best * (1 - 1e-12):
            best = b
            out.append([int(sum(counts)), float(sec), float(b)])
    return out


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
    population=2,
    radius=2,
    crossover=True,
    block=2,
    default_time_limit=DEFAULT_TIME_CAP,
    stall_rtol=STALL_RTOL,
    stall_window=STALL_PER_VERTEX,
    workers=1,
):
    """The default ``ega`` (``preset="practical"``); see :mod:`surfopt.optimize.ega.practical`.

    Options: ``population`` (2, per worker; 1 turns the OAX generations off), ``radius`` (2),
    ``crossover`` (True), ``block`` (2); when ``termination`` has no budget, the run stops when
    stalled (``stall_rtol``, 1e-3; ``stall_window``, 2000 evaluations per vertex) or after
    ``default_time_limit`` seconds (20), see the module docstring; ``workers`` (1): independent
    worker processes (forked; each seeds from its own greedy mixtures with its own generator
    drawn from ``rng`` and gets an equal share of the evaluation budget); the best of them is
    returned. Two workers gave no better meshes than one in 10 s on the shared 2-core
    development machine (load 1.5-2.6, see ``benchmarks/bench_quality.py --option
    workers=2``), so one is the default.
    """
    population = _whole("population", population, 1)
    radius = _whole("radius", radius, 1)
    block = _whole("block", block, 1)
    workers = _whole("workers", workers, 1)
    stall_window = _whole("stall_window", stall_window, 1)
    default_time_limit = _positive("default_time_limit", default_time_limit)
    stall_rtol = float(stall_rtol)
    if not (0 <= stall_rtol < 1):
        raise ParameterError(f"stall_rtol: must lie in [0, 1), got {stall_rtol!r}")
    if workers > 1 and "fork" not in mp.get_all_start_methods():
        workers = 1  # the workers share the compiled kernels by forking
    budget = termination.with_defaults(
        time_limit=default_time_limit, stall=Stall(stall_window * problem.n, stall_rtol)
    )
    m = budget.max_evaluations
    shares = (
        [None] * workers
        if m is None
        else [m // workers + (k < m % workers) for k in range(workers)]
    )
    seeds = rng.integers(0, 2**63 - 1, size=workers)
    options = {"population": population, "radius": radius,
               "crossover": bool(crossover), "block": block}  # fmt: skip
    procs = []
    ctx = mp.get_context("fork") if workers > 1 else None
    for k in range(1, workers):
        recv, send = ctx.Pipe(duplex=False)
        args = (problem, int(seeds[k]), budget.share(shares[k]), options, k, workers)
        proc = ctx.Process(target=_child, args=(send, args), daemon=True)
        proc.start()
        send.close()
        procs.append((proc, recv))
    runs = [_solve_one(problem, int(seeds[0]), budget.share(shares[0]),
                       {**options, "_progress": progress}, 0, workers)]  # fmt: skip
    for proc, recv in procs:
        try:
            status, payload = recv.recv()
        except EOFError:
            status, payload = "error", f"exit code {proc.exitcode}"
        proc.join()
        if status != "ok":
            raise RuntimeError(f"ega worker failed: {payload}")
        runs.append(payload)
    # The best over workers (ties: the lowest worker index), never worse than any greedy seed.
    win = min(range(workers), key=lambda k: (runs[k]["best"][2], k))
    gk = min(range(workers), key=lambda k: (runs[k]["greedy"][2], k))
    (v, t, e, origin), (gv, gt, gsse) = runs[win]["best"], runs[gk]["greedy"]
    info = {
        "generations": max(r["generations"] for r in runs),
        "greedy_sse": float(gsse),
        "origin": origin,
        "workers": workers,
        "winner": win,
        "stopped_by": runs[win]["stopped_by"],
    }
    if budget is not termination:
        info["default_budget"] = {
            "time_cap": default_time_limit,
            "stall_rtol": stall_rtol,
            "stall_window": stall_window * problem.n,
        }
    for key in runs[0]["stats"]:
        info[key] = int(sum(r["stats"][key] for r in runs))
    if not e < gsse:  # anytime guarantee: never worse than the best greedy seed, on its own mesh
        v, t, e = gv, gt, gsse
        info["origin"] = "greedy (seed kept)"
    evaluations = int(sum(r["evaluations"] for r in runs))
    termination.spend(evaluations - termination.evaluations)
    termination.stop(info["stopped_by"])
    return Result(v, t, e, history=_merge_history(runs), evaluations=evaluations, info=info)
