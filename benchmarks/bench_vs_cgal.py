"""Our SSE against CGAL's Lindstrom-Turk edge collapse, at equal n, on one evaluator.

Run: ``.venv/bin/python benchmarks/bench_vs_cgal.py [--time 9] [--only jacksboro,moon]``.

The CGAL figures are CONSTANTS quoted from issue 14 (CGAL's Surface_mesh_simplification with
the Lindstrom-Turk cost and placement, measured by the issue's author on the same evaluator:
gap-penalised SSE, :func:`surfopt.evaluation.meshscore.score_mesh`); CGAL is not run here.
Each of our meshes is re-scored here with ``score_mesh`` (gaps and folds counted), so the
ratio is on the same evaluator. Variants, each with the same time limit:

- ``ega`` (the default, pure model: grid points, grid heights, Delaunay);
- ``ega+ddt+lsq`` (the model fitted after the search, as before issue 14);
- ``ega+ddt+lsq+loop`` (the search continued under the model with local updates);
- ``ega+free`` (``positions="free"``: vertices off the grid; the ``--quality best`` preset).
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


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--time", type=float, default=9.0, help="time limit per run (s)")
    ap.add_argument("--only", default=None, help="comma-separated surface names")
    ap.add_argument("--variants", default=",".join(VARIANTS))
    args = ap.parse_args()
    tiny = GridSurface.from_array(np.random.default_rng(0).normal(size=(16, 16)).cumsum(0))
    optimize(tiny, 12, "ega", time_limit=0.5, positions="free")  # compile outside the clock
    print("CGAL Lindstrom-Turk figures: constants quoted from issue 14, not run here.")
    print(f"time limit {args.time:g} s per run, 2-core machine shared with other jobs\n")
    only = None if args.only is None else set(args.only.split(","))
    rows = []
    for name, s, n in surfaces():
        if only and name not in only:
            continue
        print(f"{name}: {s.shape[0]}x{s.shape[1]}, {s.n_valid} valid points, n = {n}")
        print(f"  {'variant':<20}{'SSE':>12}{'/ CGAL':>9}{'vertices':>9}{'gaps':>6}"
              f"{'folds':>6}{'seconds':>9}")  # fmt: skip
        for label in args.variants.split(","):
            t0 = time.perf_counter()
            r = optimize(s, n, "ega", time_limit=args.time, **VARIANTS[label])
            t = time.perf_counter() - t0
            sc = score(s, r)
            ratio = sc.sse / CGAL[name]
            rows.append((name, label, ratio))
            print(f"  {label:<20}{sc.sse:>12.4g}{ratio:>9.3f}{sc.n_vertices:>9}{sc.gaps:>6}"
                  f"{sc.folds:>6}{t:>9.2f}")  # fmt: skip
        print()
    for label in args.variants.split(","):
        rs = [r for _, lab, r in rows if lab == label]
        if rs:
            print(f"{label:<20} worst ratio to CGAL {max(rs):.3f}")


if __name__ == "__main__":
    main()
