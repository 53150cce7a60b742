"""SSE against wall seconds for ``ega`` (the default, and the pre-issue-12 configuration),
``greedy`` and the peers (pydelatin, fast-simplification, Open3D) at the same n.

Run: ``.venv/bin/python benchmarks/bench_time_curves.py [--seconds 10] [--only NAME ...]
[--png docs/img/time_to_quality.png]``.

``ega``'s curve is its best-so-far history of one run with a ``--seconds`` time limit (its
seconds count from the call); the others are single runs (greedy to n; pydelatin through
``method="pydelatin"``; the decimators calibrated to n with
:func:`surfopt.baselines.decimators.decimate_to`, their kept run's time, scored with
:func:`surfopt.evaluation.meshscore.score_mesh`). Prints a table of SSE ratios to ega's
best at its end; writes the figure. The machine may be shared: quote ratios.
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
from surfopt.baselines import decimators  # noqa: E402
from surfopt.evaluation.meshscore import score_mesh  # noqa: E402
from surfopt.grid import GridSurface  # noqa: E402
from surfopt.plots.timetoquality import time_to_quality_png  # noqa: E402


def curve(result):
    h = np.asarray(result.history, float)
    return h[:, 1], h[:, 2]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--png", default=None)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    tiny = GridSurface.from_array(np.random.default_rng(0).random((20, 20)))
    for m in ("ega", "greedy", "pydelatin"):
        surfopt.optimize(tiny, 20, method=m, max_evaluations=3000)
    panels = []
    for name, s, n in surfaces():
        if args.only and name not in args.only:
            continue
        curves, points = {}, {}
        ega = surfopt.optimize(s, n, seed=0, time_limit=args.seconds)
        curves["ega (default, every core)"] = curve(ega)
        old = surfopt.optimize(
            s,
            n,
            seed=0,
            time_limit=args.seconds,
            population=2,
            workers=1,
            radius=2,
            exchange_kicks=False,
        )  # the pre-issue-12 default, with its search
        curves["ega before issue 12 (population 2, 1 core)"] = curve(old)
        for m in ("greedy", "pydelatin"):
            t0 = time.perf_counter()
            r = surfopt.optimize(s, n, method=m)
            points[m] = (time.perf_counter() - t0, r.sse)
        mesh = decimators.grid_mesh(s)
        for backend in decimators.DECIMATORS:
            if decimators.available(backend):
                continue
            try:
                d = decimators.decimate_to(s, n, backend, mesh=mesh)
            except Exception as exc:  # a peer failing on one input is reported, not fatal
                print(f"  {name}: {backend} failed ({exc})")
                continue
            points[backend] = (d.seconds, score_mesh(s, d.vertices, d.triangles).sse)
        panels.append((f"{name}, n = {n}", curves, points))
        row = " ".join(f"{k} {v[1] / ega.sse:.3f} ({v[0]:.2f} s)" for k, v in points.items())
        t5 = ega.history[0][2]
        for _, sec, b in ega.history:
            if sec <= 5.0:
                t5 = b
        print(
            f"{name:13s} n {n:5d}: ega {ega.sse:.5g} at {args.seconds:g} s, {t5:.5g} at 5 s; "
            f"old config {old.sse / ega.sse:.3f}; SSE / ega's: {row}",
            flush=True,
        )
    if args.png and panels:
        with open(args.png, "wb") as f:
            f.write(time_to_quality_png(panels))
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
