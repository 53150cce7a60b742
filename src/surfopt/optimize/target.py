"""The smallest vertex count that meets an error bound (``--target-rmse`` / ``--target-max-error``).

Users of the decimators ask for an error, not a vertex count. We answer with a bracketing
search on n:

1. **Greedy bracket.** Greedy insertion is a prefix sequence (its mesh at n is the first n
   points it inserts), so for a max-error bound its own threshold stop gives greedy's smallest
   n exactly, in one run. For an RMSE bound (SSE ≤ E² × valid points) greedy's n is found by
   doubling n until the bound is met, then bisecting between the last failure and success.
2. **Shrink with the chosen method.** The chosen method (and its model options: ``ddt``, ``lsq``,
   ``in_loop``) usually meets the bound with fewer points than greedy. Its n is bisected
   between the largest n known to fail (at first the fixed points minus one) and the smallest
   known to pass (greedy's n; raised by a quarter at a time should the method fail there).

With a max-error bound the mesh measured and returned is, of the method's own mesh and the
Delaunay triangulation of its points whose cocircular cells are triangulated to the least max
error (:func:`surfopt.evaluation.eq1.delaunay` with ``ties="max_error"``), the one of lower max
error: grid points are often cocircular, and a diagonal chosen blind to the heights across a
terrace can double the error a bound sees. Greedy's bracket breaks its ties the same way while it inserts (``ties="max_error"``), which
meets the bound with 3-5 % fewer points than pydelatin on Jacksboro and moon.

Error against n is monotone only roughly (one more vertex can raise the error a little), so the
answer is a *local* smallest n: the method meets the bound at n and, measured directly, not at
n - 1. Every trial is recorded in ``info["target"]["trials"]``. The search costs about
``log2(n)`` runs of the method (each within its own time limit), plus a few greedy runs.
"""

from __future__ import annotations

import dataclasses
import time

from ..evaluation.eq1 import delaunay, evaluate
from ..exceptions import ParameterError
from .problem import Problem, non_negative


def check_targets(target_rmse=None, target_max_error=None):
    """Validated ``(target_rmse, target_max_error)``; at least one must be given."""
    r = non_negative(target_rmse, "target_rmse")
    m = non_negative(target_max_error, "target_max_error")
    if r is None and m is None:
        raise ParameterError("target: give --target-rmse and/or --target-max-error")
    return r, m


#: Relative slack of a bound: the rounding of interpolated heights (an error that is exactly E
#: on integer heights, say, may be computed as E plus an ulp).
ROUNDING = 1e-12


def meets(ev, target_rmse=None, target_max_error=None) -> bool:
    """Whether an :class:`~surfopt.evaluation.eq1.Evaluation` meets the bounds, to the
    rounding of floating point (:data:`ROUNDING`; uncovered points fail)."""
    if ev.uncovered:
        return False
    if target_rmse is not None and ev.rmse > target_rmse * (1 + ROUNDING):
        return False
    if target_max_error is not None and ev.max_error > target_max_error * (1 + ROUNDING):
        return False
    return True


