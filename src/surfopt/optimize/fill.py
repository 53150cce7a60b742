"""Make a short selection exactly n points: the cheap rule a method uses when it stops early.

A method whose budget ends before it has ``n`` points (greedy cut short by a time limit,
pydelatin capped by an evaluation budget or giving fewer points than asked) adds, in one batch,
the valid points not yet selected with the largest absolute error on the mesh of the points it
has (ties: row-major order). It costs one rasterisation of the grid.
"""

from __future__ import annotations

import numpy as np

from ..evaluation.eq1 import evaluate
from .problem import Problem


def top_up(problem: Problem, flat: np.ndarray, triangles=None) -> tuple[np.ndarray, int]:
    """Complete a selection to ``problem.n`` points by the largest-error rule.

    Parameters
    ----------
    problem : Problem
    flat : ndarray of shape (k,), int64
        Selected cells, row-major flat indices (``row * W + col``), distinct and valid, the
        fixed points among them; ``k <= problem.n``.
    triangles : ndarray of shape (m, 3), int, optional
        A triangulation of those points (default: their Delaunay triangulation).

    Returns
    -------
    flat : ndarray of shape (n,), int64
        The input cells first, then the added ones, largest error first.
    added : int
    """
    flat = np.asarray(flat, dtype=np.int64)
    need = problem.n - len(flat)
    if need <= 0:
        return flat[: problem.n], 0
    s = problem.surface
    W = s.shape[1]
    chosen = np.c_[flat // W, flat % W]
    ev = evaluate(s, chosen, triangles, error_map=True)
    err = np.abs(ev.error_map).ravel()
    err[~s.valid.ravel()] = -1.0
    err[np.isnan(err)] = -1.0  # uncovered (cannot happen with the hull fixed)
    err[flat] = -np.inf
    return np.concatenate([flat, largest_first(err, need)]), need


def largest_first(values, k: int) -> np.ndarray:
    """Indices of the ``k`` largest of ``values``, largest first, ties by index.

    The first k of ``np.lexsort((np.arange(N), -values))`` in O(N): a full sort of a 67 M-point
    grid took 26 s, a partition 0.6 s.

    Parameters
    ----------
    values : ndarray of shape (N,), float64
        No NaN.
    k : int
        ``0 <= k <= N``.

    Returns
    -------
    ndarray of shape (k,), int64
    """
    if k <= 0:
        return np.zeros(0, dtype=np.int64)
    neg = -np.asarray(values, dtype=np.float64)
    if k >= neg.size:
        return np.lexsort((np.arange(neg.size), neg)).astype(np.int64)
    cut = np.partition(neg, k - 1)[k - 1]  # the k-th largest value
    above = np.flatnonzero(neg < cut)
    ties = np.flatnonzero(neg == cut)[: k - len(above)]  # lowest indices first
    pick = np.concatenate([above, ties])
    return pick[np.lexsort((pick, neg[pick]))].astype(np.int64)
