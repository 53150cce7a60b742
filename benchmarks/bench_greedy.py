"""Greedy insertion vs pydelatin (hmm) at equal n: median times, their ratio, SSE and max error.

Run: ``.venv/bin/python benchmarks/bench_greedy.py [--repeat 5]``. Both meshes are measured
with :func:`surfopt.evaluate`; pydelatin's on its own triangles. Ratios are ours / pydelatin's.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
from matplotlib import cbook
from pydelatin import Delatin

import surfopt
from surfopt.grid import GridSurface
from surfopt.optimize.greedy import greedy_insert

# data_gen/ is a folder of scripts, not a package: make it importable from the repo root.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from data_gen.synthetic_terrain import hills  # noqa: E402

from timing import median_time  # noqa: E402


def delatin(z, n):
    d = Delatin(z, max_points=n, max_error=0.0)
    p = d.vertices
    v = np.c_[z.shape[0] - 1 - p[:, 1], p[:, 0]].astype(np.int64)
    return v, d.triangles.astype(np.int64)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    jz = cbook.get_sample_data("jacksboro_fault_dem.npz")["elevation"].astype(np.float64)
    cases = [("jacksboro 344x403", jz, 1000), ("jacksboro 344x403", jz, jz.size // 100)]
    sz = hills()
    cases.append(("synthetic 512x512", sz, sz.size // 100))
    greedy_insert(GridSurface.from_array(jz), 20)  # compile / load the numba cache
    delatin(jz, 20)
    print(
        f"{'surface':<20}{'n':>6}{'variant':>11}{'ours ms':>10}{'pydel ms':>10}{'t ratio':>9}"
        f"{'SSE ratio':>11}{'maxerr ratio':>14}"
    )
    for name, z, n in cases:
        s = GridSurface.from_array(z)
        tp, (pv, pt) = median_time(lambda z=z, n=n: delatin(z, n), args.repeat)
        ref = surfopt.evaluate(s, pv, pt)
        for variant in ("max_error", "sse"):
            to, (v, t, _) = median_time(
                lambda s=s, n=n, variant=variant: greedy_insert(s, n, variant), args.repeat
            )
            ev = surfopt.evaluate(s, v, t)
            print(
                f"{name:<20}{n:>6}{variant:>11}{1e3 * to:>10.1f}{1e3 * tp:>10.1f}{to / tp:>9.2f}"
                f"{ev.sse / ref.sse:>11.3f}{ev.max_error / ref.max_error:>14.3f}"
            )


if __name__ == "__main__":
    main()
