"""The practical optimizer: greedy seeds, exact-delta local search and OAX recombination.

The default preset of method ``ega``. It is the paper's EGA skeleton run on the
incremental engine (:class:`surfopt.engine.Tin`) instead of from random starts:

1. **Seeds.** Greedy insertion with both priorities (``sse`` and ``max_error``) and mixtures
   of them (the first part of the points by one rule, the rest by the other), so the
   population starts where greedy ends and is diverse.
2. **Mutation = local search judged by exact deltas.** Every trial is a real move on a
   canonical TIN (remove + Delaunay re-insert, only the triangles that change re-rasterised),
   kept only if the total SSE drops; a rejected move is undone exactly. Three moves, each
   run until it stops paying: *relocation* of a vertex to the first improving cell among its
   8 neighbours (then within radius ``radius`` if it is > 1; a work queue re-tries a vertex
   only after a kept move changed its neighbourhood: "don't look" bits); *exchange*: the
   vertex whose removal costs least jumps to the worst point of the triangle with the
   largest SSE. A converged individual then gets iterated local search
   (:func:`surfopt.engine.ils_mixed`), each iteration one of two kicks: a *local
   kick* (a vertex and two of its neighbours moved up to 3 cells) or an *exchange kick* (of
   32 random vertices the one cheapest to remove jumps to the worst point of a triangle drawn
   by SSE); the queue relocation repairs the region, and the result is kept only if better,
   otherwise undone exactly. The share of exchange kicks adapts to the SSE each kind gained
   per trial (:meth:`~surfopt.optimize.ega.search.LocalSearch._adapt`). A share of the ILS
   slices (adapted the same way, against the two kicks together) are *ruin-and-recreate*
   kicks (:func:`surfopt.engine._tin.ils_ruin`): the 1-3 movable vertices nearest a random
   one in the mesh are removed together and inserted again, one by one, at the worst point
   of the largest-SSE triangle of the hole, then repaired by the same relocation; such a
   kick is kept if the SSE rose by less than a slack (``ruin_slack`` of it), and a slice
   that ends above its start is undone, so the individual never gets worse.
3. **Crossover = OAX** (:mod:`surfopt.optimize.oax`) of the best individual with another:
   the parents are cut into segments with equal point counts, each OA experiment is built
   from parent 1's TIN by moving only the points of the segments it takes from parent 2
   (parent 1's work is reused; nothing else is re-rasterised), the main effects give the
   children D1 and D2, which are mutated (local search) and compete with the parents for
   the two slots.

The default is ``population=1``: one greedy seed, polished once, then iterated local search
on every core (:mod:`~surfopt.optimize.ega.regions`); with several individuals most of the
budget goes into polishing the extra seeds, and OAX children of two polished parents rarely
beat a longer iterated local search of the best one. ``population=2`` (or more) gives the
OAX generations of the EGA. What each choice measured is on the benchmarks page of the
manual, with the commands that reproduce it.

The run is anytime: it stops at the budget (:class:`~surfopt.optimize.budget.Termination`)
and returns the best individual so far, never worse than the best greedy seed (the seeds are
full greedy runs; should the time limit end during the first one, its points are completed by
:func:`surfopt.optimize.fill.top_up`, unless the time was up before the seeding began: then
that first seed runs to the end). Without a time
limit or evaluation budget it stops when it has stalled (see
:mod:`surfopt.optimize.ega.workers`). One trial move or one OA experiment
counts as one evaluation. All random choices go through ``rng``, and nothing but a time limit
reads the clock: with an evaluation budget the result is a function of the seed.

The parts: :mod:`~surfopt.optimize.ega.individual` (a point set and its TIN),
:mod:`~surfopt.optimize.ega.search` (local search and ILS), :mod:`~surfopt.optimize.ega.crossover`
(OAX with incremental children), this module (seeds, generations), and
:mod:`~surfopt.optimize.ega.workers` (the registered entry point, worker processes).
"""

from __future__ import annotations

import numpy as np

from ... import engine as _tin
from ...engine import Tin
from ...exceptions import ParameterError
from ..fill import top_up
from ..oax import OAX
from .crossover import cross
from .individual import RUIN_MAX, Individual
from .search import LocalSearch

#: Greedy insertions between two budget checks while seeding.
SEED_CHUNK = 20_000
#: The lone individual's seed: greedy insertion to this many times n, then decimation to n.
DECIMATE = 2.0


