"""SSE of the practical optimizer (``ega``) against pydelatin at equal n.

Run: ``.venv/bin/python benchmarks/bench_quality.py [--time-limit 20] [--only NAME ...]``
(without ``--time-limit``: the default run, until stalled or its cap).

Surfaces: jacksboro (matplotlib's DEM, n = 1 % of N), the motorcycle disparity map
(scikit-image, +inf = no data, n = 1 % of the valid points), the paper's function (30x30 over
[-2.5, 2.5]^2, z = -0.5 x exp(-(x^2 + y^2)), n = 160) and seeded synthetic surfaces from
``data_gen/synthetic_terrain.py`` (n = 1 %).

Every SSE is Eq. (1) from ``surfopt.evaluate`` at the same n:

* ``pydelatin``: greedy insertion ``variant="max_error"``, which picks pydelatin's vertex set
  (tests/test_greedy.py checks it); the ratio column is ours / this.
* ``real pydel``: the real pydelatin package through the ``pydelatin`` method (no-data cells
  filled, off-mask points replaced), measured on the Delaunay mesh of its points.
* ``greedy sse``: greedy insertion by triangle SSE, for reference.
* ``ega``: measured on the triangles it returns (a Delaunay triangulation of its points,
  cocircular ties broken canonically); ``qhull`` re-measures the same points on Qhull's
  Delaunay triangulation instead.

The machine may be shared: the load average is printed; the time column is wall time of the
whole ``optimize`` call.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import surfopt
from surfopt.grid import GridSurface
from surfopt.optimize.greedy import greedy_insert

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
from data_gen.synthetic_terrain import GENERATORS  # noqa: E402


def surfaces():
    from inputs import real_surfaces

    out = real_surfaces()
    for name, gen in GENERATORS.items():
        s = GridSurface.from_array(gen())
        out.append((f"{name} (seeded)", s, s.n_valid // 100))
    return out


def qhull_sse(s, v):
    """Eq. (1) of the points on Qhull's Delaunay triangulation (its own cocircular tie-break)."""
    from scipy.spatial import Delaunay

    v = v[np.lexsort((v[:, 1], v[:, 0]))]
    return surfopt.evaluate(s, v, Delaunay(v[:, ::-1].astype(np.float64)).simplices).sse


def real_pydelatin(s, n):
    r = surfopt.optimize(s, n, method="pydelatin")
    return r.sse


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--time-limit", type=float, default=None, help="seconds (default: ega's own budget)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", nargs="*", help="surface names (prefixes) to run")
    ap.add_argument("--option", action="append", default=[], help="key=value for ega")
    args = ap.parse_args()
    opts = {}
    for kv in args.option:
        k, v = kv.split("=", 1)
        opts[k] = eval(v, {}, {})  # benchmark-only convenience: numbers and booleans
    print(f"load average (1 min) {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"time limit {args.time_limit or 'default'} s; options {opts}")  # fmt: skip
    head = (f"{'surface':<18}{'shape':>11}{'n':>6}{'pydelatin':>12}{'real pydel':>12}"
            f"{'greedy sse':>12}{'ega':>12}{'ratio':>7}{'qhull':>7}{'time s':>8}")  # fmt: skip
    print(head)
    ratios = []
    for name, s, n in surfaces():
        if args.only and not any(name.startswith(o) for o in args.only):
            continue
        _, _, e_max = greedy_insert(s, n, "max_error")
        _, _, e_sse = greedy_insert(s, n, "sse")
        e_real = real_pydelatin(s, n)
        t0 = time.perf_counter()
        r = surfopt.optimize(s, n, method="ega", seed=args.seed, time_limit=args.time_limit, **opts)
        dt = time.perf_counter() - t0
        e = surfopt.evaluate(s, r.vertices_rc, r.triangles).sse
        e_q = qhull_sse(s, r.vertices_rc)
        assert r.n_vertices == n
        ratios.append(e / e_max)
        shape = f"{s.shape[0]}x{s.shape[1]}"
        print(f"{name:<18}{shape:>11}{n:>6}{e_max:>12.5g}{e_real:>12.5g}{e_sse:>12.5g}"
              f"{e:>12.5g}{e / e_max:>7.3f}{e_q / e_max:>7.3f}{dt:>8.1f}", flush=True)  # fmt: skip
    r = np.array(ratios)
    print(f"SSE ratio ega / pydelatin: median {np.median(r):.3f}, max {r.max():.3f} "
          f"(targets <= 0.5 and <= 0.65)")  # fmt: skip
    print(f"load average (1 min) {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
