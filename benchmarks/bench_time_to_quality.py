"""Time to quality of the default ``ega`` against the pre-issue-12 default, in one process.

Run: ``.venv/bin/python benchmarks/bench_time_to_quality.py [--long 20] [--repeats 1]
[--only NAME ...] [--simulate]``.

Surfaces: Jacksboro DEM, the motorcycle disparity map and skimage's moon (512^2), each at n =
1 % of the valid points; the paper's 30x30 function (n = 160); a seeded fbm terrain
(``data_gen/synthetic_terrain.py``, 384^2, n = 1 %); a face scan: the closed head of
``data_gen/head_mesh.py`` (seed 0) unwrapped onto a 128 x 256 full-turn cylinder grid, n = 328
(1 %, issue 12's face-scan row). For each, with the same seeds:

* **baseline**: the old default, ``population=2, workers=1`` with ``time_limit = --long``
  (20 s, what main's default ran before issue 12), with that default's search: ``radius=2``
  (a radius-2 relocation pass) and ``exchange_kicks=False`` (local ILS kicks only);
* **default**: ``surfopt.optimize(s, n)`` with no budget: its wall time (warm-up included)
  and SSE;
* **1 worker** at 5 s and **2 workers** at 2 s (``workers=1`` / ``workers=2``,
  ``time_limit``).

It prints default / baseline (target <= 1.02, wall time <= 5 s median) and
2-workers-2-s / 1-worker-5-s (target <= 1, median over surfaces), and the default's SSE over
the old default's 20-s figures quoted in issue 12 (:data:`ISSUE12`, constants) where the
surface and n are the issue's. ``--simulate`` replays the
baseline's and the default's histories under other stall rules. The machine may be shared:
the load average is printed; quote ratios.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

import surfopt
from surfopt.grid import GridSurface

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from data_gen.head_mesh import head_mesh  # noqa: E402
from data_gen.synthetic_terrain import fbm  # noqa: E402

#: The old default's SSE at 20 s, quoted from issue 12 (constants, not measured here).
ISSUE12 = {("jacksboro", 1386): 4.55e7, ("motorcycle", 3705): 5.39e4, ("moon", 2621): 1.92e6}


def surfaces():
    import skimage

    from inputs import real_surfaces

    out = real_surfaces()
    moto = [s for name, s, _ in out if name == "motorcycle"][0]
    out.append(("motorcycle", moto, 3705))  # issue 12's n: 1 % of all 500 x 741 points
    s = GridSurface.from_array(skimage.data.moon().astype(np.float64))
    out.append(("moon", s, s.n_valid // 100))
    s = GridSurface.from_array(fbm())
    out.append(("fbm", s, s.n_valid // 100))
    out.append(("face scan", face_scan(), 328))
    return out


def face_scan() -> GridSurface:
    """The seed-0 head of ``data_gen/head_mesh.py``, unwrapped onto a 128 x 256 cylinder grid."""
    import tempfile

    from surfopt.io import read_surface

    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "head.ply")
        head_mesh(np.random.default_rng(0)).export(path)
        return read_surface(path, grid="128x256")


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
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--simulate", action="store_true")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    tiny = GridSurface.from_array(np.random.default_rng(0).random((20, 20)))
    surfopt.optimize(tiny, 20, max_evaluations=3000, workers=2)  # load the kernels
    rows = []
    for name, s, n in surfaces():
        if args.only and name not in args.only:
            continue
        secs, ratios, stops, par, runs = [], [], [], [], []
        for seed in range(args.repeats):
            t0 = time.perf_counter()
            base = surfopt.optimize(
                s, n, seed=seed, time_limit=args.long, population=2, workers=1, radius=2,
                exchange_kicks=False,
            )  # fmt: skip
            base_s = time.perf_counter() - t0
            t0 = time.perf_counter()
            d = surfopt.optimize(s, n, seed=seed)
            secs.append(time.perf_counter() - t0)
            stops.append(d.info["stopped_by"])
            ratios.append(d.sse / base.sse)
            one = surfopt.optimize(s, n, seed=seed, time_limit=5.0, workers=1)
            two = surfopt.optimize(s, n, seed=seed, time_limit=2.0, workers=2)
            par.append(two.sse / one.sse)
            runs.append((d, base))
            print(
                f"  {name:13s} seed {seed}: default {secs[-1]:6.2f} s SSE {d.sse:.5g} "
                f"({d.info['stopped_by']}, workers {d.info['workers']}); baseline "
                f"{args.long:g} s: {base.sse:.5g} ({base_s:.1f} s wall, "
                f"{base.evaluations} evaluations, {base.info['stopped_by']}, origin "
                f"{base.info.get('origin')}); ratio {ratios[-1]:.4f}; 1 worker 5 s "
                f"{one.sse:.5g}, 2 workers 2 s {two.sse:.5g} ({par[-1]:.4f})",
                flush=True,
            )
        q12 = ISSUE12.get((name, n))
        if q12 is not None:
            print(f"  {name} n {n}: default / issue 12's old 20-s figure {q12:.3g}: "
                  f"{np.median([d.sse for d, _ in runs]) / q12:.4f}")  # fmt: skip
        rows.append(
            (name, n, np.median(secs), np.median(ratios), max(ratios), np.median(par), stops)
        )
        if args.simulate:
            for per in (500, 1000, 2000, 4000):
                for rtol in (1e-3, 1e-4):
                    got = []
                    for dd, _ in runs:
                        h = dd.history
                        r = stall_stop(h, per * n, rtol)
                        got.append((h[-1][1], h[-1][2]) if r is None else (r[1], r[2]))
                    t = np.median([g[0] for g in got])
                    q = np.median([g[1] / b.sse for g, (_, b) in zip(got, runs)])
                    print(
                        f"    simulate window {per:5d} n, rtol {rtol:g}: {t:6.2f} s, ratio {q:.4f}"
                    )
    print(
        f"\n{'surface':14s} {'n':>6s} {'default s':>10s} {'SSE/base':>9s} {'worst':>7s} "
        f"{'2w2s/1w5s':>10s}  stopped by"
    )
    for name, n, t, q, w, p, stops in rows:
        print(
            f"{name:14s} {n:6d} {t:10.2f} {q:9.4f} {w:7.4f} {p:10.4f}  {', '.join(sorted(set(stops)))}"
        )
    if rows:
        print(
            f"median default wall {np.median([r[2] for r in rows]):.2f} s; median 2-worker-2-s / "
            f"1-worker-5-s {np.median([r[5] for r in rows]):.4f}"
        )
    print(
        f"targets: default <= 5 s median, SSE <= 1.02 x the {args.long:g}-s baseline; 2w2s/1w5s <= 1"
    )


if __name__ == "__main__":
    main()
