"""``pydelatin`` as a registered method: the greedy terrain mesher users know, at exactly n points.

pydelatin (a binding of the hmm / delatin greedy insertion) selects grid points, so its mesh is
scored like ours: Eq. (1) on the Delaunay triangulation of its points. How a run becomes
exactly ``n`` valid points, deterministically:

1. No-data cells are filled (pydelatin needs a full grid; see :func:`_filled`), and the
   heights are shifted to start at 0 (pydelatin works in float32).
2. ``Delatin(z, max_error=0, max_points=m)`` inserts the worst point until ``m`` points, in an
   order that does not depend on ``m`` (greedy insertion stopped later). On a full grid
   ``m = n`` gives exactly ``n`` points, so no ``max_error`` bisection is needed. Where some of
   its points fall on no-data cells, ``m`` is raised (proportional steps, at most 8 runs) until
   its first ``m`` points hold ``n`` valid ones.
3. Points on no-data cells are dropped; the fixed points (the hull of the valid points) are put
   first; the others follow in pydelatin's insertion order, cut at ``n``.
4. If fewer than ``n`` remain (pydelatin's mesh became exact earlier, as on a plane, or the
   budget cut it short), the missing ones are the valid points of largest absolute error on the
   Delaunay triangulation of the kept ones (ties: row-major order), in one batch
   (:func:`surfopt.optimize.fill.top_up`).

The budget: each point pydelatin inserts is one evaluation, so ``max_evaluations`` caps ``m``;
one pydelatin call cannot be interrupted, so a time limit is checked before each call (step 2
makes a second call only when the first fell short on no-data cells). ``Result.info`` records
how many points each step dropped or added, and ``stopped_by``.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from ..optimize.fill import top_up
from ..optimize.problem import Problem, Result
from ..optimize.registry import register


def _filled(surface) -> np.ndarray:
    """The heights with no-data cells filled, shifted to start at 0.

    Inside the hull of the valid cells bordering no data, a hole gets the linear interpolation
    of its border (as a user filling holes before pydelatin would); outside it, the nearest
    filled height. A nearest-valid fill alone creates step edges inside the holes, which
    pydelatin then spends about half its points on (motorcycle map at 1 %: 6x greedy's SSE
    instead of 1.2x).
    """
    z, valid = surface.z, surface.valid
    if valid.all():
        return z - z.min()
    from scipy.interpolate import LinearNDInterpolator
    from scipy.ndimage import binary_dilation, distance_transform_edt

    out = z.copy()
    border = valid & binary_dilation(~valid)
    rr, cc = np.nonzero(border)
    ir, ic = np.nonzero(~valid)
    try:
        f = LinearNDInterpolator(np.c_[cc, rr].astype(np.float64), z[rr, cc])
        out[ir, ic] = f(ic.astype(np.float64), ir.astype(np.float64))
    except Exception:  # too few or collinear border cells: the nearest fill below does it all
        pass
    bad = ~np.isfinite(out)
    if bad.any():
        _, (jr, jc) = distance_transform_edt(bad, return_indices=True)
        out[bad] = out[jr[bad], jc[bad]]
    return out - out.min()


def pydelatin_points(surface, m: int) -> np.ndarray:
    """pydelatin's first ``m`` (or fewer) points: (k, 2) int64 (row, col) in insertion order."""
    try:
        from pydelatin import Delatin
    except ImportError as exc:
        raise ParameterError(
            "method: pydelatin is not installed (pip install pydelatin, or surfopt[baselines])"
        ) from exc
    H, W = surface.shape
    tin = Delatin(_filled(surface), max_error=0.0, max_points=int(m))
    xy = np.asarray(tin.vertices)[:, :2]
    # pydelatin's y axis points up the raster: y = H - 1 - row.
    cols = np.rint(xy[:, 0]).astype(np.int64)
    rows = (H - 1) - np.rint(xy[:, 1]).astype(np.int64)
    return np.c_[rows, cols]


def _valid_points(surface, n: int, termination=None, max_runs: int = 8):
    """pydelatin's points on valid cells, from a run long enough to hold ``n`` of them.

    Returns
    -------
    points : ndarray of shape (k, 2), int64
        Valid points in insertion order.
    raw : int
        Points of the last run (valid or not).
    runs : int
    """
    cap = None if termination is None else termination.max_evaluations
    m = n if cap is None else max(min(n, cap), 3)
    total = surface.n_points
    run = 0
    pts = np.zeros((0, 2), np.int64)
    ok = pts
    while run < max_runs:
        if run and termination is not None and termination.done():
            break
        run += 1
        pts = pydelatin_points(surface, m)
        ok = pts[surface.valid[pts[:, 0], pts[:, 1]]]
        if len(ok) >= n or len(pts) < m or m >= total:
            break
        grown = int(np.ceil(m * 1.05 * n / max(len(ok), 1)))
        m = min(total, grown if cap is None else min(grown, cap))
        if m <= len(pts):
            break  # the evaluation budget allows no longer run
    if termination is not None:
        termination.spend(len(pts))
    return ok, len(pts), run


@register(
    "pydelatin", "pydelatin (hmm/delatin greedy insertion), trimmed or topped up to exactly n"
)
def pydelatin(problem: Problem, *, rng, termination, progress=None) -> Result:
    """Registered method ``pydelatin``; deterministic (``rng`` is unused). The budget caps the
    points pydelatin inserts (see the module docstring)."""
    surface = problem.surface
    H, W = surface.shape
    pts, n_raw, runs = _valid_points(surface, problem.n, termination)
    fixed = problem.fixed
    flat = np.concatenate([fixed[:, 0] * W + fixed[:, 1], pts[:, 0] * W + pts[:, 1]])
    _, first = np.unique(flat, return_index=True)
    flat = flat[np.sort(first)]  # fixed first, then pydelatin's insertion order, no repeats
    trimmed = max(0, len(flat) - problem.n)
    flat = flat[: problem.n]  # drops the last-inserted
    flat, topped = top_up(problem, flat)
    if topped:
        termination.done()  # names the budget, if it cut pydelatin short
    termination.stop("completed")
    if progress is not None:
        progress(1.0, f"pydelatin: {problem.n} points")
    return Result(
        np.c_[flat // W, flat % W].astype(np.int64),
        None,
        np.nan,
        evaluations=n_raw,
        info={
            "pydelatin_points": int(n_raw),
            "pydelatin_runs": int(runs),
            "dropped_no_data": int(n_raw - len(pts)),
            "trimmed": int(trimmed),
            "topped_up": int(topped),
        },
    )
