"""Our SSE against CGAL's Lindstrom-Turk edge collapse, at equal n, on one evaluator.

Run: ``.venv/bin/python benchmarks/bench_vs_cgal.py [--time 9] [--seeds 0,1,2]
[--only jacksboro,moon] [--variants ega]``; ``--time 0`` runs each variant without a budget
(the default: its 5-s cap and stall rule).

The CGAL figures are CONSTANTS quoted from issue 14 (CGAL's Surface_mesh_simplification with
the Lindstrom-Turk cost and placement, measured by the issue's author on the same evaluator:
gap-penalised SSE, :func:`surfopt.evaluation.meshscore.score_mesh`); CGAL is not run here.
Each of our meshes is re-scored here with ``score_mesh`` (gaps and folds counted), so the
ratio is on the same evaluator. Variants, each with the same time limit:

- ``ega`` (the default, pure model: grid points, grid heights, Delaunay);
- ``ega+ddt+lsq`` (the model fitted after the search, as before issue 14);
- ``ega+ddt+lsq+loop`` (the search continued under the model with local updates);
- ``ega+free`` (``positions="free"``: vertices off the grid; the ``--quality best`` preset).

``--moves S``: instead, the in-loop search's speed on jacksboro from one start (greedy, then
DDT + least squares): the exchanges that re-fit the whole model per trial
(:func:`surfopt.optimize.exchange.exchange_loop`, the ``--in-loop`` of before) against the
local-update search (:func:`surfopt.optimize.model_search.model_search`), S seconds each:
trial moves per second and the SSE reached.

Per variant and surface it prints the median over the seeds of the SSE ratio to CGAL, the
wall seconds and the optimizer seconds at which the run's best SSE first reached CGAL's
(read off ``Result.history``; ``-`` when it never did).
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from surfopt.evaluation.meshscore import score_mesh
from surfopt.grid import GridSurface
from surfopt.optimize import optimize

#: CGAL Lindstrom-Turk SSE at these n, quoted from issue 14 (not measured here).
CGAL = {"jacksboro": 4.19e7, "moon": 2.23e6, "motorcycle": 8.58e4, "paper-f": 9.40e-4}

VARIANTS = {
    "ega": {},
    "ega+ddt+lsq": {"triangulation": "ddt", "heights": "lsq"},
    "ega+ddt+lsq+loop": {"triangulation": "ddt", "heights": "lsq", "in_loop": True},
    "ega+ddt+loop": {"triangulation": "ddt", "in_loop": True},  # grid heights, DDT
    "ega+free": {"positions": "free"},
}


def surfaces():
    import skimage
    import skimage.data
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        yield "jacksboro", GridSurface.from_array(d["elevation"]), 1386
    yield "moon", GridSurface.from_array(skimage.data.moon().astype(np.float64)), 2621
    path = os.path.join(os.path.dirname(skimage.__file__), "data", "motorcycle_disp.npz")
    with np.load(path) as d:  # +inf marks no data; n = 1 % of all 500 x 741 points
        yield "motorcycle", GridSurface.from_array(d["arr_0"].astype(np.float64)), 3705
    x = np.linspace(-2.5, 2.5, 30)
    X, Y = np.meshgrid(x, x)
    yield "paper-f", GridSurface.from_array(-0.5 * X * np.exp(-(X**2 + Y**2))), 160


def score(s, r):
    rc = np.asarray(r.vertices_rc, np.float64)
    z = r.vertices_z
    if z is None:
        z = s.z[rc[:, 0].astype(int), rc[:, 1].astype(int)]
    return score_mesh(s, np.c_[rc[:, 1], rc[:, 0], z], r.triangles)


def moves(seconds):
    from surfopt.optimize.budget import Termination
    from surfopt.optimize.exchange import exchange_loop
    from surfopt.optimize.model_search import model_search
    from surfopt.optimize.problem import Problem
    from surfopt.optimize.refine import fit_model

    name, s, n = next(surfaces())
    r = optimize(s, n, "greedy")
    v = r.vertices_rc
    tris, h, e0, _ = fit_model(s, v, None)
    model_search(s, v, tris, h, seconds=0.2)  # compile outside the clock
    print(f"{name}, n = {n}, start (greedy + ddt + lsq) SSE {e0:.4g}; {seconds:g} s each")
    p = Problem(s, n)
    exchange_loop(p, v, tris, h, e0, "ddt", "lsq", termination=Termination(time_limit=0.5))
    *_, e1, st1 = exchange_loop(p, v, tris, h, e0, "ddt", "lsq",
                                termination=Termination(time_limit=seconds))  # fmt: skip
    rate1 = st1["iterations"] / seconds
    print(f"  re-fit per trial (exchange_loop): {st1['iterations']} trials (batches), "
          f"{rate1:.1f} trials/s, SSE {e1:.4g}")  # fmt: skip
    *_, e2, st2 = model_search(s, v, tris, h, positions="grid", seconds=seconds)
    rate2 = st2["trials_per_second"]
    print(f"  local updates (model_search):     {st2['trials']} trials, "
          f"{rate2:.0f} trials/s, SSE {e2:.4g}")  # fmt: skip
    print(f"  speed-up {rate2 / max(rate1, 1e-9):.0f}x trials/s; SSE ratio {e2 / e1:.3f}")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--time", type=float, default=9.0, help="time limit per run (s)")
    ap.add_argument("--only", default=None, help="comma-separated surface names")
    ap.add_argument("--variants", default="ega,ega+ddt+lsq,ega+ddt+lsq+loop,ega+free")
    ap.add_argument("--moves", type=float, default=None, metavar="S")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds (medians over them)")
    args = ap.parse_args()
    if args.moves:
        return moves(args.moves)
    tiny = GridSurface.from_array(np.random.default_rng(0).normal(size=(16, 16)).cumsum(0))
    optimize(tiny, 12, "ega", time_limit=0.5, positions="free")  # compile outside the clock
    print("CGAL Lindstrom-Turk figures: constants quoted from issue 14, not run here.")
    print(f"time limit {args.time:g} s per run, 2-core machine shared with other jobs\n")
    only = None if args.only is None else set(args.only.split(","))
    seeds = [int(x) for x in args.seeds.split(",")]
    limit = args.time if args.time > 0 else None
    rows = []
    for name, s, n in surfaces():
        if only and name not in only:
            continue
        print(f"{name}: {s.shape[0]}x{s.shape[1]}, {s.n_valid} valid points, n = {n}, "
              f"seeds {args.seeds}")  # fmt: skip
        print(f"  {'variant':<20}{'SSE':>12}{'/ CGAL':>9}{'vertices':>9}{'gaps':>6}"
              f"{'folds':>6}{'seconds':>9}{'to CGAL':>9}")  # fmt: skip
        for label in args.variants.split(","):
            got = []
            for seed in seeds:
                t0 = time.perf_counter()
                r = optimize(s, n, "ega", seed=seed, time_limit=limit, **VARIANTS[label])
                t = time.perf_counter() - t0
                sc = score(s, r)
                reach = [h[1] for h in r.history if h[2] <= CGAL[name]]
                got.append((sc.sse, t, reach[0] if reach else np.inf, sc))
            sse = float(np.median([g[0] for g in got]))
            t = float(np.median([g[1] for g in got]))
            tc = float(np.median([g[2] for g in got]))
            sc = max((g[3] for g in got), key=lambda c: (c.gaps, c.folds))
            ratio = sse / CGAL[name]
            rows.append((name, label, ratio))
            tcs = f"{tc:9.2f}" if np.isfinite(tc) else f"{'-':>9}"
            print(f"  {label:<20}{sse:>12.4g}{ratio:>9.3f}{sc.n_vertices:>9}{sc.gaps:>6}"
                  f"{sc.folds:>6}{t:>9.2f}{tcs}", flush=True)  # fmt: skip
        print()
    for label in args.variants.split(","):
        rs = [r for _, lab, r in rows if lab == label]
        if rs:
            print(f"{label:<20} worst ratio to CGAL {max(rs):.3f}")


if __name__ == "__main__":
    main()