def smallest_n(
    surface,
    *,
    target_rmse=None,
    target_max_error=None,
    method: str = "greedy",
    n_max: int | None = None,
    fixed=None,
    progress=None,
    **run_options,
):
    """Search the smallest n at which ``method`` meets the error bounds.

    Parameters
    ----------
    surface : GridSurface
    target_rmse : float, optional
        Bound on ``sqrt(SSE / valid points)``, in height units.
    target_max_error : float, optional
        Bound on the largest abs vertical error, in height units.
    method : str
        Registered method.
    n_max : int, optional
        Largest n to consider (default: every valid point).
    fixed : array_like, optional
        As :func:`surfopt.optimize.optimize`.
    progress : callable, optional
        ``progress(fraction, message)`` after each trial (fraction: how narrow the bracket is).
    **run_options
        Passed to :func:`surfopt.optimize.optimize` (``seed``, ``time_limit``,
        ``triangulation``, ``heights``, ``in_loop``, method options).

    Returns
    -------
    result : Result
        The method's mesh at the n found, with ``info["target"]`` = ``{"rmse", "max_error",
        "n", "greedy_n", "trials": [[n, rmse, max_error, ok], ...], "seconds"}``.

    Raises
    ------
    ParameterError
        When even ``n_max`` vertices do not meet the bound.
    """
    from . import optimize
    from .greedy import run_greedy

    rmse_b, max_b = check_targets(target_rmse, target_max_error)
    t0 = time.perf_counter()
    n_valid = surface.n_valid
    base = Problem(surface, n_valid, fixed)
    k_fixed = len(base.fixed)
    n_top = n_valid if n_max is None else int(n_max)
    if not (k_fixed <= n_top <= n_valid):
        raise ParameterError(f"n: must be between {k_fixed} and {n_valid}, got {n_top}")
    trials: list = []

    # With a max-error bound greedy breaks cocircular ties by the max error as it inserts (the
    # threshold is then met with fewer points than pydelatin's).
    ties = None if max_b is None else "max_error"
    if ties is not None and method == "greedy":
        run_options.setdefault("ties", ties)

    def greedy_ok(n):
        tin, _ = run_greedy(Problem(surface, n, base.fixed), ties=ties)
        ev = evaluate(surface, tin.vertices_rc(), tin.triangles())
        return meets(ev, rmse_b, max_b)

    # 1. Greedy's n: the bracket's upper end.
    if max_b is not None and rmse_b is None:
        for stop in (max_b, max_b * (1 - 1e-9)):  # should the evaluator round further above
            tin, _ = run_greedy(Problem(surface, n_top, base.fixed), max_error=stop, ties=ties)
            g_hi = tin.n_vertices
            if greedy_ok(g_hi):
                break
            g_hi = None  # the threshold stop reached n_top without meeting it
    else:
        g_lo, g_hi, n = k_fixed - 1, None, max(k_fixed, 16)
        while g_hi is None:
            if greedy_ok(n):
                g_hi = n
            else:
                g_lo = n
                if n >= n_top:
                    break
                n = min(2 * n, n_top)
        while g_hi is not None and g_hi - g_lo > 1:
            mid = (g_lo + g_hi) // 2
            if greedy_ok(mid):
                g_hi = mid
            else:
                g_lo = mid
    greedy_n = g_hi

    def trial(n):
        res = optimize(surface, n, method=method, fixed=base.fixed, **run_options)
        res, ev = _fitted(surface, res, max_b)
        ok = meets(ev, rmse_b, max_b)
        trials.append([int(n), float(ev.rmse), float(ev.max_error), bool(ok)])
        return res, ok

    # 2. The method's n, bisected below (or, failing, above) greedy's.
    lo = k_fixed - 1  # known to fail (fewer points than the hull)
    hi = greedy_n if greedy_n is not None else n_top
    best, ok = trial(hi)
    while not ok:
        if hi >= n_top:
            raise ParameterError(
                f"target: {method} does not meet the bound even with n = {n_top} vertices"
            )
        lo = hi
        hi = min(n_top, hi + max(1, hi // 4))
        best, ok = trial(hi)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        res, ok = trial(mid)
        if ok:
            hi, best = mid, res
        else:
            lo = mid
        if progress is not None:
            progress(1.0 / max(hi - lo, 1), f"target: n in ({lo}, {hi}]")
    best.info = {
        **best.info,
        "target": {
            "rmse": rmse_b,
            "max_error": max_b,
            "n": int(hi),
            "greedy_n": None if greedy_n is None else int(greedy_n),
            "trials": trials,
            "seconds": time.perf_counter() - t0,
        },
    }
    return best


def _fitted(surface, res, max_b):
    """``(result, evaluation)``: the method's mesh, or with a max-error bound the Delaunay
    triangulation of its points fitted to the least max error when that errs less."""
    ev = evaluate(surface, res.vertices_rc, res.triangles, vertices_z=res.vertices_z)
    if max_b is None or res.vertices_rc.dtype.kind == "f":  # free positions: their own mesh
        return res, ev
    tris = delaunay(res.vertices_rc, surface, ties="max_error")
    alt = evaluate(surface, res.vertices_rc, tris, vertices_z=res.vertices_z)
    if (alt.max_error, alt.sse) < (ev.max_error, ev.sse):
        res = dataclasses.replace(res, triangles=tris, sse=alt.sse)
        return res, alt
    return res, ev
