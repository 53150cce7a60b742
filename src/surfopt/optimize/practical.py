"""The practical optimizer: greedy seeds, exact-delta local search and OAX recombination.

The default preset of method ``ega``. It is the paper's EGA skeleton run on the
incremental engine of :mod:`surfopt.engine` instead of from random starts:

1. **Seeds.** Greedy insertion with both priorities (``sse`` and ``max_error``) and mixtures
   of them (the first part of the points by one rule, the rest by the other), so the
   population starts where greedy ends and is diverse.
2. **Mutation = local search judged by exact deltas.** Every trial is a real move on a
   canonical TIN (remove + Delaunay re-insert, only the triangles that change re-rasterised),
   kept only if the total SSE drops; a rejected move is undone exactly. Three moves, each
   run until it stops paying: *relocation* of a vertex to the first improving cell among its
   8 neighbours, then within radius ``radius`` (a work queue re-tries a vertex only after a
   kept move changed its neighbourhood: "don't look" bits); *exchange*: the vertex whose
   removal costs least jumps to the worst point of the triangle with the largest SSE.
   A converged individual then gets iterated local search: a vertex and two of its
   neighbours are kicked up to 3 cells, the queue relocation repairs the region, and the
   result is kept only if better, otherwise undone exactly (:func:`surfopt.engine.ils_batch`).
3. **Crossover = OAX** (:mod:`surfopt.optimize.oax`) of the best individual with another:
   the parents are cut into segments with equal point counts, each OA experiment is built
   from parent 1's TIN by moving only the points of the segments it takes from parent 2
   (parent 1's work is reused; nothing else is re-rasterised), the main effects give the
   children D1 and D2, which are mutated (local search) and compete with the parents for
   the two slots.

What gives the best SSE in the time, measured with ``benchmarks/bench_quality.py`` (7
surfaces, 10 s, shared 2-core machine at load 1.0-1.5; SSE / pydelatin's, median and worst):

=================================================  ======  =====
configuration                                      median  worst
=================================================  ======  =====
population 4, OAX, local search + kicks (no ILS)   0.408   0.433
same with the relocation work queue                0.400   0.424
**population 2 + ILS** (the default)               0.400   0.427
population 1 + ILS                                 0.380   0.415
=================================================  ======  =====

With several individuals most of the budget goes into polishing the extra seeds, and OAX
children of two polished parents rarely beat a longer iterated local search of the best one
(on the small paper function, 0.26 with population 1 or 2). The default is still population 2,
so that ``ega`` is an EGA: OAX generations recombine the two seeds-turned-parents (20 s on the
7 surfaces: median 0.392, worst 0.423); ``population=1`` is pure iterated local search, about 5 %
lower SSE in the same time.

The run is anytime: it stops at the termination budget (``default_time_limit`` option, 20 s,
when there is no budget) and returns the best individual so far, never worse than the
best greedy seed (the seeds are full greedy runs). One trial move or one OA experiment counts
as one evaluation. All random choices go through ``rng``; with an evaluation budget (no time
limit) the result is a function of the seed.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from collections import namedtuple

import numpy as np

from .. import engine as _tin
from ..engine import Tin
from ..exceptions import ParameterError
from .oax import OAX, best_levels, main_effects, orthogonal_array, pick_factor
from .problem import Problem, Result

TOL_REL = 1e-12  # a move must gain more than this fraction of the total to be kept


def _offsets(radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid offsets within a square of side 2 radius + 1, nearest first (ties: row-major)."""
    o = [(dr, dc) for dr in range(-radius, radius + 1) for dc in range(-radius, radius + 1)]
    o = sorted((p for p in o if p != (0, 0)), key=lambda p: (p[0] ** 2 + p[1] ** 2, p))
    return np.array([p[0] for p in o], np.int64), np.array([p[1] for p in o], np.int64)


class _Budget:
    """Evaluation and wall-clock accounting shared by all phases of one worker.

    Stops at the first of: ``termination`` (its time limit and generations), ``time_limit``
    seconds from now (used when ``termination`` has no budget) and ``max_evaluations`` (this
    worker's share of the evaluation budget).
    """

    def __init__(self, termination, time_limit=None, max_evaluations=None):
        self.termination = termination
        self.t0 = time.perf_counter()
        self.time_limit = time_limit
        self.max_evaluations = max_evaluations
        self.evaluations = 0

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def left_evaluations(self) -> int:
        m = self.max_evaluations
        return 1 << 60 if m is None else max(m - self.evaluations, 0)

    def fraction(self, generation: int = 0) -> float:
        t = self.termination
        p = t.progress(0, generation)
        if self.time_limit is not None:
            p = max(p, self.elapsed() / self.time_limit)
        if self.max_evaluations is not None:
            p = max(p, self.evaluations / max(self.max_evaluations, 1))
        return min(p, 1.0)

    def done(self, generation: int = 0) -> bool:
        return self.fraction(generation) >= 1.0


