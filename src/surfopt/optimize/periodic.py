"""Optimizing a full-turn cylindrical scan, whose columns wrap round (θ periodic).

The engine triangulates planes, so the cylinder is given to it as an *extended grid*: the real
W columns with a ghost band of g columns on each side holding copies of the opposite columns
(column j of the extended grid is real column ``(j - g) mod W``). Every vertex is present in
all its copies, so near the real columns the extended TIN is the cylinder's triangulation.

``greedy`` inserts on the cylinder: the candidate is the worst point among the triangles whose
candidate lies in the real columns, and it goes in with all its copies. Every other method runs
on the cut-open grid (the problem's fixed points include the flat hull, so it covers every
point); its selection is then re-triangulated on the cylinder and the vertices near the seam are
moved, one grid step at a time, while Eq. (1) of the periodic mesh drops (each trial measured on
the cylinder's one mesh of the moved selection, whose SSE the report gives). The final mesh and
SSE are the cylinder's (:func:`surfopt.evaluation.periodic.evaluate_periodic`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..engine import Tin
from ..evaluation.periodic import evaluate_periodic, periodic_triangles
from ..exceptions import ParameterError
from ..grid import GridSurface
from .ega.workers import default_search_limit
from .problem import Problem, Result, hull_points

#: Seam search: vertices within this share of the turn from the seam (at least 2 columns).
SEAM_SHARE = 1 / 12
#: Seam search passes over those vertices (each stops early once nothing improves).
SEAM_PASSES = 3
#: Seam search trials are capped at this / n (each re-triangulates and measures the cylinder).
SEAM_WORK = 100_000
#: Under a time limit, the method leaves the seam search its estimated time, at most this share
#: of the limit (the face scan of ``benchmarks/bench_time_to_quality.py``: about 0.9 s of 5).
SEAM_TIME_SHARE = 0.2
_STEPS = ((-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (-1, 1), (1, -1), (1, 1))


def flat_problem(problem: Problem) -> Problem:
    """The same problem on the cut-open grid (θ not periodic), with the fixed points a method
    there needs: the problem's and the flat hull (see below for the default)."""
    s = problem.surface
    flat = dataclasses.replace(
        s, cylinder=dataclasses.replace(s.cylinder, full_turn=False), metadata=dict(s.metadata)
    )
    from ..engine.periodic import periodic_fixed_points

    if _default_fixed(problem):
        # A cut-open method also needs the flat hull; it gets the former default, a boundary
        # vertex every quarter turn (measured better for them than every third: on the 40 x 80
        # head at n = 100 and 300, ega came to 1.06-1.24x its cut-open SSE with the thirds,
        # 0.96-1.11x with the quarters; README, cylinder section).
        # Its selection then holds those instead of the thirds, which is as good for the
        # cylinder: they only make sure no triangle spans half the turn.
        fixed = periodic_fixed_points(s.valid, parts=4, flat_hull=True)
    else:
        fixed = np.unique(np.concatenate([problem.fixed, hull_points(s.valid)]), axis=0)
    return Problem(flat, problem.n, fixed)


