"""``ega`` then ``--triangulation ddt --heights lsq`` against plain ``ega`` at equal wall time.

Run: ``.venv/bin/python benchmarks/bench_quality_preset.py [--seconds 10] [--only NAME ...]``.

For each surface of ``bench_time_to_quality.py``, in one process: ``ega+ddt+lsq`` with a
time limit of ``--seconds`` (the refinement runs after the method and adds its own time), then
plain ``ega`` with a time limit equal to the first run's whole wall time. Prints both SSEs and
their ratio (below 1: the refined model is worth its time), and the refinement's share of the
wall time. This decides ``--quality best``. The machine may be shared: quote ratios.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import surfopt  # noqa: E402
from bench_time_to_quality import surfaces  # noqa: E402
from surfopt.grid import GridSurface  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--only", nargs="*")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    tiny = GridSurface.from_array(np.random.default_rng(0).random((20, 20)))
    surfopt.optimize(tiny, 20, max_evaluations=3000, triangulation="ddt", heights="lsq")
    ratios = []
    for name, s, n in surfaces():
        if args.only and name not in args.only:
            continue
        t0 = time.perf_counter()
        best = surfopt.optimize(
            s, n, seed=0, time_limit=args.seconds, triangulation="ddt", heights="lsq"
        )
        wall = time.perf_counter() - t0
        t1 = time.perf_counter()
        plain = surfopt.optimize(s, n, seed=0, time_limit=wall)
        wall_plain = time.perf_counter() - t1
        ratios.append(best.sse / plain.sse)
        print(
            f"{name:13s} n {n:5d}: ega+ddt+lsq {best.sse:.5g} in {wall:5.2f} s; ega "
            f"{plain.sse:.5g} in {wall_plain:5.2f} s; ratio {ratios[-1]:.4f}",
            flush=True,
        )
    if ratios:
        print(f"median ratio ega+ddt+lsq / ega at equal wall time: {np.median(ratios):.4f}")


if __name__ == "__main__":
    main()