_Queue = namedtuple("_Queue", "queue inq qh nb kv log logn")
NO_LOG = np.zeros((0, 3), np.int64)
LOG_ROWS = 4096  # moves one ILS iteration may make before it must stop


class Individual:
    """A point set with its canonical TIN and exact SSE."""

    def __init__(self, tin: Tin, origin: str):
        self.tin = tin
        self.origin = origin
        self.sse = tin.sse()
        self.polished = False  # local search has converged on it
        self.movable = np.flatnonzero(~tin.is_fixed())
        self._queue = None

    @property
    def queue(self):
        """Work-queue arrays of :func:`surfopt.engine.relocate_queue` (made on first use)."""
        if self._queue is None:
            cap = len(self.tin.state.vr)
            self._queue = _Queue(
                np.zeros(cap, np.int64), np.zeros(cap, np.uint8), np.zeros(2, np.int64),
                np.zeros(cap, np.int64), np.zeros(64, np.int64),
                np.zeros((LOG_ROWS, 3), np.int64), np.zeros(1, np.int64),
            )  # fmt: skip
        return self._queue

    def mask(self) -> np.ndarray:
        v = self.tin.vertices_rc()
        m = np.zeros(self.tin.surface.shape[0] * self.tin.surface.shape[1], bool)
        m[v[:, 0] * self.tin.surface.shape[1] + v[:, 1]] = True
        return m

    def refresh(self):
        self.sse = self.tin.sse()