class Extended:
    """The periodic grid with g ghost columns on each side, and its vertex copies."""

    def __init__(self, surface: GridSurface, g: int):
        H, W = surface.shape
        self.W, self.g = W, g
        src = np.mod(np.arange(W + 2 * g) - g, W)
        self.surface = GridSurface.from_array(surface.z[:, src], surface.valid[:, src])

    def copies(self, rc) -> np.ndarray:
        """(k, 2) extended (row, col) of every copy of the real points ``rc`` (n, 2)."""
        rc = np.asarray(rc, dtype=np.int64).reshape(-1, 2)
        W, g = self.W, self.g
        k = -(-g // W)
        out = [np.c_[rc[:, 0], rc[:, 1] + g + s * W] for s in range(-k, k + 1)]
        e = np.concatenate(out)
        return e[(e[:, 1] >= 0) & (e[:, 1] < W + 2 * g)]

    def seeds(self, rc) -> np.ndarray:
        """Copies of ``rc`` and the hull of the extended grid's valid points, once each.

        The hull's extra points (copies of points that may not be selected) only shape the
        far ends of the ghost bands, which nothing reads."""
        from .problem import hull_points

        e = np.concatenate([self.copies(rc), hull_points(self.surface.valid)])
        return np.unique(e, axis=0)


def _ghost(W: int) -> int:
    return max(8, W // 2)


def periodic_greedy(
    problem: Problem, variant="max_error", max_error=None, termination=None, canonical=False
):
    """Greedy insertion on the cylinder.

    Returns
    -------
    vertices_rc : ndarray of shape (k, 2), int64
        Real (row, col) points, fixed first; ``k == problem.n`` unless stopped early.
    stopped_early : bool
        The ``max_error`` threshold (or the grid) ran out first.
    mesh_sse : float
        Eq. (1) over the cylinder of the mesh greedy built (its own cocircular ties).
    """
    from .greedy import _check_options

    max_error = _check_options(variant, max_error)
    s = problem.surface
    ext = Extended(s, _ghost(s.shape[1]))
    W, g = ext.W, ext.g
    seeds = ext.seeds(problem.fixed)
    cap = len(seeds) + 3 * problem.n
    # The cylinder's mesh breaks cocircular ties blind (periodic_delaunay has no surface): so
    # does the canonical run here, to work on the mesh that is reported.
    tin = Tin(ext.surface, seeds, capacity=cap, variant=variant, canonical=canonical and "blind")
    st = tin.state
    chosen = [tuple(p) for p in problem.fixed.tolist()]
    stopped_early = False
    while len(chosen) < problem.n:
        if termination is not None and len(chosen) % 64 == 0 and termination.done():
            break
        nt = st.nt
        alive = st.alive()
        cc = st.cand_c[:nt]
        key = np.where(alive & (st.t_err[:nt] > 0) & (cc >= g) & (cc < W + g), st.t_key[:nt], -1.0)
        t = int(np.argmax(key))
        if key[t] < 0 or (max_error is not None and st.t_err[t] <= max_error):
            stopped_early = True
            break
        r, c = int(st.cand_r[t]), int(st.cand_c[t]) - g
        for er, ec in ext.copies([[r, c]]).tolist():
            if tin.vertex_at(er, ec) < 0:
                tin.insert(er, ec)
        chosen.append((r, c))
        if termination is not None:
            termination.spend(1)
    return np.asarray(chosen, dtype=np.int64).reshape(-1, 2), stopped_early, _window_sse(tin, ext)


def _window_sse(tin: Tin, ext: Extended) -> float:
    """Eq. (1) of the mesh greedy built, over the real columns of the extended grid (each
    cylinder point once: the real copy)."""
    from ..evaluation.eq1 import evaluate

    ev = evaluate(ext.surface, tin.vertices_rc(), tin.triangles(), error_map=True)
    e = ev.error_map[:, ext.g : ext.g + ext.W]
    return float(np.nansum(e * e))


def _fill(problem: Problem, v: np.ndarray) -> tuple[np.ndarray, int]:
    """Complete ``v`` to n points with the largest periodic errors (ties row-major)."""
    need = problem.n - len(v)
    if need <= 0:
        return v, 0
    s = problem.surface
    ev = evaluate_periodic(s, v, error_map=True)
    err = np.abs(ev.error_map).ravel()
    err[~s.valid.ravel() | np.isnan(err)] = -1.0
    err[v[:, 0] * s.shape[1] + v[:, 1]] = -np.inf
    order = np.lexsort((np.arange(err.size), -err))[:need]
    return np.concatenate([v, np.c_[order // s.shape[1], order % s.shape[1]]]), need


def seam_search(problem: Problem, v: np.ndarray, termination=None) -> tuple[np.ndarray, int]:
    """Move vertices near the seam, one grid step at a time, while the cylinder's Eq. (1) drops.

    Every trial is measured exactly (the cylinder's one mesh of the moved selection,
    :func:`~surfopt.evaluation.periodic.evaluate_periodic`), so a kept move lowers the reported
    SSE. Vertices are tried nearest the seam first; the trials are capped at
    :data:`SEAM_WORK` / n (a full re-triangulation each), and by the run's evaluation budget.

    Parameters
    ----------
    problem : Problem
    v : ndarray of shape (n, 2), int64
        A selection containing the fixed points.

    Returns
    -------
    vertices_rc : ndarray of shape (n, 2), int64
    moves : int
        Moves kept.
    """
    s = problem.surface
    H, W = s.shape
    # The cut-open run's fixed points too: moving a boundary point could uncover grid points.
    keep = np.concatenate([problem.fixed, flat_problem(problem).fixed])
    fixed = {tuple(p) for p in keep.tolist()}
    cur = np.asarray(v, dtype=np.int64).copy()
    taken = set((cur[:, 0] * W + cur[:, 1]).tolist())
    band = max(2, int(round(W * SEAM_SHARE)))
    dist = np.minimum(cur[:, 1], W - 1 - cur[:, 1])
    order = [i for i in np.argsort(dist, kind="stable").tolist() if dist[i] < band]
    order = [i for i in order if tuple(cur[i].tolist()) not in fixed]
    trials = max(len(_STEPS), SEAM_WORK // max(len(cur), 1))
    best = evaluate_periodic(s, cur).sse
    kept = 0
    for _ in range(SEAM_PASSES):
        improved = False
        for i in order:
            r, c = cur[i].tolist()
            for dr, dc in _STEPS:
                if trials <= 0 or (termination is not None and termination.done()):
                    return cur, kept
                nr, nc = r + dr, (c + dc) % W
                if not (0 <= nr < H) or not s.valid[nr, nc] or nr * W + nc in taken:
                    continue
                trials -= 1
                if termination is not None:
                    termination.spend(1)
                cur[i] = (nr, nc)
                try:
                    e = evaluate_periodic(s, cur).sse
                except ParameterError:  # no certified mesh of the moved set: not a move
                    e = np.inf
                if e < best:
                    taken.discard(r * W + c)
                    taken.add(nr * W + nc)
                    best, kept, improved = e, kept + 1, True
                    break
                cur[i] = (r, c)
        if not improved:
            break
    return cur, kept


def _greedy_on_the_cylinder(problem: Problem, termination, variant="max_error", max_error=None):
    """Greedy insertion for a periodic problem: the best of a few deterministic greedy runs.

    Greedy is a heuristic whose picks hinge on cocircular ties (a tie broken the other way
    changes the next worst point) and on where the fixed points sit, so one run on the cylinder
    can end above another run of the same rule. Without ``max_error``, each run's selection is
    measured on the cylinder's one mesh of it (:func:`evaluate_periodic`, the reported SSE) and
    the lowest kept (ties: the first): greedy on the cylinder with ties kept as they come
    (pydelatin's picks, as planar greedy); the same with canonical ties (the mesh greedy works
    on is then, up to the extended grid's tie-break, the one reported); greedy on the cut-open
    grid with its fixed points (:func:`flat_problem`); and, when the fixed points are the
    default, greedy on the cylinder with the cut-open grid's fixed points (a boundary vertex
    every quarter turn, not third), and greedy on the cut-open grid's own problem and on the
    cylinder with the flat hull alone fixed, whose selections count when the cylinder's mesh
    of them is certified and covers every point (the default boundary points are only there to
    make sure of that). The result is never
    worse on the cylinder than any of them; against the cut-open grid's own error of its own
    problem it is never worse by more than what the Delaunay flips across the seam change (in
    our runs they lowered it, or nothing flipped and it was equal), once that selection
    certifies (on the test heads: from 5-10 % of the grid on, not at 2 %). A run the budget
    cut short is not a candidate (the first is completed to n as before).

    Returns
    -------
    vertices_rc : ndarray of shape (k, 2), int64
    info : dict
    """
    from .greedy import run_greedy

    v, early, own = periodic_greedy(problem, variant, max_error, termination)
    info = {
        "variant": variant,
        "periodic": "greedy on the cylinder",
        # Eq. (1) of the mesh the first run built (its cocircular ties); the reported mesh is
        # the cylinder's one Delaunay mesh of the selection.
        "greedy_mesh_sse": own,
    }
    if max_error is not None:
        info["max_error"] = float(max_error)
        info["stopped_early"] = bool(early and len(v) < problem.n)
    if len(v) < problem.n and not info.get("stopped_early"):
        v, added = _fill(problem, v)
        info["topped_up"] = int(added)
    if max_error is None and len(v) == problem.n and not termination.done():
        s = problem.surface
        # The other runs get what is left of the budget, on their own count: one cut short
        # is dropped, and the run as a whole still completed.
        left = None if termination.max_evaluations is None else termination.left_evaluations()
        sub = termination.share(left)
        found = {"cylinder": evaluate_periodic(s, v).sse}
        best = v
        runs = (
            ("cylinder, canonical ties", lambda: periodic_greedy(
                problem, variant, None, sub, canonical=True)[0]),
            ("cut-open", lambda: run_greedy(
                flat_problem(problem), variant, None, termination=sub)[0].vertices_rc()),
        )  # fmt: skip
        if _default_fixed(problem):
            # The cut-open grid's own problem (its hull alone fixed): its selection is a
            # candidate when the cylinder's mesh of it is certified and covers every point
            # (the quarter-turn boundary points are only there to make sure of that).
            hull = hull_points(s.valid)
            own_fixed = Problem(flat_problem(problem).surface, problem.n, hull)
            runs += (
                ("cut-open, hull fixed", lambda: run_greedy(
                    own_fixed, variant, None, termination=sub)[0].vertices_rc()),
                ("cylinder, hull fixed", lambda: periodic_greedy(
                    Problem(s, problem.n, hull), variant, None, sub)[0]),
                ("cylinder, quarter turns fixed", lambda: periodic_greedy(
                    Problem(s, problem.n, flat_problem(problem).fixed), variant, None, sub)[0]),
            )  # fmt: skip
        for name, run in runs:
            if sub.done():
                break
            cand = np.asarray(run(), dtype=np.int64).reshape(-1, 2)
            if len(cand) != problem.n or sub.stopped_by is not None:
                continue  # cut short by the budget
            try:
                ev = evaluate_periodic(s, cand)
            except ParameterError:  # no certified mesh of that selection on the cylinder
                continue
            if ev.uncovered:
                continue
            e = ev.sse
            if e < min(found.values()):
                best = cand
            found[name] = e
        v = best
        winner = min(found, key=found.get)  # the first of equals: dicts keep their order
        info["periodic"] = f"greedy, best of {len(found)} runs: {winner}"
        info["greedy_runs"] = {k: float(e) for k, e in found.items()}
    termination.stop("target" if info.get("stopped_early") else "completed")
    return v, info


def _default_fixed(problem: Problem) -> bool:
    """Whether the problem's fixed points are the periodic default (no caller's points)."""
    from ..engine.periodic import periodic_fixed_points

    d = periodic_fixed_points(problem.surface.valid)
    f = problem.fixed
    return len(f) == len(d) and bool((np.unique(f, axis=0) == d).all())


def solve_periodic(problem: Problem, method: str, solve, *, rng, termination, progress, **options):
    """Run ``method`` on a periodic problem; returns a Result with periodic triangles."""
    if method == "greedy":
        v, info = _greedy_on_the_cylinder(problem, termination, **options)
        evaluations = len(v) - len(problem.fixed)
        # The seam polish other methods get: on the 60 head cases of the README it took the
        # 4 where greedy on the cylinder lost to the cut-open grid (1.04-1.17x) to 0.68-0.94x.
        # Not under an error threshold, whose stop must stay greedy's own (targets bracket n).
        seam = _seam_budget(termination, termination.time_limit)
        if options.get("max_error") is None and seam is not False:
            v, moves = seam_search(problem, v, seam)
            info["seam_moves"] = int(moves)
    else:
        flat = flat_problem(problem)
        # The seam search comes after the method, inside the same time limit (explicit, or
        # ega's default cap): the method gets the limit less the seam search's estimate.
        limit = termination.time_limit
        if limit is None and method == "ega" and not termination.bounded:
            limit = options.get("default_time_limit") or default_search_limit(
                problem.surface.z.size
            )
        stage = termination
        if limit is not None:
            t_eval = _periodic_evaluation_seconds(problem)
            trials = max(len(_STEPS), SEAM_WORK // max(problem.n, 1))
            short = max(limit - min(t_eval * (trials + 1), SEAM_TIME_SHARE * limit), 1e-3)
            if termination.time_limit is not None:
                stage = termination.until(short)
            else:
                options = {**options, "default_time_limit": short}
        res = solve(flat, rng=rng, termination=stage, progress=progress, **options)
        v = np.asarray(res.vertices_rc, dtype=np.int64).reshape(-1, 2)
        info = dict(res.info)
        if len(v) < problem.n and not info.get("stopped_early"):
            v, _ = _fill(problem, v)
        moves = 0
        # The search stops one evaluation before the limit: the final one below must fit too.
        seam = _seam_budget(termination, None if limit is None else max(limit - t_eval, 1e-3))
        if seam is not False:
            v, moves = seam_search(problem, v, seam)
        info["periodic"] = (
            f"cut-open {method}, re-triangulated on the cylinder; seam search kept {moves} moves"
        )
        ev = evaluate_periodic(problem.surface, v)
        return Result(
            v, ev.triangles, ev.sse, history=res.history, evaluations=res.evaluations, info=info
        )
    # The SSE measured now (a refinement after the method reports it as the method's).
    ev = evaluate_periodic(problem.surface, v)
    return Result(v, ev.triangles, ev.sse, evaluations=evaluations, info=info)


def periodic_model(surface: GridSurface):
    """The cylinder's pieces of :func:`surfopt.optimize.refine.fit_model`: the starting mesh of
    a vertex set (its periodic Delaunay triangulation) and the flip state
    (:class:`surfopt.engine.periodic.ddt.PeriodicDdt`); the least-squares heights come from
    :func:`surfopt.optimize.lsq.lsq_heights`, which counts the cylinder's points once."""
    from ..engine.periodic.ddt import PeriodicDdt

    return (lambda v: periodic_triangles(surface, v)), PeriodicDdt


def _seam_budget(termination, time_limit=None):
    """The seam search's budget: the run's evaluations left and, with ``time_limit`` (seconds
    on the run's clock), the time left (None: unbounded; False: none left).

    Its own bound (passes x seam vertices x 8 steps) always applies; the clock is read only
    under a time limit, so without one the search is deterministic."""
    from .budget import Termination

    if termination is None or (termination.max_evaluations is None and time_limit is None):
        return None
    left = None
    if termination.max_evaluations is not None:
        left = termination.left_evaluations()
        if left <= 0:
            return False
    if time_limit is not None and termination.elapsed() >= time_limit:
        return False
    seam = Termination(time_limit=time_limit, max_evaluations=left)
    seam.start = termination.start
    return seam


def _periodic_evaluation_seconds(problem: Problem) -> float:
    """Seconds one periodic evaluation of ``n`` points takes (a seam search trial), timed on
    ``n`` evenly spaced valid points: the faster of two calls (0 if they have no mesh)."""
    s = problem.surface
    W = s.shape[1]
    cells = np.flatnonzero(s.valid)
    pick = cells[np.linspace(0, len(cells) - 1, problem.n).astype(np.int64)]
    v = np.unique(np.concatenate([problem.fixed, np.c_[pick // W, pick % W]]), axis=0)
    best = np.inf
    for _ in range(2):
        t0 = time.perf_counter()
        try:
            evaluate_periodic(s, v)
        except ParameterError:
            return 0.0
        best = min(best, time.perf_counter() - t0)
    return best
