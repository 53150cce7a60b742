"""Beyond the paper's model: data-dependent triangulation, least-squares heights, and a selection
optimised for them.

The paper scores a selection on its Delaunay triangulation with the grid's heights at the
vertices. Two relaxations keep the mesh a fold-free height field with exactly the selected
vertices, and lower Eq. (1) at the same n:

``triangulation="ddt"``
    Edge flips that lower the SSE (:mod:`surfopt.engine.ddt`, Dyn-Levin-Rippa), started from
    Delaunay.
``heights="lsq"``
    Vertex heights solving the least-squares problem on the triangulation
    (:mod:`surfopt.optimize.lsq`).

With both, flips and heights alternate (flips judged with the current heights, then heights
re-solved on the new triangulation) until a round gains less than :data:`ROUND_RTOL`; each step
can only lower Eq. (1), so the result is never worse than either alone from the same start.

``in_loop`` (seconds) also moves the selection under that model, instead of only polishing the
method's selection at the end: repeated exchanges remove the vertices whose removal costs least
(their star re-triangulated by the engine's Delaunay ear clipping, neighbours' heights kept:
:func:`surfopt.engine.fixed.removal_cost`) and insert the worst point of the triangles of
largest SSE, the model is re-fitted (Delaunay -> flips <-> heights), and the exchange is kept
only when Eq. (1) went down; otherwise the batch is halved and, at one pair, the pair is put on
a tabu list for a while. So the loop is anytime and never worse than the polished start.

``refine(problem, result, ...)`` is applied by :func:`surfopt.optimize.optimize` after the
method when any of these options is set; method spec strings such as ``greedy+ddt+lsq+loop`` in
``surfopt compare`` map onto them (:func:`parse_spec`).
"""

from __future__ import annotations

import time

import numpy as np

from ..engine.ddt import Ddt
from ..engine.fixed import removal_costs, worst_points
from ..evaluation.eq1 import delaunay
from ..exceptions import ParameterError
from .lsq import lsq_heights
from .problem import Problem, Result

TRIANGULATIONS = ("delaunay", "ddt")
HEIGHTS = ("grid", "lsq")
#: Alternation of flips and heights stops once a round gains less than this share of the SSE.
ROUND_RTOL = 1e-4
MAX_ROUNDS = 8
#: In-loop budget (seconds) when ``in_loop=True`` and the run has no time limit.
DEFAULT_LOOP_SECONDS = 5.0
#: Modifiers of a method spec string (``greedy+ddt+lsq+loop``).
SPEC_MODIFIERS = ("ddt", "lsq", "loop", "paper")


def check_options(triangulation="delaunay", heights="grid", in_loop=None):
    """Validate the refinement options; returns ``(triangulation, heights, loop_seconds)``.

    ``in_loop``: None / False / 0 (off), True (the default budget), or seconds.
    """
    if triangulation is None:
        triangulation = "delaunay"
    if heights is None:
        heights = "grid"
    if triangulation not in TRIANGULATIONS:
        raise ParameterError(
            f"triangulation: must be one of {', '.join(TRIANGULATIONS)}, got {triangulation!r}"
        )
    if heights not in HEIGHTS:
        raise ParameterError(f"heights: must be one of {', '.join(HEIGHTS)}, got {heights!r}")
    if in_loop is None or in_loop is False:
        loop = None
    elif in_loop is True:
        loop = True
    else:
        try:
            loop = float(in_loop)
        except (TypeError, ValueError):
            raise ParameterError(f"in_loop: must be a number of seconds, got {in_loop!r}") from None
        if not np.isfinite(loop) or loop < 0:
            raise ParameterError(
                f"in_loop: must be a non-negative number of seconds, got {in_loop!r}"
            )
        loop = loop or None
    if loop is not None and triangulation == "delaunay" and heights == "grid":
        raise ParameterError(
            "in_loop: needs --triangulation ddt and/or --heights lsq (the plain model is what "
            "the methods themselves optimise)"
        )
    return triangulation, heights, loop


