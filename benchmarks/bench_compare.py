"""Cost of the general mesh evaluator against Eq. (1)'s, and of one decimation, on jacksboro.

``surfopt.evaluation.meshscore.score_mesh`` handles off-grid vertices, overlaps and gaps, so it does more per
grid point than ``surfopt.evaluate``. Prints medians over repeats, measured in this process:

- ``evaluate`` and ``score_mesh`` on the same greedy mesh (n = 1 % of N), and their ratio;
- ``score_mesh`` on an Open3D-decimated mesh of the same size (gaps filled by distance transform);
- one Open3D and one fast-simplification decimation of the full grid mesh (the baselines' own
  cost, calibration excluded), as ratios to one ``score_mesh`` call.

    .venv/bin/python benchmarks/bench_compare.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import surfopt
from surfopt.baselines import decimators as external
from surfopt.evaluation.meshscore import grid_vertices, score_mesh
from timing import median_time  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        s = surfopt.GridSurface.from_array(d["elevation"])
    n = round(0.01 * s.n_valid)
    r = surfopt.optimize(s, n, method="greedy")
    verts = grid_vertices(s, r)
    score_mesh(s, verts, r.triangles)  # compile
    t_eval = median_time(lambda: surfopt.evaluate(s, r.vertices_rc, r.triangles), args.repeats)[0]
    t_score = median_time(lambda: score_mesh(s, verts, r.triangles), args.repeats)[0]
    print(f"jacksboro {s.shape[0]}x{s.shape[1]}, n = {n}")
    print(f"evaluate (Eq. 1)          {t_eval * 1e3:8.2f} ms")
    print(f"score_mesh, same mesh     {t_score * 1e3:8.2f} ms   ratio {t_score / t_eval:5.2f}x")
    mesh = external.grid_mesh(s)
    for backend in external.DECIMATORS:
        why = external.available(backend)
        if why:
            print(f"{backend}: skipped ({why})")
            continue
        t0 = time.perf_counter()
        v, f = external.decimate(backend, *mesh, 2 * n)
        t_dec = time.perf_counter() - t0
        t_off = median_time(lambda v=v, f=f: score_mesh(s, v, f), args.repeats)[0]
        print(
            f"{backend:20s} one decimation {t_dec:7.2f} s ({len(v)} vertices) = "
            f"{t_dec / t_off:7.0f}x score_mesh of its mesh ({t_off * 1e3:.2f} ms)"
        )


if __name__ == "__main__":
    main()