class Practical(LocalSearch):
    """The optimizer's state and phases (see the module docstring).

    Parameters
    ----------
    problem : Problem
    rng : numpy.random.Generator
    budget : Termination
        This worker's budget (its share of the evaluations).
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
    workers : int
        Threads for the iterated local search (:mod:`surfopt.optimize.ega.regions`).
    decimate : float
        The lone individual's seed inserts ``decimate`` times n points, then decimates to n
        (<= 1: the plain greedy seed).
    """

    def __init__(self, problem, rng, budget, population=1, radius=1, crossover=True, block=2,
                 chunk=20000, workers=1, decimate=DECIMATE):  # fmt: skip
        super().__init__(rng, budget, radius, chunk, workers)
        self.problem = problem
        self.population_size = population
        self.crossover = crossover
        self.oax = OAX(problem.shape, block)
        self.history: list = []
        self.best_sse = np.inf
        self._seed_grace = False  # see seeds()
        self.decimate = float(decimate)

    # ---------------------------------------------------------------- bookkeeping
    def _note(self, sse: float):
        if sse < self.best_sse * (1 - 1e-12):
            self.best_sse = sse
            self.history.append([self.budget.evaluations, self.budget.elapsed(), float(sse)])
        self.budget.note(sse)

    def _tin(self, points) -> Tin:
        p = self.problem
        # Spare vertex slots for the extra points of a ruin-and-recreate kick.
        return Tin(
            p.surface, points, capacity=len(points) + RUIN_MAX, variant="sse", fixed=p.fixed,
            canonical=True, error_heap=False, heaps=False,
        )  # fmt: skip

    # ---------------------------------------------------------------- seeds
    def _greedy(self, g: Tin, n: int) -> bool:
        """Greedy insertion to ``n`` vertices in chunks; False if the time limit ended first.

        Seeding spends no evaluations (a seed counts as one), so only the clock can end it,
        except when the time was up before the seeding began (see :meth:`seeds`).
        """
        while g.n_vertices < n:
            if self.budget.left_seconds() == 0.0 and not self._seed_grace:
                self.budget.done()
                return False
            before = g.n_vertices
            if g.run(min(n, before + SEED_CHUNK)) == before:
                break  # nothing left to insert
        return True

    def _topped_up(self, g: Tin, first: str, frac: float) -> Individual:
        """The points of an unfinished greedy run completed by :func:`top_up`."""
        p = self.problem
        W = p.shape[1]
        v = g.vertices_rc()
        flat, _ = top_up(p, v[:, 0] * W + v[:, 1], g.triangles())
        pts = np.c_[flat // W, flat % W]
        ind = Individual(self._tin(pts), f"greedy {first} {frac:g} (topped up)")
        ind.greedy = (ind.tin.vertices_rc(), ind.tin.triangles(), ind.sse)
        return ind

    def _decimated_seed(self):
        """Greedy ``sse`` insertion to ``decimate`` times n, then decimation back to n by
        exact removal cost (:func:`surfopt.engine._tin.decimate`): removing the least
        useful of many vertices places the n far better than inserting the n most useful
        one by one. The greedy prefix of n points is kept as the guarantee's seed.

        Returns the individual (the greedy prefix, or its points topped up, when the time
        limit ends during the insertion), or None when there are too few valid points for
        more than n."""
        p = self.problem
        m = min(int(round(self.decimate * p.n)), p.surface.n_valid)
        if m <= p.n:
            return None
        g = Tin(p.surface, p.fixed, capacity=m, variant="sse")
        if not self._greedy(g, p.n):
            return self._topped_up(g, "sse", 1.0)
        if g.n_vertices < p.n:
            return None  # the plain seeding says why
        # greedy's reported mesh of its first n points: the fitted ties, as method greedy's
        # (g itself goes on inserting with its own ties)
        prefix = self._tin(g.vertices_rc())
        greedy = (prefix.vertices_rc(), prefix.triangles(), prefix.sse())
        if not self._greedy(g, m):
            ind = Individual(self._tin(greedy[0]), "greedy sse 1")
            ind.greedy = greedy
            self.budget.spend(1)
            return ind
        tin = Tin(p.surface, g.vertices_rc(), variant="sse", fixed=p.fixed, canonical=True,
                  error_heap=False, heaps=False)  # fmt: skip
        pts, evaluations = _tin._tin.decimate(tin.state, p.n)
        self.budget.spend(int(evaluations))
        if len(pts) != p.n:
            return None
        ind = Individual(self._tin(pts), f"greedy sse 1 decimated from {m}")
        if not ind.sse < greedy[2]:
            ind = Individual(self._tin(greedy[0]), "greedy sse 1")
        ind.greedy = greedy
        self.budget.spend(1)
        return ind

    def seeds(self) -> list[Individual]:
        """Greedy runs: pure ``sse``, pure ``max_error``, then mixtures of the two; a lone
        individual (``population=1``) is the decimated seed (:meth:`_decimated_seed`) when
        ``decimate`` > 1 and the time allows."""
        p = self.problem
        mixes = [("sse", 1.0), ("max_error", 1.0), ("sse", 0.5), ("max_error", 0.5),
                 ("sse", 0.75), ("max_error", 0.25), ("sse", 0.25), ("max_error", 0.75)]  # fmt: skip
        out = []
        # A time limit already spent before the seeding (a slow read, a tiny limit) still gets
        # one complete greedy seed, the run being over its limit anyway: topping up a few
        # greedy points instead ended at 48x greedy's SSE on Jacksboro (n = 1000), for the
        # 0.02 s greedy takes there.
        self._seed_grace = self.budget.left_seconds() == 0.0
        if self.population_size == 1 and self.decimate > 1 and not self._seed_grace:
            ind = self._decimated_seed()
            if ind is not None:
                return [ind]
        # One individual: the pure ``sse`` seed only; it had the lower SSE on all five
        # surfaces of bench_time_to_quality.py, and the second greedy run cost up to 5 % of
        # a 5-s budget (motorcycle: 0.24 s).
        for first, frac in mixes[: self.population_size if self.population_size > 1 else 1]:
            g = Tin(p.surface, p.fixed, capacity=p.n, variant=first)
            k0 = g.n_vertices
            ok = self._greedy(g, k0 + int(round(frac * (p.n - k0))))
            if ok and g.n_vertices < p.n:
                _tin.set_mode(g.state, _tin.MODE_MAX_ERROR if first == "sse" else _tin.MODE_SSE)
                ok = self._greedy(g, p.n)
            if not ok:
                if out:  # the budget ended while seeding: keep the complete seeds
                    break
                return [self._topped_up(g, first, frac)]
            if g.n_vertices < p.n:
                raise ParameterError(
                    f"n = {p.n} exceeds the {g.n_vertices} valid points the fixed points' hull covers"
                )
            ind = Individual(self._tin(g.vertices_rc()), f"greedy {first} {frac:g}")
            g.canonicalize()  # greedy's reported mesh: the fitted ties, as method greedy's
            ind.greedy = (g.vertices_rc(), g.triangles(), g.sse())
            out.append(ind)
            self._seed_grace = False
            self.budget.spend(1)
        return out

    # ---------------------------------------------------------------- the run
    def run(self, progress=None):
        """Seeds, polish, then generations until the budget ends.

        Returns
        -------
        best : Individual
        generations : int
        """
        pop = self.seeds()
        self.greedy_best = min((i.greedy for i in pop), key=lambda g: g[2])
        for ind in pop:
            self._note(ind.sse)
        pop.sort(key=lambda i: i.sse)
        pop = pop[: self.population_size]
        if len(pop[0].movable) == 0 or self.problem.n >= self.problem.surface.n_valid:
            self.budget.stop("converged")  # nothing can move (only fixed points, or all cells)
            return pop[0], 0
        # Polish the seeds, best first, a few rounds each, so every one gets some time. A lone
        # individual gets one round and goes on to ILS: on Jacksboro (n = 1386, 5 s) the first
        # round gained 53 % in 3.8 s, a second 0.07 % in 0.9 s, while ILS gains ~1 %/s then.
        for ind in pop:
            if self.budget.done():
                break
            if len(pop) > 1:
                self.local_search(ind, max_rounds=2)
            elif not self.local_search(ind, max_rounds=1) and not self.budget.done():
                ind.polished = True  # ILS repairs with the same relocation, kick by kick
            self._progress(progress, 0, pop)
        generation = 0
        while not self.budget.done(generation=generation):
            pop.sort(key=lambda i: i.sse)
            generation += 1
            mixing = self.crossover and len(pop) > 1
            for j, ind in enumerate(pop if mixing else pop[:1]):
                if self.budget.done():
                    break
                if not ind.polished:
                    self.local_search(ind, max_rounds=2)
                else:
                    pop[j] = self.ils(ind)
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
            res = cross(self.oax, best, other, self.budget)
            if res is None:
                continue
            self.stats["oax"] += 1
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
                self.budget.fraction(generation=generation),
                f"ega: generation {generation}, best SSE {min(i.sse for i in pop):.6g}",
            )
