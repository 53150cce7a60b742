"""Mutation of the practical optimizer: local search judged by exact SSE deltas, and iterated
local search (ILS) on converged individuals.

Every trial is a real move on a canonical TIN (remove + Delaunay re-insert, only the triangles
that change re-rasterised), kept only if the total SSE drops; a rejected move is undone
exactly. One trial move is one evaluation of the budget.
"""

from __future__ import annotations

import numpy as np

from ... import engine as _tin
from .individual import NO_LOG, TOL_REL, Individual, offsets

#: Trial moves an ILS slice aims at: about 0.3 s on one core of the loaded development machine
#: (25-50 us a trial, nearly independent of n and of the triangles' size). The slice size
#: adapts to the trials an iteration took, never to the clock, so a run bounded by
#: evaluations is a function of its seed.
SLICE_TRIALS = 12_000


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

    def __init__(self, rng, budget, radius=2, chunk=20000):
        self.rng = rng
        self.budget = budget
        self.radius = radius
        self.chunk = chunk
        self.near = offsets(1)
        self.far = offsets(radius) if radius > 1 else None
        self.kick_size, self.kick_radius, self.ils_batch = 3, 3, 64
        self.stats = {"relocated": 0, "exchanged": 0, "oax": 0, "oax_children_kept": 0,
                      "ils_iterations": 0, "ils_improved": 0}  # fmt: skip

    def _note(self, sse: float):
        """Hook: a new SSE was reached (the optimizer records its history)."""

    def _relocate(self, ind: Individual, offs) -> int:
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
                st, offs[0], offs[1], TOL_REL, left, q.queue, q.inq, q.qh, q.nb, NO_LOG, q.logn
            )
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

    def ils(self, ind: Individual):
        """A slice of iterated local search on a converged individual: kick a vertex and two
        of its neighbours up to 3 cells, repair by queue relocation, keep only if better
        (exact undo otherwise, see :func:`surfopt.engine.search.ils_batch`); never makes it worse.

        The slice holds ``self.ils_batch`` kicks, re-sized after each slice so that the next
        one takes about :data:`SLICE_TRIALS` trial moves (a count, not a time).
        """
        q = ind.queue
        st = ind.tin.state
        k, R = self.kick_size, self.kick_radius
        B = self.ils_batch
        kick_v = self.rng.choice(ind.movable, size=B)
        kick_dr = self.rng.integers(-R, R + 1, size=(B, k))
        kick_dc = self.rng.integers(-R, R + 1, size=(B, k))
        q.inq[:] = 0
        q.qh[:] = 0
        target = SLICE_TRIALS
        left = min(4 * target, self.budget.left_evaluations())
        it, imp, tr, _ = _tin.ils_batch(
            st, kick_v, kick_dr, kick_dc, self.near[0], self.near[1], TOL_REL, left,
            q.queue, q.inq, q.qh, q.nb, q.kv, q.log, q.logn,
        )  # fmt: skip
        if it == B and tr > 0:
            self.ils_batch = int(np.clip(B * target / tr, 16, 1 << 16))
        self.budget.spend(tr)
        self.stats["ils_iterations"] += it
        self.stats["ils_improved"] += imp
        ind.refresh()
        self._note(ind.sse)
