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
    order = np.lexsort((np.arange(err.size), -err))
    return np.concatenate([flat, order[:need]]), need
