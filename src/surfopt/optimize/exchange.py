"""Selection exchanges under the richer model (DDT flips, least-squares heights): ``in_loop``.

A second optimizer, run after a method when ``in_loop`` is set (:func:`surfopt.optimize.refine.refine`):
repeated exchanges remove the vertices whose removal costs least (their star re-triangulated by
the engine's Delaunay ear clipping, neighbours' heights kept: :func:`surfopt.engine._fixed.removal_cost`)
and insert the worst point of the triangles of largest SSE, the model is re-fitted
(Delaunay -> flips <-> heights), and the exchange is kept only when Eq. (1) went down; otherwise
the batch is halved and, at one pair, the pair is put on a tabu list for a while. So the loop is
anytime and never worse than its start. It stops at its :class:`~surfopt.optimize.budget.Termination`
(one iteration, one re-fit, is one evaluation).
"""

from __future__ import annotations

import numpy as np

from ..engine._fixed import removal_costs, worst_points
from ..engine.ddt import Ddt
from .budget import Termination
from .problem import Problem
from .refine import fit_model

__all__ = ["exchange_loop"]


def exchange_loop(
    problem: Problem,
    v,
    tris,
    h,
    sse,
    triangulation,
    heights,
    *,
    termination: Termination | None = None,
    seconds: float | None = None,
    batch: float = 0.02,
    tabu: int = 6,
    progress=None,
):
    """Exchange vertices under the model until the budget ends; keep only exchanges that help.

    Parameters
    ----------
    problem : Problem
    v : ndarray of shape (n, 2), int64
    tris : ndarray of shape (m, 3), int64
    h : ndarray of shape (n,), float64, or None
    sse : float
        Eq. (1) of ``(v, tris, h)``.
    triangulation, heights : str
    termination : Termination, optional
        The loop's budget (one iteration is one evaluation).
    seconds : float, optional
        Shorthand for ``Termination(time_limit=seconds)``; one of the two is needed.
    batch : float
        Starting share of the free vertices exchanged at once.
    tabu : int
        Iterations a rejected single exchange's points stay barred.

    Returns
    -------
    v, tris, h, sse
        The best mesh found.
    stats : dict
        ``iterations``, ``accepted``, ``exchanged`` (vertices moved in accepted exchanges).
    """
    s = problem.surface
    if termination is None:
        if seconds is None:
            raise TypeError("exchange_loop: give termination or seconds")
        termination = Termination(time_limit=seconds)
    H, W = s.shape
    fixed = problem.fixed_mask()
    n = len(v)
    n_free = int(n - fixed[v[:, 0], v[:, 1]].sum())
    k_max = max(1, int(round(0.1 * n_free)))
    k = max(1, int(round(batch * n_free)))
    barred = np.zeros((H, W), dtype=np.int64)  # iteration until which a point is tabu
    it = accepted = exchanged = 0
    while n_free > 0 and not termination.done():
        it += 1
        termination.spend(1)
        d = Ddt(s, v, tris, h)
        removable = ~fixed[v[:, 0], v[:, 1]] & (barred[v[:, 0], v[:, 1]] < it)
        cost = np.empty(n)
        removal_costs(s.z, s.valid, d.vmap, d.vr, d.vc, d.vz, d.tv, d.tn, d.t_sse, removable, cost)
        m = len(d.tv)
        werr = np.empty(m)
        wr = np.empty(m, dtype=np.int64)
        wc = np.empty(m, dtype=np.int64)
        worst_points(s.z, s.valid, d.vmap, d.vr, d.vc, d.vz, d.tv, d.tn, werr, wr, wc)
        # Pick k removals (cheapest first) and k insertions (largest-SSE triangles first) that
        # do not touch each other's stars, so their predicted effects add up.
        touched = np.zeros(n, dtype=bool)
        ins = []
        for t in np.argsort(-d.t_sse, kind="stable"):
            if len(ins) >= k:
                break
            if wr[t] < 0 or barred[wr[t], wc[t]] >= it or touched[d.tv[t]].any():
                continue
            ins.append((wr[t], wc[t], d.t_sse[t]))
            touched[d.tv[t]] = True
        nbrs = _neighbours(d.tv, n)
        rem = []
        for u in np.argsort(cost, kind="stable"):
            if len(rem) >= len(ins) or not np.isfinite(cost[u]):
                break
            if touched[u] or touched[nbrs[u]].any():
                continue
            rem.append(u)
            touched[u] = True
            touched[nbrs[u]] = True
        kk = min(len(rem), len(ins))
        if kk == 0:
            break
        keep = np.ones(n, dtype=bool)
        keep[rem[:kk]] = False
        new_pts = np.array([(r, c) for r, c, _ in ins[:kk]], dtype=np.int64)
        v2 = np.r_[v[keep], new_pts]
        # Fitted as fully as the start was: with fewer rounds (3) more iterations fit in the
        # budget but fewer exchanges beat the better-converged incumbent (jacksboro 1 %, 5 s:
        # 5.44e7 against 5.16e7).
        tris2, h2, e2, _ = fit_model(s, v2, None, triangulation=triangulation, heights=heights)
        if e2 < sse:
            v, tris, h, sse = v2, tris2, h2, e2
            accepted += 1
            exchanged += kk
            k = min(k_max, max(k + 1, int(k * 1.5)))
        else:
            if kk == 1:
                barred[v[rem[0], 0], v[rem[0], 1]] = it + tabu
                barred[new_pts[0, 0], new_pts[0, 1]] = it + tabu
            k = max(1, kk // 2)
        termination.note(sse)
        if progress is not None:
            progress(termination.progress(), f"in-loop: SSE {sse:.6g}, {accepted}/{it} kept")
    if n_free > 0 and termination.stopped_by is None:
        termination.stop("converged")  # no exchange left to try
    stats = {"iterations": it, "accepted": accepted, "exchanged": exchanged}
    stats["stopped_by"] = termination.stopped_by or "converged"
    return v, tris, h, sse, stats


def _neighbours(tv: np.ndarray, n: int) -> list:
    """Vertex -> array of its neighbours (each listed twice: once per incident edge side)."""
    a = np.r_[tv[:, 0], tv[:, 1], tv[:, 2], tv[:, 1], tv[:, 2], tv[:, 0]]
    b = np.r_[tv[:, 1], tv[:, 2], tv[:, 0], tv[:, 0], tv[:, 1], tv[:, 2]]
    order = np.argsort(a, kind="stable")
    b = b[order]
    cuts = np.searchsorted(a[order], np.arange(n + 1))
    return np.split(b, cuts[1:-1])
