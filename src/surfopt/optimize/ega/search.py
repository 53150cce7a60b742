"""Mutation of the practical optimizer: local search judged by exact SSE deltas, and iterated
local search (ILS) on converged individuals.

Every trial is a real move on a canonical TIN (remove + Delaunay re-insert, only the triangles
that change re-rasterised), kept only if the total SSE drops; a rejected move is undone
exactly. One trial move is one evaluation of the budget.
"""

from __future__ import annotations

import time

import numpy as np

from ... import engine as _tin
from .individual import NO_LOG, TOL_REL, Individual, load_queue, offsets
from .regions import RegionSearch

#: Trial moves an ILS slice aims at: 0.05-0.1 s on one core of the development machine (4-9 us
#: a trial). The slice size
#: adapts to the trials an iteration took, never to the clock, so a run bounded by
#: evaluations is a function of its seed.
SLICE_TRIALS = 12_000
#: Each kick type of the ILS keeps at least this share of the iterations.
SHARE_MIN = 0.05
#: Weight of the past in the kick statistics, per slice.
STAT_DECAY = 0.9


class LocalSearch:
    """Relocation, exchange and ILS on :class:`Individual` s, charged to ``self.budget``.

    Parameters
    ----------
    rng : numpy.random.Generator
    budget : Termination
    radius : int
        Second relocation neighbourhood (the first is the 8 neighbours).
    chunk : int
        Trial moves per kernel call (the granularity of budget checks).
    """

    def __init__(self, rng, budget, radius=1, chunk=20000, workers=1):
        self.rng = rng
        self.budget = budget
        self.radius = radius
        self.chunk = chunk
        self.near = offsets(1)
        self.far = offsets(radius) if radius > 1 else None
        self.kick_size, self.kick_radius, self.ils_batch = 3, 3, 64
        self.exchange_share, self.exchange_candidates = 0.8, 32
        self.adaptive = True
        # Ruin-and-recreate slices (surfopt.engine._tin.ils_ruin): their share of the ILS
        # slices (adapted like the exchange share), the largest region, the slack of the
        # acceptance (a fraction of the SSE) and the kicks a slice starts with.
        self.ruin_share, self.ruin_max, self.ruin_slack, self.ruin_batch = 0.25, 3, 3e-5, 32
        self.ruin_rule = 2
        self.parallel_relocation = True
        # decayed [iterations, trials, gain] of local / exchange kicks / ruin-and-recreate
        self.kstat = np.zeros((3, 3))
        self.stats = {"relocated": 0, "exchanged": 0, "oax": 0, "oax_children_kept": 0,
                      "ils_iterations": 0, "ils_improved": 0, "ruin_iterations": 0,
                      "ruin_improved": 0}  # fmt: skip
        self.regions = RegionSearch(self, workers) if workers > 1 else None

    def _note(self, sse: float):
        """Hook: a new SSE was reached (the optimizer records its history)."""

    def _relocate(self, ind: Individual, offs) -> int:
        """Relocation until no vertex in the work queue improves (every movable vertex is
        queued at the start, in random order). Returns the moves kept.

        With several workers (and enough vertices) the stripes of
        :mod:`~surfopt.optimize.ega.regions` are relocated in threads first, then the vertices
        along the stripes' borders (relocated against a fixed other side) start the serial
        queue here."""
        kept = 0
        order = ind.movable
        K = 0 if self.regions is None else self.regions.workers
        if K and self.parallel_relocation and len(ind.movable) >= 64 * K:
            kept, _ = self.regions.relocate(ind, offs)
            self._note(ind.sse)
            order = self.regions.border(ind)
        st = ind.tin.state
        q = ind.queue
        load_queue(q, self.rng.permutation(order))
        while q.qh[1] > 0 and not self.budget.done():
            left = min(self.chunk, self._slice_target(self.chunk), self.budget.left_evaluations())
            t0 = time.perf_counter()
            tr, acc, _ = _tin.relocate_queue(
                st, offs[0], offs[1], TOL_REL, left, q.queue, q.inq, q.qh, q.nb, NO_LOG, q.logn
            )
            self._rate(tr, time.perf_counter() - t0)
            self.budget.spend(tr)
            kept += acc
            ind.refresh()
            self._note(ind.sse)
        self.stats["relocated"] += kept
        return kept

    def _exchange(self, ind: Individual) -> int:
        """The vertex whose removal costs least jumps to the worst point of the triangle with
        the largest SSE (a pass over the vertices, cheapest removal first)."""
        st = ind.tin.state
        ids = ind.movable
        costs = np.empty(len(ids))
        _tin.removal_costs(st, ids, costs)
        self.budget.spend(len(ids))
        order = ids[np.argsort(costs, kind="stable")]
        tr, acc, _ = _tin.exchange_pass(st, order, 4, TOL_REL)
        self.budget.spend(tr)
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

    def _rate(self, trials: int, seconds: float) -> None:
        """Track trial moves per wall second (slowest of the last two calls of >= 1000 trials:
        a short call's rate is noise, and a machine under load slows down without notice)."""
        if trials >= 1000 and seconds > 0:
            now = trials / seconds
            self.trials_per_second = min(now, getattr(self, "_last_rate", now))
            self._last_rate = now

    def _slice_target(self, trials: int = SLICE_TRIALS) -> int:
        """``trials``, or fewer when a time limit is about to end: a kernel call cannot be
        interrupted, so the last one is sized to the seconds left (at the last call's rate),
        and the time limit is not overrun by a whole slice. Runs bounded by evaluations, or
        that stall before the time cap is near, never reach this clock-dependent branch."""
        left = self.budget.left_seconds()
        rate = getattr(self, "trials_per_second", None)
        if left is None:
            return trials
        if rate is None:  # a short first call under a time limit measures the rate
            return min(trials, 2000)
        if left * rate >= 5 * trials:  # ILS slices may run to 4x their target
            return trials
        return int(max(min(trials, 0.8 * left * rate), 200))

    def kicks(self, movable, B):
        """The random part of ``B`` ILS iterations on vertices ``movable``: (kick_v, kick_dr,
        kick_dc, xv, xu) of :func:`surfopt.engine.ils_mixed`."""
        rng = self.rng
        k, R, m = self.kick_size, self.kick_radius, self.exchange_candidates
        kick_v = rng.choice(movable, size=B)
        kick_dr = rng.integers(-R, R + 1, size=(B, k))
        kick_dc = rng.integers(-R, R + 1, size=(B, k))
        xv = np.full((B, m), -1, np.int64)
        xu = rng.random((B, 2))
        ex = rng.random(B) < self.exchange_share
        xv[ex] = rng.choice(movable, size=(int(ex.sum()), m))
        return kick_v, kick_dr, kick_dc, xv, xu

    def _adapt(self, kstat) -> None:
        """Fold one slice's kick statistics in and re-choose the exchange share: the shares of
        the two kicks go as the square of their SSE gain per trial (decayed sums; a count,
        not a time), each kept within [SHARE_MIN, 1 - SHARE_MIN] so that both stay measured."""
        self.kstat *= STAT_DECAY
        self.kstat[: len(kstat)] += kstat
        if not self.adaptive:
            return
        t = self.kstat[:2, 1]
        if t.min() > 0:
            w = (self.kstat[:2, 2] / t) ** 2
            if w.sum() > 0:
                self.exchange_share = float(np.clip(w[1] / w.sum(), SHARE_MIN, 1 - SHARE_MIN))
        if self.ruin_share > 0 and self.kstat[2, 1] > 0 and t.sum() > 0:
            # ruin-and-recreate slices against the mixed ones, by SSE gained per trial
            w = np.array([self.kstat[:2, 2].sum() / t.sum(), self.kstat[2, 2] / self.kstat[2, 1]])
            w = w**2
            if w.sum() > 0:
                self.ruin_share = float(np.clip(w[1] / w.sum(), SHARE_MIN, 1 - SHARE_MIN))

    def ruin_kicks(self, movable, B):
        """The random part of ``B`` ruin-and-recreate iterations on vertices ``movable``:
        (seeds, sizes) of :func:`surfopt.engine._tin.ils_ruin`."""
        seeds = self.rng.choice(movable, size=B)
        sizes = self.rng.integers(1, self.ruin_max + 1, size=B)
        return seeds, sizes

    def _ruin_call(self, ind: Individual, seeds, sizes, limit, kstat):
        """One :func:`surfopt.engine._tin.ils_ruin` call on ``ind``'s TIN (no GIL held)."""
        q, w = ind.queue, ind.ruin
        q.inq[:] = 0
        q.qh[:] = 0
        return _tin._tin.ils_ruin(
            ind.tin.state, seeds, sizes, self.ruin_rule, self.near[0], self.near[1], TOL_REL,
            self.ruin_slack * ind.sse, limit, q.queue, q.inq, q.qh, q.nb, q.log, q.logn, w.rv,
            w.old, w.tl, w.mark, kstat,
        )  # fmt: skip

    def _ruin_slice(self, ind: Individual) -> Individual:
        """A slice of ruin-and-recreate kicks on one thread; never makes ``ind`` worse (with
        a slack, a slice that ends above its start is undone)."""
        target = self._slice_target()
        left = min(4 * target if target >= SLICE_TRIALS else target, self.budget.left_evaluations())
        B = self.ruin_batch
        seeds, sizes = self.ruin_kicks(ind.movable, B)
        before = ind.sse
        if self.ruin_slack > 0:
            snap = getattr(ind, "_snapshot", None)
            if snap is None:
                snap = ind._snapshot = ind.tin.copy()
            else:
                snap.copy_from(ind.tin)
        kstat = np.zeros(3)
        t0 = time.perf_counter()
        it, imp, tr, _ = self._ruin_call(ind, seeds, sizes, left, kstat)
        self._rate(tr, time.perf_counter() - t0)
        ind.refresh()
        if self.ruin_slack > 0 and ind.sse > before:
            ind.tin.copy_from(snap)
            ind.refresh()
        self._adapt(np.vstack([np.zeros((2, 3)), kstat]))
        if it == B and tr > 0:
            self.ruin_batch = int(np.clip(B * target / tr, 4, 1 << 14))
        self.budget.spend(tr)
        for key in ("ils", "ruin"):
            self.stats[f"{key}_iterations"] += it
            self.stats[f"{key}_improved"] += imp
        self._note(ind.sse)
        return ind

    def ils(self, ind: Individual) -> Individual:
        """A slice of iterated local search on a converged individual: kick (a vertex and two
        of its neighbours up to 3 cells, or an exchange: the cheapest of
        ``exchange_candidates`` removals jumps to the worst point of a triangle drawn by SSE,
        a share ``exchange_share`` of the iterations), repair by queue relocation, keep only
        if better (exact undo otherwise, see :func:`surfopt.engine.ils_mixed`); never
        makes it worse.

        The slice holds ``self.ils_batch`` kicks, re-sized after each slice so that the next
        one takes about :data:`SLICE_TRIALS` trial moves (a count, not a time). With several
        workers, each runs a slice of exactly that many trial moves on its own stripe of the
        surface in its own thread (:mod:`surfopt.optimize.ega.regions`).

        Returns
        -------
        Individual
            The individual after the slice: ``ind`` itself, or with several workers the best
            of their merged and separate meshes, copied into ``ind``).
        """
        need = max(self.exchange_candidates, self.kick_size) + 1  # trials of the largest kick
        left_ev = self.budget.left_evaluations()
        if left_ev < need:  # too few trials left for a kick (the kernels never overrun)
            self.budget.spend(left_ev)
            return ind
        K = 0 if self.regions is None else self.regions.workers
        ruin = self.ruin_share > 0 and self.rng.random() < self.ruin_share
        if K and len(ind.movable) >= 4 * K and left_ev >= need * K:
            t0 = time.perf_counter()
            target = self._slice_target()
            if target < SLICE_TRIALS:  # the last slice: as if the threads shared one core
                target = max(target // K, 100)
            it, imp, tr = self.regions.slice(ind, target, ruin)
            self._rate(tr, time.perf_counter() - t0)
            self.budget.spend(tr)
            self.stats["ils_iterations"] += it
            self.stats["ils_improved"] += imp
            self._note(ind.sse)
            return ind
        if ruin:
            return self._ruin_slice(ind)
        q = ind.queue
        st = ind.tin.state
        B = self.ils_batch
        kick_v, kick_dr, kick_dc, xv, xu = self.kicks(ind.movable, B)
        kstat = np.zeros((2, 3))
        q.inq[:] = 0
        q.qh[:] = 0
        target = self._slice_target()
        left = min(4 * target if target >= SLICE_TRIALS else target, self.budget.left_evaluations())
        t0 = time.perf_counter()
        it, imp, tr, _ = _tin.ils_mixed(
            st, kick_v, kick_dr, kick_dc, xv, xu, self.near[0], self.near[1], TOL_REL, left,
            q.queue, q.inq, q.qh, q.nb, q.kv, q.log, q.logn, kstat,
        )  # fmt: skip
        self._rate(tr, time.perf_counter() - t0)
        self._adapt(kstat)
        if it == B and tr > 0:
            self.ils_batch = int(np.clip(B * target / tr, 16, 1 << 16))
        self.budget.spend(tr)
        self.stats["ils_iterations"] += it
        self.stats["ils_improved"] += imp
        ind.refresh()
        self._note(ind.sse)
        return ind
