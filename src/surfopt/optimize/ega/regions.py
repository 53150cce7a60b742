"""Every core: iterated local search on disjoint regions of the surface, one thread each.

One *round* with ``K`` workers:

1. The movable vertices of the individual are cut into ``K`` stripes of equal vertex counts,
   across the rows on even rounds and across the columns on odd ones, the cuts shifted by a
   random phase each round (the stripe that wraps around is two strips, top and bottom), so
   no boundary stays where it was.
2. Worker ``k`` gets a copy of the TIN in which every vertex outside stripe ``k`` is fixed
   and runs one ILS slice of the same number of trial moves on it
   (:func:`surfopt.engine.ils_mixed`, which runs without the GIL), with kicks drawn in
   advance from the run's generator: the threads share no writable memory and their results
   do not depend on how the operating system schedules them.
3. The moves of every stripe are applied to worker 0's copy (:func:`surfopt.engine.apply_moves`;
   a move onto a cell another stripe's vertex took meanwhile is skipped), and the run keeps the
   best of the merged mesh and the workers' own meshes. Gains far from the stripe boundaries
   add up, so a round does about ``K`` slices' work in the wall time of one.

The first relocation of an individual is split the same way (:meth:`RegionSearch.relocate`:
each stripe relocated to convergence in its thread, the stripes cut anew by the work left
when one queue falls behind another, merged, then the vertices along the borders start a
serial pass).

Same seed and same ``K`` give the same mesh (a run bounded by evaluations is a function of
both); every worker's trials are charged to the one budget.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from ... import engine as _tin
from .individual import NO_LOG, TOL_REL, Individual, load_queue

#: Queued vertices a worker, summed over the stripes, for which the first relocation re-cuts
#: unbalanced stripes (:meth:`RegionSearch.relocate`).
RESPLIT_MIN = 8
#: Fewest trial moves a worker gets in one call of the first relocation.
RESPLIT_CALL = 1000


def stripes(rc: np.ndarray, k: int, axis: int, phase: float, weight=None) -> np.ndarray:
    """Stripe index in ``0 .. k-1`` of each point: ``k`` bands of equal counts (or equal
    ``weight`` sums) along ``axis``.

    Parameters
    ----------
    rc : ndarray of shape (m, 2), int
        (row, col) of the points.
    k : int
    axis : {0, 1}
        0: bands of rows, 1: bands of columns.
    phase : float in [0, 1)
        Shift of the cuts, as a fraction of one band.
    weight : ndarray of shape (m,), optional
        Non-negative weights, not all 0 (default: 1 each).

    Returns
    -------
    ndarray of shape (m,), int64
    """
    m = len(rc)
    order = np.lexsort((rc[:, 1 - axis], rc[:, axis]))
    w = np.ones(m) if weight is None else np.asarray(weight, np.float64)[order]
    total = w.sum()
    # A point's place along the bands: the weight before it plus half its own.
    at = np.empty(m)
    at[order] = (np.cumsum(w) - 0.5 * w) / (total if total > 0 else 1.0)
    return (np.floor(at * k + phase).astype(np.int64)) % k


def _apply(tin, ids, rows, cols, passes=4) -> None:
    """Move vertices ``ids`` of ``tin`` to (rows, cols), retrying moves whose target was still
    taken (a vertex moving onto a cell another one vacates later in the list)."""
    for _ in range(passes):
        if len(ids) == 0:
            return
        _tin.apply_moves(tin.state, ids, rows, cols)
        at = tin.vertices_rc()[ids]
        left = (at[:, 0] != rows) | (at[:, 1] != cols)
        ids, rows, cols = ids[left], rows[left], cols[left]


def _adopt(ind: Individual, other: Individual) -> None:
    """Make ``ind``'s TIN a copy of ``other``'s, in place (the surface arrays are shared)."""
    ind.tin.copy_from(other.tin)
    ind.refresh()


class RegionSearch:
    """Region-parallel ILS slices for a
    :class:`~surfopt.optimize.ega.search.LocalSearch`; the individual is updated in place.

    Parameters
    ----------
    search : LocalSearch
        Supplies the generator, the budget, the kick sizes and the slice length.
    workers : int
        Threads (stripes), >= 2.
    """

    def __init__(self, search, workers: int):
        self.search = search
        self.workers = int(workers)
        self.round = 0

    def _split(self, ind: Individual, weight=None):
        """Worker copies of ``ind``, each with the vertices outside its stripe fixed (stripes
        of equal movable-vertex counts, or of equal ``weight`` sums over them)."""
        mov = ind.movable
        axis = self.round % 2
        self.round += 1
        part = stripes(
            ind.tin.vertices_rc()[mov], self.workers, axis, float(self.search.rng.random()),
            weight,
        )  # fmt: skip
        self._last_split = (mov, part)
        jobs = []
        for k in range(self.workers):
            tin = ind.tin.copy()
            tin.fix(mov[part != k])
            jobs.append((Individual(tin, ind.origin), mov[part == k]))
        return jobs

    def _threads(self, work) -> list:
        """``work(k)`` for k in 0 .. K-1, in K threads (k = 0 in this one); their results."""
        K = self.workers
        out = [None] * K
        errors = []

        def run(k):
            try:
                out[k] = work(k)
            except BaseException as exc:  # re-raised in the calling thread below
                errors.append(exc)

        threads = [threading.Thread(target=run, args=(k,)) for k in range(1, K)]
        for t in threads:
            t.start()
        run(0)
        for t in threads:
            t.join()
        if errors:
            raise errors[0]
        return out

    def _merge(self, ind: Individual, jobs, merged_only: bool = False) -> None:
        """Merge every stripe's moves into worker 0's copy; ``ind`` becomes the best of the
        merged mesh and the workers' own meshes (only the merged one with ``merged_only``) if
        that is better than ``ind``."""
        base = jobs[0][0]
        # The other stripes' vertices may move again (or none would land).
        base.tin.set_fixed(ind.tin)
        at = ind.tin.vertices_rc()
        for k in range(1, self.workers):
            w, mine = jobs[k]
            wat = w.tin.vertices_rc()
            moved = mine[(wat[mine] != at[mine]).any(axis=1)]
            _apply(base.tin, moved, wat[moved, 0].copy(), wat[moved, 1].copy())
        cands = []
        for k, (w, _) in enumerate(jobs):
            w.tin.set_fixed(ind.tin)
            if k == 0 or not merged_only:
                w.refresh()
                cands.append((w.sse, k, w))
        best = min(cands, key=lambda c: (c[0], c[1]))[2]
        if best.sse < ind.sse:
            _adopt(ind, best)

    def _run(self, ind: Individual, jobs, work) -> list:
        """``work(k)`` in ``K`` threads, then merge every stripe's moves into ``ind``."""
        out = self._threads(work)
        self._merge(ind, jobs)
        return out

    def relocate(self, ind: Individual, offs) -> tuple[int, int]:
        """Queue relocation (offsets ``offs``) of every stripe in its own thread until each
        queue is empty or the budget ends, then the merge (in place; never worse).

        When one stripe's queue holds less than half of another's, and the queues at least
        :data:`RESPLIT_MIN` vertices a worker in all, the stripes are merged and cut anew into
        stripes of equal counts of the vertices still to do (those queued, and those along
        the old stripes' borders), so no thread waits for another's long queue: on the
        motorcycle map one stripe needed 1.5x the other's trials, and the first relocation
        ran one thread alone for 60 % of its time. The decision counts queued vertices, not
        seconds, so the result is still a function of the seed.

        Returns (kept, trials), summed over the workers. The vertices near the stripes'
        borders were relocated against a fixed other side: :meth:`border` lists them for a
        serial pass.
        """
        S = self.search
        K = self.workers
        jobs = self._load(self._split(ind), ind.movable)
        kept = trials = 0
        while not S.budget.done() and any(w.queue.qh[1] > 0 for w, _ in jobs):
            sizes = [int(w.queue.qh[1]) for w, _ in jobs]
            if 2 * min(sizes) < max(sizes) and sum(sizes) >= RESPLIT_MIN * K:
                todo = np.concatenate([self._queued(w) for w, _ in jobs])
                self._merge(ind, jobs, merged_only=True)
                todo = np.union1d(todo, self.border(ind))
                weight = np.zeros(ind.tin.capacity)
                weight[todo] = 1.0
                jobs = self._load(self._split(ind, weight[ind.movable]), todo)
                sizes = [int(w.queue.qh[1]) for w, _ in jobs]
            # A call about as long as the shortest queue needs (8 trials a vertex, at least
            # RESPLIT_CALL), so that an imbalance shows before the threads drift apart.
            total = min(S._slice_target(S.chunk * K), S.budget.left_evaluations(),
                        K * max(8 * min(sizes), RESPLIT_CALL))  # fmt: skip
            lefts = [total // K + (k < total % K) for k in range(K)]  # never over the budget

            def work(k, lefts=lefts, jobs=jobs):
                w, _ = jobs[k]
                q = w.queue
                if q.qh[1] == 0 or lefts[k] == 0:
                    return 0, 0, 0.0
                return _tin.relocate_queue(
                    w.tin.state, offs[0], offs[1], TOL_REL, lefts[k], q.queue, q.inq, q.qh,
                    q.nb, NO_LOG, q.logn,
                )  # fmt: skip

            t0 = time.perf_counter()
            out = self._threads(work)
            tr = sum(int(o[0]) for o in out)
            S._rate(tr, time.perf_counter() - t0)
            S.budget.spend(tr)
            # The best worker's mesh is one the merge below can return: note it, so that the
            # history shows the progress of a long first relocation.
            S._note(min(w.tin.sse() for w, _ in jobs))
            trials += tr
            kept += sum(int(o[1]) for o in out)
        # Only the merged mesh has every stripe relocated (a worker's own copy has just one).
        self._merge(ind, jobs, merged_only=True)
        return kept, trials

    def _load(self, jobs, ids):
        """Queue the vertices ``ids`` of each worker's stripe on it, in a random order."""
        order = self.search.rng.permutation(ids)
        for w, mine in jobs:
            load_queue(w.queue, order[np.isin(order, mine)])
        return jobs

    @staticmethod
    def _queued(w: Individual) -> np.ndarray:
        """The vertex ids in ``w``'s work queue."""
        q = w.queue
        n = len(q.queue)
        return q.queue[(q.qh[0] + np.arange(q.qh[1])) % n]

    def border(self, ind: Individual) -> np.ndarray:
        """Movable vertices of ``ind`` joined by an edge to a vertex of another stripe of the
        last split."""
        mov, part = self._last_split
        lab = np.full(ind.tin.capacity, -1, np.int64)
        lab[mov] = part
        tv = ind.tin.triangles()
        L = lab[tv]
        cross = np.zeros(len(tv), bool)
        for a, b in ((0, 1), (1, 2), (2, 0)):
            cross |= (L[:, a] >= 0) & (L[:, b] >= 0) & (L[:, a] != L[:, b])
        out = np.unique(tv[cross])
        return out[lab[out] >= 0]

    def slice(self, ind: Individual, target: int, ruin: bool = False) -> tuple[int, int, int]:
        """One round of ILS, ``target`` trial moves per worker, on ``ind`` (in place; never
        worse): kicks of :func:`surfopt.engine.ils_mixed`, or with ``ruin`` the
        ruin-and-recreate kicks of :func:`surfopt.engine._tin.ils_ruin`. Returns
        (iterations, improved, trials), summed over the workers.

        Each worker gets twice the kicks it is expected to need and stops at its ``target``
        trials, so the threads end together (with equal kick counts they ended up to 2x
        apart, and the first waited: 18 % of the ILS's wall time on Jacksboro); the expected
        count (``ils_batch``, ``ruin_batch``) follows the trials a kick took."""
        S = self.search
        B = S.ruin_batch if ruin else S.ils_batch
        jobs = self._split(ind)
        draw = S.ruin_kicks if ruin else S.kicks
        kicks = [draw(mine, 2 * B) if len(mine) else None for _, mine in jobs]
        kstats = np.zeros((self.workers, 3, 3))
        limit = max(min(target, S.budget.left_evaluations() // self.workers), 1)

        def work(k):
            w, _ = jobs[k]
            if kicks[k] is None:
                return 0, 0, 0, 0.0
            if ruin:
                return S._ruin_call(w, *kicks[k], limit, kstats[k, 2])
            kv, kr, kc, xv, xu = kicks[k]
            q = w.queue
            q.inq[:] = 0
            q.qh[:] = 0
            return _tin.ils_mixed(
                w.tin.state, kv, kr, kc, xv, xu, S.near[0], S.near[1], TOL_REL, limit, q.queue, q.inq,
                q.qh, q.nb, q.kv, q.log, q.logn, kstats[k, :2],
            )  # fmt: skip

        out = self._run(ind, jobs, work)
        S._adapt(kstats.sum(axis=0))
        it = sum(int(o[0]) for o in out)
        imp = sum(int(o[1]) for o in out)
        tr = sum(int(o[2]) for o in out)
        if tr > 0 and it > 0:  # kicks a worker needs for ``target`` trials, as measured
            if ruin:
                S.ruin_batch = int(np.clip(it * target / tr, 4, 1 << 14))
            else:
                S.ils_batch = int(np.clip(it * target / tr, 16, 1 << 16))
        if ruin:
            S.stats["ruin_iterations"] += it
            S.stats["ruin_improved"] += imp
        return it, imp, tr
