"""OAX for the practical optimizer: the shared operator of :mod:`surfopt.optimize.oax` with an
incremental child builder.

Each OA experiment is built from parent 1's TIN by moving only the points of the segments it
takes from parent 2 (parent 1's work is reused; nothing else is re-rasterised), so an
experiment costs a few moves instead of a full mesh. Segmentation, the orthogonal array, the
main effects and the choice of the children D1 / D2 are :meth:`surfopt.optimize.oax.OAX.cross`.
"""

from __future__ import annotations

import numpy as np

from ... import engine as _tin
from ..oax import OAX
from .individual import Individual


class IncrementalChildren:
    """``build(levels) -> (Individual, sse)`` for :meth:`OAX.cross`, from parent 1's TIN.

    Parameters
    ----------
    op : OAX
    p1 : Individual
        Parent 1 (left untouched: children are built on copies of its TIN).
    m1, m2 : ndarray of shape (N,), bool
        The parents' masks.
    segs : list of (start, stop)
        ``op.segments(m1, m2)``.
    budget : Termination
        One built child spends one evaluation.
    """

    def __init__(self, op: OAX, p1: Individual, m1, m2, segs, budget):
        self.p1 = p1
        self.budget = budget
        self.W = op.shape[1]
        starts = np.array([s for s, _ in segs], np.int64)
        out_cells = np.flatnonzero(m1 & ~m2)
        in_cells = np.flatnonzero(m2 & ~m1)
        so = np.searchsorted(starts, op.bmap[out_cells], side="right") - 1
        si = np.searchsorted(starts, op.bmap[in_cells], side="right") - 1
        # Equal counts per segment: pair them segment by segment, in row-major order.
        ko, ki = np.lexsort((out_cells, so)), np.lexsort((in_cells, si))
        self.out_cells, self.out_seg = out_cells[ko], so[ko]
        self.in_cells, self.in_seg = in_cells[ki], si[ki]

    def __call__(self, levels) -> tuple[Individual, float]:
        take = np.flatnonzero(np.asarray(levels) == 2)
        out_cells = self.out_cells[np.isin(self.out_seg, take)]
        in_cells = self.in_cells[np.isin(self.in_seg, take)]
        child = self.p1.tin.copy()
        vs = child.state.vmap[out_cells].astype(np.int64)
        bad = _tin.apply_moves(child.state, vs, in_cells // self.W, in_cells % self.W)
        if bad:
            raise RuntimeError(f"OAX child: {bad} moves failed")
        self.budget.spend(1)
        ind = Individual(child, "oax")
        return ind, ind.sse


def cross(op: OAX, p1: Individual, p2: Individual, budget):
    """One OAX of ``p1`` (the fitter) and ``p2`` with incremental children.

    Returns
    -------
    (children, best_experiment) or None
        ``children``: D1 and D2 (only one after a perfect experiment), as Individuals (a child
        equal to a parent is that parent); ``best_experiment``: the experiment of least SSE.
        None when the parents form fewer than two segments or the budget ran out.
    """
    m1, m2 = p1.mask(), p2.mask()
    segs = op.segments(m1, m2)
    if len(segs) < 2:
        return None
    build = IncrementalChildren(op, p1, m1, m2, segs, budget)
    out = op.cross(m1, m2, build, p1.sse, p2.sse, parents=(p1, p2), segs=segs, stop=budget.done)
    if out is None:
        return None
    kids = [c for c, _ in out.children]
    return kids, out.experiments[int(np.argmin(out.y))]
