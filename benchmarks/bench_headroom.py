"""Headroom of the pure model: the best SSE the default search reaches with long runs and
several seeds, against CGAL Lindstrom-Turk's SSE and the default's 5-s result.

Run (short, about a minute): ``.venv/bin/python benchmarks/bench_headroom.py``.

The long study (about 25 minutes on two cores)::

    .venv/bin/python benchmarks/bench_headroom.py --seconds 60,180 --seeds 0,1,2

For each surface (Jacksboro and moon at the n of ``bench_vs_cgal.py``) and each seed, one
run of the default ``ega`` (grid vertices, grid heights, Delaunay, Eq. (1)) per time limit;
the SSE it reached at each earlier second is read off its history, so the curve shows where
the search flattens. The best over all runs and seeds is the headroom figure: no budget we
tried went below it. The machine may be shared: the load average is printed; the SSE of a
time-limited run depends on it.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import surfopt  # noqa: E402
from bench_vs_cgal import CGAL, surfaces  # noqa: E402


def sse_at(history, seconds):
    """Best SSE of a run's history (rows [evaluations, seconds, sse]) by ``seconds``."""
    got = [h[2] for h in history if h[1] <= seconds]
    return min(got) if got else np.inf


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", default="5,15", help="comma-separated time limits")
    ap.add_argument("--seeds", default="0", help="comma-separated seeds")
    ap.add_argument("--only", default="jacksboro,moon")
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()
    limits = [float(x) for x in args.seconds.split(",")]
    seeds = [int(x) for x in args.seeds.split(",")]
    only = set(args.only.split(","))
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    marks = sorted({1.0, 2.0, 5.0, *limits})
    for name, s, n in surfaces():
        if name not in only:
            continue
        cg = CGAL[name]
        print(f"{name}: n = {n}, CGAL LT SSE {cg:.4g}; SSE / CGAL at " +
              ", ".join(f"{m:g} s" for m in marks), flush=True)  # fmt: skip
        best = np.inf
        for lim in limits:
            for seed in seeds:
                r = surfopt.optimize(s, n, seed=seed, time_limit=lim, workers=args.workers)
                best = min(best, r.sse)
                at = [sse_at(r.history, m) / cg for m in marks if m <= lim]
                print(f"  limit {lim:5g} s seed {seed}: final {r.sse / cg:.4f} "
                      f"({r.evaluations} evaluations); curve " +
                      " ".join(f"{a:.4f}" for a in at), flush=True)  # fmt: skip
        print(f"  headroom: best SSE {best:.5g} = {best / cg:.4f} x CGAL LT", flush=True)


if __name__ == "__main__":
    main()
