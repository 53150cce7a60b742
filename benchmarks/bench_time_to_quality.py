"""Time to quality of the default ``ega``: the stall-stopped default run against a long run.

Run: ``.venv/bin/python benchmarks/bench_time_to_quality.py [--long 20] [--repeats 3]
[--only NAME ...] [--simulate]``.

For each surface (jacksboro DEM, n = 1 % of the valid points; the motorcycle disparity map,
n = 1 %; the paper's 30x30 function, n = 160), in one process:

* the **default** run, ``surfopt.optimize(s, n)`` with no budget (it stops when stalled, at
  most 20 s): its wall time (median of ``--repeats`` seeds) and SSE;
* the **long** run, ``time_limit = --long`` seconds (20 s: the old default), same seeds.

It prints the default's median wall time and the ratio of SSEs (default / long, median over
the seeds), the issue-12 targets being <= 5 s and <= 1.02. ``--simulate`` also replays the
long runs' histories under other stall rules (window per vertex x relative gain), since the
rule depends only on (evaluations, best SSE) events: where each would have stopped and at
what SSE ratio. The machine may be shared: the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

import surfopt
from surfopt.grid import GridSurface


def surfaces():
    import skimage
    from matplotlib import cbook

    out = []
    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        jz = d["elevation"].astype(np.float64)
    s = GridSurface.from_array(jz)
    out.append(("jacksboro", s, s.n_valid // 100))
    path = os.path.join(os.path.dirname(skimage.__file__), "data", "motorcycle_disp.npz")
    with np.load(path) as d:
        m = d[d.files[0]].astype(np.float64)
    s = GridSurface.from_array(m)  # +inf marks no data
    out.append(("motorcycle", s, s.n_valid // 100))
    x = np.linspace(-2.5, 2.5, 30)
    X, Y = np.meshgrid(x, x)
    out.append(("paper f(x,y)", GridSurface.from_array(-0.5 * X * np.exp(-(X**2 + Y**2))), 160))
    return out


def stall_stop(history, window, rtol):
    """Replay the stall rule on ``[[evaluations, seconds, best], ...]``: (evaluations, seconds,
    best) where it stops, or None if it never does within the history."""
    anchor_ev, anchor = history[0][0], history[0][2]
    for k, (ev, _sec, best) in enumerate(history):
        if ev - anchor_ev >= window:  # the stop happened before this event
            prev = history[k - 1]
            return anchor_ev + window, prev[1], prev[2]
        if best < anchor * (1 - rtol):
            anchor_ev, anchor = ev, best
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--long", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--simulate", action="store_true")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    surfopt.optimize(GridSurface.from_array(np.random.default_rng(0).random((20, 20))), 20)
    rows = []
    for name, s, n in surfaces():
        if args.only and name not in args.only:
            continue
        secs, ratios, stops, runs = [], [], [], []
        for seed in range(args.repeats):
            t0 = time.perf_counter()
            d = surfopt.optimize(s, n, seed=seed)
            secs.append(time.perf_counter() - t0)
            stops.append(d.info["stopped_by"])
            lg = surfopt.optimize(s, n, seed=seed, time_limit=args.long)
            ratios.append(d.sse / lg.sse)
            runs.append((d, lg))
            print(
                f"  {name:13s} seed {seed}: default {secs[-1]:6.2f} s SSE {d.sse:.5g} "
                f"({d.info['stopped_by']}); {args.long:g} s: SSE {lg.sse:.5g}; "
                f"ratio {ratios[-1]:.4f}",
                flush=True,
            )
        rows.append((name, n, np.median(secs), np.median(ratios), max(ratios), stops))
        if args.simulate:
            for per in (500, 1000, 2000, 4000, 8000):
                for rtol in (1e-3, 3e-4, 1e-4):
                    got = []
                    for _, lg in runs:
                        h = lg.history
                        r = stall_stop(h, per * n, rtol)
                        got.append((h[-1][1], h[-1][2]) if r is None else (r[1], r[2]))
                    t = np.median([g[0] for g in got])
                    q = np.median([g[1] / lg.sse for g, (_, lg) in zip(got, runs)])
                    print(
                        f"    simulate window {per:5d} n, rtol {rtol:g}: {t:6.2f} s, ratio {q:.4f}"
                    )
    print(
        f"\n{'surface':14s} {'n':>6s} {'default s':>10s} {'SSE/long':>9s} {'worst':>7s}  stopped by"
    )
    for name, n, t, q, w, stops in rows:
        print(f"{name:14s} {n:6d} {t:10.2f} {q:9.4f} {w:7.4f}  {', '.join(sorted(set(stops)))}")
    print(f"targets: default <= 5 s median, SSE <= 1.02 x the {args.long:g}-s run")


if __name__ == "__main__":
    main()