def is_active(triangulation="delaunay", heights="grid", in_loop=None) -> bool:
    """Whether these options change anything over the paper's model."""
    t, h, loop = check_options(triangulation, heights, in_loop)
    return t != "delaunay" or h != "grid" or loop is not None


def parse_spec(spec: str) -> tuple[str, dict]:
    """``"greedy+ddt+lsq+loop"`` -> ``("greedy", {"triangulation": "ddt", "heights": "lsq",
    "in_loop": True})``. ``loop=S`` gives a budget of S seconds.

    >>> parse_spec("greedy+lsq")
    ('greedy', {'heights': 'lsq'})
    >>> parse_spec("ega+ddt+loop=3")
    ('ega', {'triangulation': 'ddt', 'in_loop': 3.0})
    """
    parts = [p.strip() for p in str(spec).split("+")]
    base, mods = parts[0], parts[1:]
    opts: dict = {}
    for m in mods:
        name, _, value = m.partition("=")
        if name not in SPEC_MODIFIERS or (value and name != "loop"):
            raise ParameterError(
                f"method {spec!r}: unknown modifier {m!r}; use +ddt, +lsq, +loop, +loop=SECONDS or +paper"
            )
        if name == "paper":  # ega+paper: the paper's pure EGA preset
            opts["preset"] = "paper"
        elif name == "ddt":
            opts["triangulation"] = "ddt"
        elif name == "lsq":
            opts["heights"] = "lsq"
        else:
            try:
                opts["in_loop"] = float(value) if value else True
            except ValueError:
                raise ParameterError(f"method {spec!r}: +loop=SECONDS needs a number") from None
    if not base:
        raise ParameterError(f"method {spec!r}: no base method before the modifiers")
    return base, opts


def fit_model(
    surface,
    vertices_rc,
    triangles=None,
    *,
    triangulation="ddt",
    heights="lsq",
    max_rounds=MAX_ROUNDS,
):
    """The best mesh of a fixed vertex set under the chosen model.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int
    triangles : ndarray of shape (m, 3), int, optional
        Starting triangulation (default: Delaunay).
    triangulation : {"delaunay", "ddt"}
    heights : {"grid", "lsq"}
    max_rounds : int
        Flip/height alternations at most (with both).

    Returns
    -------
    triangles : ndarray of shape (m, 3), int64
    vertices_z : ndarray of shape (n,), float64, or None (grid heights)
    sse : float
        Eq. (1) of that mesh (the order-free per-triangle sum; equal to
        :func:`surfopt.evaluation.eq1.evaluate` up to rounding).
    stages : dict
        SSE after each stage, and the flips and rounds spent.
    """
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    tris = delaunay(v) if triangles is None or len(triangles) == 0 else np.asarray(triangles)
    d = Ddt(surface, v, tris)
    stages = {"start": d.sse(), "flips": 0, "rounds": 0}
    h = None
    if triangulation == "ddt":
        stages["flips"] += d.optimize()
        stages["ddt"] = d.sse()
    if heights == "lsq":
        for _ in range(max_rounds):
            before = d.sse()
            h = lsq_heights(surface, v, d.tv, hull=d.tn < 0)
            d.set_heights(h)
            stages["rounds"] += 1
            if triangulation != "ddt":
                break
            stages["flips"] += d.optimize()
            if before - d.sse() <= ROUND_RTOL * before:
                break
        stages["lsq"] = d.sse()
    return d.triangles(), h, d.sse(), stages


