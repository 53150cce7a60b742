"""Every core: iterated local search on disjoint regions of the surface, one thread each.

One *round* with ``K`` workers:

1. The movable vertices of the individual are cut into ``K`` stripes of equal vertex counts,
   across the rows on even rounds and across the columns on odd ones, the cuts shifted by a
   random phase each round (the stripe that wraps around is two strips, top and bottom), so
   no boundary stays where it was.
2. Worker ``k`` gets a copy of the TIN in which every vertex outside stripe ``k`` is fixed
   and runs one ILS slice on it (:func:`surfopt.engine.search.ils_batch` through a GIL-free wrapper,
   :mod:`surfopt.optimize.ega._kernels_ext`), with kicks drawn in advance from the run's
   generator: the threads share no writable memory and their results do not depend on how the
   operating system schedules them.
3. The moves of every stripe are applied to worker 0's copy (:func:`surfopt.engine.search.apply_moves`;
   a move onto a cell another stripe's vertex took meanwhile is skipped), and the run keeps the
   best of the merged mesh and the workers' own meshes. Gains far from the stripe boundaries
   add up, so a round does about ``K`` slices' work in the wall time of one.

Same seed and same ``K`` give the same mesh (a run bounded by evaluations is a function of
both); every worker's trials are charged to the one budget.
"""

from __future__ import annotations

import threading

import numpy as np

from ... import engine as _tin
from . import _kernels_ext as ext
from .individual import TOL_REL, Individual

#: A slice target below this is the last one before a time limit: no 4x slack then.
SLICE_CAP = 12_000  # search.SLICE_TRIALS (not imported: search imports this module)


def stripes(rc: np.ndarray, k: int, axis: int, phase: float) -> np.ndarray:
    """Stripe index in ``0 .. k-1`` of each point: ``k`` bands of equal counts along ``axis``.

    Parameters
    ----------
    rc : ndarray of shape (m, 2), int
        (row, col) of the points.
    k : int
    axis : {0, 1}
        0: bands of rows, 1: bands of columns.
    phase : float in [0, 1)
        Shift of the cuts, as a fraction of one band.

    Returns
    -------
    ndarray of shape (m,), int64
    """
    m = len(rc)
    order = np.lexsort((rc[:, 1 - axis], rc[:, axis]))
    rank = np.empty(m, np.int64)
    rank[order] = np.arange(m)
    return (np.floor((rank + 0.5) / max(m, 1) * k + phase).astype(np.int64)) % k


def _apply(state, ids, rows, cols, passes=4) -> None:
    """Move vertices ``ids`` to (rows, cols), retrying moves whose target was still taken
    (a vertex moving onto a cell another one vacates later in the list)."""
    for _ in range(passes):
        if len(ids) == 0:
            return
        _tin.apply_moves(state, ids, rows, cols)
        left = (state.vr[ids] != rows) | (state.vc[ids] != cols)
        ids, rows, cols = ids[left], rows[left], cols[left]


def _adopt(ind: Individual, other: Individual) -> None:
    """Make ``ind``'s TIN a copy of ``other``'s, in place (the surface arrays are shared)."""
    dst, src = ind.tin.state, other.tin.state
    for name, a, b in zip(dst._fields, dst, src):
        if name not in ("z", "valid"):
            np.copyto(a, b)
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

    def _split(self, ind: Individual):
        """Worker copies of ``ind``, each with the vertices outside its stripe fixed."""
        st = ind.tin.state
        mov = ind.movable
        axis = self.round % 2
        self.round += 1
        part = stripes(
            np.c_[st.vr[mov], st.vc[mov]], self.workers, axis, float(self.search.rng.random())
        )
        jobs = []
        for k in range(self.workers):
            tin = ind.tin.copy()
            tin.state.vfix[mov[part != k]] = 1
            jobs.append((Individual(tin, ind.origin), mov[part == k]))
        return jobs

    def _run(self, ind: Individual, jobs, work) -> list:
        """``work(k)`` in ``K`` threads, then merge every stripe's moves into ``ind``."""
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
        st = ind.tin.state
        base = jobs[0][0]
        bs = base.tin.state
        bs.vfix[:] = st.vfix  # the other stripes' vertices may move again (or none would land)
        for k in range(1, K):
            w, mine = jobs[k]
            ws = w.tin.state
            moved = mine[(ws.vr[mine] != st.vr[mine]) | (ws.vc[mine] != st.vc[mine])]
            _apply(bs, moved, ws.vr[moved].copy(), ws.vc[moved].copy())
        cands = []
        for k, (w, _) in enumerate(jobs):
            w.tin.state.vfix[:] = st.vfix
            w.refresh()
            cands.append((w.sse, k, w))
        best = min(cands, key=lambda c: (c[0], c[1]))[2]
        if best.sse < ind.sse:
            _adopt(ind, best)
        return out

    def slice(self, ind: Individual, target: int) -> tuple[int, int, int]:
        """One round of ILS, ``target`` trial moves per worker, on ``ind`` (in place; never
        worse). Returns (iterations, improved, trials), summed over the workers."""
        S = self.search
        B = S.ils_batch
        jobs = self._split(ind)
        kicks = [S.kicks(mine, B) if len(mine) else None for _, mine in jobs]
        kstats = np.zeros((self.workers, 2, 3))
        limit = max(min(4 * target, S.budget.left_evaluations() // self.workers), 1)
        if target < SLICE_CAP:
            limit = min(limit, target)

        def work(k):
            w, _ = jobs[k]
            if kicks[k] is None:
                return 0, 0, 0, 0.0
            kv, kr, kc, xv, xu = kicks[k]
            q = w.queue
            q.inq[:] = 0
            q.qh[:] = 0
            return ext.ils_mixed(
                w.tin.state, kv, kr, kc, xv, xu, S.near[0], S.near[1], TOL_REL, limit, q.queue, q.inq,
                q.qh, q.nb, q.kv, q.log, q.logn, kstats[k],
            )  # fmt: skip

        out = self._run(ind, jobs, work)
        S._adapt(kstats.sum(axis=0))
        it = sum(int(o[0]) for o in out)
        imp = sum(int(o[1]) for o in out)
        tr = sum(int(o[2]) for o in out)
        if it >= B * self.workers and tr > 0:
            S.ils_batch = int(np.clip(B * target * self.workers / tr, 16, 1 << 16))
        return it, imp, tr
