"""Reference selections every method must beat: a regular sub-grid and a seeded random pick."""

from __future__ import annotations

import numpy as np

from ..optimize.problem import Problem, Result
from ..optimize.registry import register


def _free_flat(problem: Problem) -> np.ndarray:
    """Flat indices of valid, non-fixed grid points, row-major."""
    free = problem.surface.valid & ~problem.fixed_mask()
    return np.flatnonzero(free)


def _with_fixed(problem: Problem, flat: np.ndarray) -> np.ndarray:
    W = problem.shape[1]
    chosen = np.c_[flat // W, flat % W]
    return np.concatenate([problem.fixed, chosen]).astype(np.int64)


@register("uniform", "regular sub-grid of about n points, snapped to valid cells")
def uniform(problem: Problem, *, rng, termination, progress=None):
    """A regular lattice thinned to n points; no evaluations, so every budget holds."""
    H, W = problem.shape
    k = problem.n - len(problem.fixed)
    free = problem.surface.valid & ~problem.fixed_mask()
    need = max(k, 1)
    density = 1.0
    # Grow the lattice until it has at least k free points, then thin it evenly.
    for _ in range(60):
        a = max(2, int(round(np.sqrt(need * density * H / W))))
        b = max(2, int(round(need * density / a)))
        rr = np.unique(np.round(np.linspace(0, H - 1, min(a, H))).astype(int))
        cc = np.unique(np.round(np.linspace(0, W - 1, min(b, W))).astype(int))
        lat = np.zeros((H, W), dtype=bool)
        lat[np.ix_(rr, cc)] = True
        cand = np.flatnonzero(lat & free)
        if len(cand) >= k or (len(rr) == H and len(cc) == W):
            break
        density *= 1.15
    if len(cand) < k:  # masked grids: top up with the free cells nearest the lattice order
        rest = np.setdiff1d(np.flatnonzero(free), cand)
        cand = np.union1d(
            cand, rest[np.round(np.linspace(0, len(rest) - 1, k - len(cand))).astype(int)]
        )
    pick = cand[np.round(np.linspace(0, len(cand) - 1, k)).astype(int)] if k else cand[:0]
    pick = np.unique(pick)
    if len(pick) < k:  # rounding collided: fill from the unused candidates
        extra = np.setdiff1d(cand, pick)[: k - len(pick)]
        pick = np.union1d(pick, extra)
    termination.stop("completed")
    return Result(_with_fixed(problem, pick), None, np.nan, evaluations=0)


@register("random", "seeded uniform random choice of the free valid points")
def random(problem: Problem, *, rng, termination, progress=None):
    """n points drawn with ``rng``; no evaluations, so every budget holds."""
    k = problem.n - len(problem.fixed)
    free = _free_flat(problem)
    pick = np.sort(rng.choice(free, size=k, replace=False))
    termination.stop("completed")
    return Result(_with_fixed(problem, pick), None, np.nan, evaluations=0)
