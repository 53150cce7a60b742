"""Error-bound mode against pydelatin: the fewest points that meet a max-error bound.

Run: ``.venv/bin/python benchmarks/bench_error_bound.py [--only jacksboro moon motorcycle]
[--bounds 20 5 1]``.

For each surface and bound E, in one process:

* **pydelatin** ``Delatin(z, max_error=E)`` (no-data cells filled as
  :mod:`surfopt.baselines.pydelatin` fills them): its point count, and the max error and RMSE
  of its own triangles measured by our evaluator over the valid points;
* **our triangulation of pydelatin's points** (the Delaunay triangulation whose cocircular
  cells are triangulated to the least max error, ``delaunay(v, surface, ties="max_error")``):
  its max error, never above pydelatin's own on the same points;
* **surfopt** ``smallest_n(surface, target_max_error=E, method="greedy")`` (what ``surfopt
  convert --method greedy --target-max-error E`` runs): its n and the exported mesh's max
  error and RMSE, and its wall time.

Targets: our n <= pydelatin's n and our max error <= E (to 1e-12 relative: an error of exactly
E on integer heights may be computed an ulp above). pydelatin's max error is measured on the
valid points (the motorcycle map's no-data cells are filled for it, and its triangles over
filled holes err more on the valid points around them; its points are then evaluated on the
evaluator's triangulation). The machine may be shared: the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from surfopt.baselines.pydelatin import _filled
from surfopt.evaluation.eq1 import delaunay, evaluate
from surfopt.grid import GridSurface
from surfopt.optimize.target import smallest_n

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from inputs import jacksboro, motorcycle  # noqa: E402


def moon() -> GridSurface:
    import skimage

    return GridSurface.from_array(skimage.data.moon().astype(np.float64))


SURFACES = {"jacksboro": jacksboro, "moon": moon, "motorcycle": motorcycle}


def pydelatin_mesh(surface, bound):
    """pydelatin's points (row, col) and triangles for ``max_error=bound``, and its seconds."""
    from pydelatin import Delatin

    H = surface.shape[0]
    z = _filled(surface)
    t0 = time.perf_counter()
    d = Delatin(z, max_error=float(bound))
    sec = time.perf_counter() - t0
    xy = np.asarray(d.vertices)[:, :2]
    v = np.c_[(H - 1) - np.rint(xy[:, 1]).astype(np.int64), np.rint(xy[:, 0]).astype(np.int64)]
    return v, np.asarray(d.triangles, dtype=np.int64), sec


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", default=list(SURFACES))
    ap.add_argument("--bounds", nargs="*", type=float, default=[20.0, 5.0, 1.0])
    args = ap.parse_args()
    print(f"load average (1 min) {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(
        f"{'surface':>10} {'E':>6} | {'pydelatin n':>11} {'max':>8} {'rmse':>8} {'s':>6} | "
        f"{'ours on its pts':>15} | {'surfopt n':>9} {'max':>8} {'rmse':>8} {'s':>6} | n ratio"
    )
    for name in args.only:
        s = SURFACES[name]()
        for bound in args.bounds:
            v, t, pd_sec = pydelatin_mesh(s, bound)
            ok = s.valid[v[:, 0], v[:, 1]]
            theirs = evaluate(s, v[ok], None) if not ok.all() else evaluate(s, v, t)
            fit = delaunay(v[ok], s, ties="max_error")
            on_pts = evaluate(s, v[ok], fit)
            t0 = time.perf_counter()
            res = smallest_n(s, target_max_error=bound, method="greedy")
            sec = time.perf_counter() - t0
            ev = evaluate(s, res.vertices_rc, res.triangles)
            n = len(res.vertices_rc)
            print(
                f"{name:>10} {bound:>6g} | {len(v):>11} {theirs.max_error:>8.3f} "
                f"{theirs.rmse:>8.3f} {pd_sec:>6.2f} | {on_pts.max_error:>15.3f} | {n:>9} "
                f"{ev.max_error:>8.3f} {ev.rmse:>8.3f} {sec:>6.1f} | {n / len(v):.3f}"
                + ("" if ev.max_error <= bound * (1 + 1e-12) and n <= len(v) else "  MISSED"),
                flush=True,
            )
    print(f"load average (1 min) {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