class Practical:
    """The optimizer's state and phases (see the module docstring).

    Parameters
    ----------
    problem : Problem
    rng : numpy.random.Generator
    budget : _Budget
    population : int
        Individuals (seeds) kept, >= 1; 1 disables crossover.
    radius : int
        Second relocation neighbourhood (the first is the 8 neighbours).
    crossover : bool
        Run OAX generations once the seeds are polished.
    block : int
        OAX block side ``l``.
    chunk : int
        Trial moves per kernel call (the granularity of budget checks).
    worker, workers : int
        This worker's index among ``workers`` independent ones: it seeds from every
        ``workers``-th greedy mixture, starting at its index.
    """

    def __init__(self, problem, rng, budget, population=1, radius=2, crossover=True, block=2,
                 chunk=20000, worker=0, workers=1):  # fmt: skip
        self.problem = problem
        self.rng = rng
        self.budget = budget
        self.population_size = population
        self.radius = radius
        self.crossover = crossover
        self.chunk = chunk
        self.near = _offsets(1)
        self.far = _offsets(radius) if radius > 1 else None
        self.oax = OAX(problem.shape, block)
        self.history: list = []
        self.stats = {"relocated": 0, "exchanged": 0, "oax": 0, "oax_children_kept": 0,
                      "ils_iterations": 0, "ils_improved": 0}  # fmt: skip
        self.kick_size, self.kick_radius, self.ils_batch = 3, 3, 64
        self.best_sse = np.inf
        self.worker, self.workers = worker, workers

    # ---------------------------------------------------------------- bookkeeping
    def _note(self, sse: float):
        if sse < self.best_sse * (1 - 1e-12):
            self.best_sse = sse
            self.history.append([self.budget.evaluations, self.budget.elapsed(), float(sse)])

    def _tin(self, points) -> Tin:
        p = self.problem
        return Tin(p.surface, points, variant="sse", fixed=p.fixed, canonical=True)

    # ---------------------------------------------------------------- seeds
    def seeds(self) -> list[Individual]:
        """Greedy runs: pure ``sse``, pure ``max_error``, then mixtures of the two."""
        p = self.problem
        mixes = [("sse", 1.0), ("max_error", 1.0), ("sse", 0.5), ("max_error", 0.5),
                 ("sse", 0.75), ("max_error", 0.25), ("sse", 0.25), ("max_error", 0.75)]  # fmt: skip
        out = []
        mine = mixes[self.worker :: self.workers] + mixes[: self.worker]
        for first, frac in mine[: max(self.population_size, 2 if self.workers == 1 else 1)]:
            g = Tin(p.surface, p.fixed, capacity=p.n, variant=first)
            k0 = g.n_vertices
            g.run(k0 + int(round(frac * (p.n - k0))))
            if g.n_vertices < p.n:
                _tin.set_mode(g.state, _tin.MODE_MAX_ERROR if first == "sse" else _tin.MODE_SSE)
                g.run(p.n)
            if g.n_vertices < p.n:
                raise ParameterError(
                    f"n = {p.n} exceeds the {g.n_vertices} valid points the fixed points' hull covers"
                )
            ind = Individual(self._tin(g.vertices_rc()), f"greedy {first} {frac:g}")
            ind.greedy = (g.vertices_rc(), g.triangles(), g.sse())
            out.append(ind)
            self.budget.evaluations += 1
        return out

    # ---------------------------------------------------------------- mutation
    def _relocate(self, ind: Individual, offsets) -> int:
        """Relocation until no vertex in the work queue improves (every movable vertex is
        queued at the start, in random order). Returns the moves kept."""
        st = ind.tin.state
        q = ind.queue
        q.inq[:] = 0
        order = self.rng.permutation(ind.movable)
        q.queue[: len(order)] = order
        q.inq[order] = 1
        q.qh[:] = (0, len(order))
        kept = 0
        while q.qh[1] > 0 and not self.budget.done():
            left = min(self.chunk, self.budget.left_evaluations())
            tr, acc, _ = _tin.relocate_queue(
                st,
                offsets[0],
                offsets[1],
                TOL_REL,
                left,
                q.queue,
                q.inq,
                q.qh,
                q.nb,
                NO_LOG,
                q.logn,
            )
            self.budget.evaluations += tr
            kept += acc
            ind.refresh()
            self._note(ind.sse)
        self.stats["relocated"] += kept
        return kept

    def _exchange(self, ind: Individual) -> int:
        st = ind.tin.state
        ids = ind.movable
        costs = np.empty(len(ids))
        _tin.removal_costs(st, ids, costs)
        self.budget.evaluations += len(ids)
        order = ids[np.argsort(costs, kind="stable")]
        tr, acc, _ = _tin.exchange_pass(st, order, 4, TOL_REL)
        self.budget.evaluations += tr
        self.stats["exchanged"] += acc
        ind.refresh()
        self._note(ind.sse)
        return acc

    def local_search(self, ind: Individual, max_rounds: int = 1 << 30) -> bool:
        """Rounds of relocation (8 neighbours until converged, then one pass within the
        radius) and exchange, until a round keeps nothing (True: converged), the budget ends
        or ``max_rounds`` rounds are done."""
        if len(ind.movable) == 0:
            ind.polished = True
            return True
        for _ in range(max_rounds):
            gained = self._relocate(ind, self.near)
            if self.far is not None and not self.budget.done():
                gained += self._relocate(ind, self.far)
            if not self.budget.done():
                gained += self._exchange(ind)
            if self.budget.done():
                return False
            if gained == 0:
                ind.polished = True
                return True
        return False

    # ---------------------------------------------------------------- crossover
    def _child(self, p1: Individual, m1, m2, segs, levels, bstart) -> Individual:
        """Parent 1's TIN with the segments at level 2 taken from parent 2 (by moves)."""
        take = np.flatnonzero(np.asarray(levels) == 2)
        W = self.problem.shape[1]
        seg_of = np.searchsorted(bstart, self.oax.bmap, side="right") - 1
        inseg = np.isin(seg_of, take)
        out_cells = np.flatnonzero(m1 & ~m2 & inseg)
        in_cells = np.flatnonzero(m2 & ~m1 & inseg)
        # Equal counts per segment: pair them segment by segment, in row-major block order.
        ko = np.lexsort((out_cells, seg_of[out_cells]))
        ki = np.lexsort((in_cells, seg_of[in_cells]))
        out_cells, in_cells = out_cells[ko], in_cells[ki]
        child = p1.tin.copy()
        vs = child.state.vmap[out_cells].astype(np.int64)
        bad = _tin.apply_moves(child.state, vs, in_cells // W, in_cells % W)
        if bad:
            raise RuntimeError(f"OAX child: {bad} moves failed")
        self.budget.evaluations += 1
        return Individual(child, "oax")

    def cross(self, p1: Individual, p2: Individual):
        """One OAX of p1 (the fitter) and p2: (D1, D2) or None when a < 2."""
        m1, m2 = p1.mask(), p2.mask()
        segs = self.oax.segments(m1, m2)
        a = len(segs)
        if a < 2:
            return None
        bstart = np.array([s for s, _ in segs], np.int64)
        L = orthogonal_array(a)
        y = np.empty(len(L))
        exps = [p1]
        y[0] = p1.sse
        for t in range(1, len(L)):
            if self.budget.done():
                return None
            c = self._child(p1, m1, m2, segs, L[t], bstart)
            exps.append(c)
            y[t] = c.sse
        S, med = main_effects(L, np.maximum(y, 1e-300))
        d1 = best_levels(S)
        d2 = d1.copy()
        k = pick_factor(med, "min")
        d2[k] = 3 - d2[k]
        kids = []
        for d in (d1, d2):
            row = np.flatnonzero((L == d).all(axis=1))
            if len(row):
                kids.append(exps[row[0]])
            elif (d == 2).all():
                kids.append(p2)
            else:
                kids.append(self._child(p1, m1, m2, segs, d, bstart))
        # The best experiment is a child too (it costs nothing more); keep the two best.
        best_exp = exps[int(np.argmin(y))]
        self.stats["oax"] += 1
        return kids, best_exp

    # ---------------------------------------------------------------- the run
    def run(self, progress=None):
        pop = self.seeds()
        self.greedy_best = min((i.greedy for i in pop), key=lambda g: g[2])
        for ind in pop:
            self._note(ind.sse)
        pop.sort(key=lambda i: i.sse)
        pop = pop[: self.population_size]
        if len(pop[0].movable) == 0 or self.problem.n >= self.problem.surface.n_valid:
            return pop[0], 0  # nothing can move (only fixed points, or every cell selected)
        # Polish the seeds, best first, a few rounds each, so every one gets some time.
        for ind in pop:
            if self.budget.done():
                break
            self.local_search(ind, max_rounds=2 if len(pop) > 1 else 1 << 30)
            self._progress(progress, 0, pop)
        generation = 0
        while not self.budget.done(generation):
            pop.sort(key=lambda i: i.sse)
            generation += 1
            mixing = self.crossover and len(pop) > 1
            for ind in pop if mixing else pop[:1]:
                if self.budget.done():
                    break
                if not ind.polished:
                    self.local_search(ind, max_rounds=2)
                else:
                    self.ils(ind)
            if mixing:
                self._recombine(pop)
            self._progress(progress, generation, pop)
        pop.sort(key=lambda i: i.sse)
        return pop[0], generation

    def _recombine(self, pop):
        """OAX of the best with every other individual; the two slots take the best two
        distinct of {best, other, D1, D2, best experiment} (children mutated first)."""
        best = pop[0]
        for j in range(1, len(pop)):
            if self.budget.done():
                break
            other = pop[j]
            res = self.cross(best, other)
            if res is None:
                continue
            kids, best_exp = res
            cands = [best, other]
            for c in [*kids, best_exp]:
                if all(c is not x for x in cands):
                    if not c.polished:
                        self.local_search(c, max_rounds=2)
                    cands.append(c)
            cands = self._distinct(cands)
            cands.sort(key=lambda i: i.sse)
            if cands[0] is not best or (len(cands) > 1 and cands[1] is not other):
                self.stats["oax_children_kept"] += 1
            best, pop[j] = cands[0], cands[1] if len(cands) > 1 else other
            pop[0] = best

    def ils(self, ind: Individual):
        """A slice (about 0.3 s) of iterated local search on a converged individual: kick a
        vertex and its neighbours, repair by queue relocation, keep only if better (exact undo
        otherwise, see :func:`surfopt.engine.ils_batch`); never makes it worse."""
        q = ind.queue
        st = ind.tin.state
        k, R = self.kick_size, self.kick_radius
        B = self.ils_batch
        kick_v = self.rng.choice(ind.movable, size=B)
        kick_dr = self.rng.integers(-R, R + 1, size=(B, k))
        kick_dc = self.rng.integers(-R, R + 1, size=(B, k))
        q.inq[:] = 0
        q.qh[:] = 0
        left = min(50 * self.chunk, self.budget.left_evaluations())
        t0 = time.perf_counter()
        it, imp, tr, _ = _tin.ils_batch(
            st, kick_v, kick_dr, kick_dc, self.near[0], self.near[1], TOL_REL, left,
            q.queue, q.inq, q.qh, q.nb, q.kv, q.log, q.logn,
        )  # fmt: skip
        dt = time.perf_counter() - t0
        if it == B:  # aim the next slice at ~0.3 s
            self.ils_batch = int(np.clip(B * 0.3 / max(dt, 1e-4), 16, 1 << 16))
        self.budget.evaluations += tr
        self.stats["ils_iterations"] += it
        self.stats["ils_improved"] += imp
        ind.refresh()
        self._note(ind.sse)

    @staticmethod
    def _distinct(cands):
        out, seen = [], []
        for c in cands:
            key = c.sse
            if any(abs(key - s) <= 1e-12 * max(abs(key), 1e-300) for s in seen):
                continue
            seen.append(key)
            out.append(c)
        return out

    def _progress(self, progress, generation, pop):
        if progress is not None:
            progress(
                self.budget.fraction(generation),
                f"ega: generation {generation}, best SSE {min(i.sse for i in pop):.6g}",
            )


def _solve_one(problem, seed, termination, limit, max_evaluations, options, worker, workers):
    """One worker's run; returns a plain dict (it may cross a process boundary)."""
    options = dict(options)
    progress = options.pop("_progress", None)
    budget = _Budget(termination, limit, max_evaluations)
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
        "t0": budget.t0,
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
    default_time_limit=20.0,
    workers=1,
    **_,
):
    """The default ``ega`` (``preset="practical"``); see the module docstring.

    Options: ``population`` (2, per worker; 1 turns the OAX generations off), ``radius`` (2), ``crossover`` (True), ``block``
    (2), ``default_time_limit`` (20 s; only when ``termination`` has no budget) and
    ``workers`` (1): independent worker processes (forked; each seeds from its own greedy
    mixtures with its own generator drawn from ``rng`` and gets an equal share of the
    evaluation budget); the best of them is returned. Two workers gave no better meshes than
    one in 10 s on the shared 2-core development machine (load 1.5-2.6, see
    ``benchmarks/bench_quality.py --option workers=2``), so one is the default.
    """
    for name, v, lo in (("population", population, 1), ("radius", radius, 1), ("block", block, 1)):
        if isinstance(v, bool) or int(v) != v or v < lo:
            raise ParameterError(f"{name}: must be a whole number >= {lo}, got {v!r}")
    try:
        default_time_limit = float(default_time_limit)
    except (TypeError, ValueError):
        default_time_limit = -1.0
    if not (np.isfinite(default_time_limit) and default_time_limit > 0):
        raise ParameterError("default_time_limit: must be a positive number of seconds")
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ParameterError(f"workers: must be a whole number >= 1, got {workers!r}")
    workers = int(workers)
    if workers > 1 and "fork" not in mp.get_all_start_methods():
        workers = 1  # the workers share the compiled kernels by forking
    limit = None if termination.bounded else default_time_limit
    m = termination.max_evaluations
    shares = (
        [None] * workers
        if m is None
        else [m // workers + (k < m % workers) for k in range(workers)]
    )
    seeds = rng.integers(0, 2**63 - 1, size=workers)
    options = {"population": int(population), "radius": int(radius),
               "crossover": bool(crossover), "block": int(block)}  # fmt: skip
    procs = []
    ctx = mp.get_context("fork") if workers > 1 else None
    for k in range(1, workers):
        recv, send = ctx.Pipe(duplex=False)
        args = (problem, int(seeds[k]), termination, limit, shares[k], options, k, workers)
        proc = ctx.Process(target=_child, args=(send, args), daemon=True)
        proc.start()
        send.close()
        procs.append((proc, recv))
    runs = [_solve_one(problem, int(seeds[0]), termination, limit, shares[0],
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
    }
    for key in runs[0]["stats"]:
        info[key] = int(sum(r["stats"][key] for r in runs))
    if not e < gsse:  # anytime guarantee: never worse than the best greedy seed, on its own mesh
        v, t, e = gv, gt, gsse
        info["origin"] = "greedy (seed kept)"
    return Result(
        v,
        t,
        e,
        history=_merge_history(runs),
        evaluations=int(sum(r["evaluations"] for r in runs)),
        info=info,
    )