def refine(
    problem: Problem,
    result: Result,
    triangulation="delaunay",
    heights="grid",
    in_loop=None,
    *,
    termination=None,
    rng=None,
    progress=None,
) -> Result:
    """Re-fit a method's selection under the richer model (and optionally move it).

    Parameters
    ----------
    problem : Problem
    result : Result
        The method's answer; only its selection is used (flips start from Delaunay).
    triangulation : {"delaunay", "ddt"}
    heights : {"grid", "lsq"}
    in_loop : None, bool or float
        Seconds of selection exchanges under the model (True: the remaining time limit of
        ``termination``, or :data:`DEFAULT_LOOP_SECONDS`).
    termination : Termination, optional
    rng : numpy.random.Generator, optional
        Unused (the refinement is deterministic); accepted for a uniform signature.
    progress : callable, optional

    Returns
    -------
    Result
        The same object, with ``triangles``, ``vertices_z`` (None for grid heights) and
        ``sse`` replaced and ``info["refine"]`` describing the stages.
    """
    triangulation, heights, loop = check_options(triangulation, heights, in_loop)
    t0 = time.perf_counter()
    v = np.asarray(result.vertices_rc, dtype=np.int64).reshape(-1, 2)
    # Always from the Delaunay triangulation, whatever the method triangulated: the same
    # selection then gets the same refined mesh.
    tris, h, e, stages = fit_model(
        problem.surface, v, None, triangulation=triangulation, heights=heights
    )
    info = {
        "triangulation": triangulation,
        "heights": heights,
        "sse_method": float(result.sse) if result.sse is not None else None,
        "sse_polished": float(e),
        "flips": int(stages["flips"]),
        "rounds": int(stages["rounds"]),
    }
    if loop is not None:
        if loop is True:
            left = None
            if termination is not None and termination.time_limit is not None:
                left = termination.time_limit - termination.elapsed()
            loop = DEFAULT_LOOP_SECONDS if left is None else max(left, 0.0)
        v, tris, h, e, stats = exchange_loop(
            problem, v, tris, h, e, triangulation, heights, seconds=loop, progress=progress
        )
        info["in_loop"] = {"seconds": float(loop), **stats}
        info["sse_loop"] = float(e)
    info["seconds"] = time.perf_counter() - t0
    result.vertices_rc, result.triangles, result.vertices_z, result.sse = v, tris, h, e
    result.info = {**result.info, "refine": info}
    result.history.append(
        [int(result.evaluations), float(result.seconds + info["seconds"]), float(e)]
    )
    return result


def exchange_loop(
    problem: Problem,
    v,
    tris,
    h,
    sse,
    triangulation,
    heights,
    *,
    seconds: float,
    batch: float = 0.02,
    tabu: int = 6,
    progress=None,
):
    """Exchange vertices under the model for ``seconds``; keep only exchanges that help.

    Parameters
    ----------
    problem : Problem
    v : ndarray of shape (n, 2), int64
    tris : ndarray of shape (m, 3), int64
    h : ndarray of shape (n,), float64, or None
    sse : float
        Eq. (1) of ``(v, tris, h)``.
    triangulation, heights : str
    seconds : float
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
    t_end = time.perf_counter() + seconds
    H, W = s.shape
    fixed = problem.fixed_mask()
    n = len(v)
    n_free = int(n - fixed[v[:, 0], v[:, 1]].sum())
    k_max = max(1, int(round(0.1 * n_free)))
    k = max(1, int(round(batch * n_free)))
    barred = np.zeros((H, W), dtype=np.int64)  # iteration until which a point is tabu
    it = accepted = exchanged = 0
    while n_free > 0 and time.perf_counter() < t_end:
        it += 1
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
        if progress is not None:
            frac = 1.0 - max(t_end - time.perf_counter(), 0.0) / max(seconds, 1e-9)
            progress(min(frac, 1.0), f"in-loop: SSE {sse:.6g}, {accepted}/{it} kept")
    return v, tris, h, sse, {"iterations": it, "accepted": accepted, "exchanged": exchanged}


def _neighbours(tv: np.ndarray, n: int) -> list:
    """Vertex -> array of its neighbours (each listed twice: once per incident edge side)."""
    a = np.r_[tv[:, 0], tv[:, 1], tv[:, 2], tv[:, 1], tv[:, 2], tv[:, 0]]
    b = np.r_[tv[:, 1], tv[:, 2], tv[:, 0], tv[:, 0], tv[:, 1], tv[:, 2]]
    order = np.argsort(a, kind="stable")
    b = b[order]
    cuts = np.searchsorted(a[order], np.arange(n + 1))
    return np.split(b, cuts[1:-1])
