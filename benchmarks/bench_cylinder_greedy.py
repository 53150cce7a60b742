"""Greedy on the full-turn cylinder against greedy on the cut-open grid, at the same n.

Run: ``.venv/bin/python benchmarks/bench_cylinder_greedy.py``.

Closed heads from ``data_gen/head_mesh.py`` (several seeds) unwrapped onto three grids, n from
1 % to 10 % of the grid (and 59 % on the smallest): the ratio of Eq. (1) of greedy on the
cylinder (the reported SSE, on the cylinder's one mesh) to that of greedy on the cut-open grid
(its own selection on the plane's one mesh), and the same for the first greedy run on the
cylinder alone (``info["greedy_runs"]["cylinder"]``). "worse" counts the ratios above 1.
"""

from __future__ import annotations

import os
import sys
import tempfile

import numpy as np

from surfopt import sse
from surfopt.io import read_surface
from surfopt.optimize import optimize
from surfopt.optimize.periodic import flat_problem
from surfopt.optimize.problem import Problem

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from data_gen.head_mesh import head_mesh  # noqa: E402


def ratios(lat, lon, grid, seeds, ns, folder):
    out = {}
    for seed in seeds:
        path = os.path.join(folder, f"head{seed}_{lat}.ply")
        head_mesh(np.random.default_rng(seed), n_lat=lat, n_lon=lon).export(path)
        s = read_surface(path, grid=grid)
        flat = flat_problem(Problem(s, 40)).surface
        for n in ns(int(s.valid.sum())):
            cut = sse(flat, optimize(flat, n, method="greedy").vertices_rc)
            r = optimize(s, n, method="greedy")
            out.setdefault(n, []).append((r.sse / cut, r.info["greedy_runs"]["cylinder"] / cut))
    for n, v in out.items():
        a = np.array(v)
        print(
            f"{grid:7s} n={n:5d}: cylinder {a[:, 0].min():.2f}-{a[:, 0].max():.2f}x (median "
            f"{np.median(a[:, 0]):.2f}, worse {int((a[:, 0] > 1 + 1e-9).sum())}/{len(a)}); first "
            f"run alone {a[:, 1].min():.2f}-{a[:, 1].max():.2f}x (worse "
            f"{int((a[:, 1] > 1 + 1e-9).sum())}/{len(a)})",
            flush=True,
        )


def main():
    share = lambda nv: [int(round(f * nv)) for f in (0.01, 0.02, 0.03, 0.05, 0.10)]  # noqa: E731
    with tempfile.TemporaryDirectory() as d:
        ratios(32, 64, "32x64", range(8), lambda nv: [20, 41, 60, 102, 205, 1200], d)
        ratios(48, 96, "48x96", range(4), share, d)
        ratios(48, 96, "64x128", range(4), share, d)


if __name__ == "__main__":
    main()
