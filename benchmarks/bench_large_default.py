"""The default ``ega`` on a large grid without tiles: within its cap, and how far below greedy.

Run: ``.venv/bin/python benchmarks/bench_large_default.py [--sizes 4096 8192]``.

For each size N, an fbm terrain of N x N points (``data_gen/synthetic_terrain.py``) at
n = 0.1 %: greedy insertion, then the default run (no budget: the stall rule and the
size-scaled cap of :func:`surfopt.optimize.budget.default_time_cap`), in one process. Prints
the wall times, the cap, and the default's SSE as a ratio to greedy's (issue 12's target at
8192²: within the cap, at most 0.7x). The machine is shared: the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import surfopt
from surfopt.grid import GridSurface
from surfopt.optimize.budget import default_time_cap

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from data_gen.synthetic_terrain import fbm  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4096, 8192])
    args = ap.parse_args(argv)
    print(f"load average (1 min) {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'grid':>7}{'n':>8}{'greedy s':>10}{'default s':>11}{'cap s':>8}{'SSE / greedy':>14}")
    for N in args.sizes:
        s = GridSurface.from_array(fbm(N, N))
        n = N * N // 1000
        t0 = time.perf_counter()
        g = surfopt.optimize(s, n, method="greedy")
        t1 = time.perf_counter()
        r = surfopt.optimize(s, n, seed=0)
        t2 = time.perf_counter()
        cap = default_time_cap(N * N)
        print(
            f"{N:>6}²{n:>8}{t1 - t0:>10.1f}{t2 - t1:>11.1f}{cap:>8.1f}{r.sse / g.sse:>14.3f}"
            f"   stopped_by {r.info['stopped_by']}"
        )
        del s, g, r


if __name__ == "__main__":
    main()
