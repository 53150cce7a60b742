"""Seconds per EGA / FGA generation on the paper's experiment (b), against one Eq. (1) call.

The issue's bound: one EGA generation of (b) (30x30 grid, n = 160, Npop = 100) must take no more
than a few seconds. Prints medians over the generations of one run per method, the evaluations
per generation, and the ratio of the GA's per-evaluation cost to a bare ``surfopt.sse`` call
(the GA's lean fitness skips validation, so the ratio should be below 1).

    .venv/bin/python benchmarks/bench_ega_generation.py [--generations 5] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import surfopt
from surfopt.optimize.ega import EGA
from surfopt.optimize.fga import FGA
from surfopt.optimize.ga import SurfaceFitness
from surfopt.optimize.problem import Problem, Termination
from surfopt.workflows.paper import function_surface


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--generations", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    surface = function_surface()
    problem = Problem(surface, 160)
    rng = np.random.default_rng(args.seed)
    fit = SurfaceFitness.from_problem(problem)
    masks = []
    for _ in range(200):
        m = fit.fixed.ravel().copy()
        m[rng.choice(np.flatnonzero(~m), 156, replace=False)] = True
        masks.append(m)
    W = surface.shape[1]
    verts = [np.c_[np.flatnonzero(m) // W, np.flatnonzero(m) % W] for m in masks]
    fit.evaluate(masks[0])
    surfopt.sse(surface, verts[0])

    def per_call(fn, items):
        times = []
        for x in items:
            t0 = time.perf_counter()
            fn(x)
            times.append(time.perf_counter() - t0)
        return float(np.median(times))

    base = per_call(lambda v: surfopt.sse(surface, v), verts)
    lean = per_call(fit.evaluate, masks)
    print(f"surfopt.sse (baseline)       {base * 1e3:8.3f} ms / call")
    print(f"GA lean fitness              {lean * 1e3:8.3f} ms / call   ratio {lean / base:.2f}")
    for cls in (EGA, FGA):
        res = cls(
            SurfaceFitness.from_problem(problem),
            rng=np.random.default_rng(args.seed),
            termination=Termination(generations=args.generations),
        ).run()
        h = np.asarray(res.history)
        dt = np.diff(h[:, 1])
        de = np.diff(h[:, 0])
        print(
            f"{cls.name.upper()}: generation 0 (init + Step 2) {h[0, 1]:6.2f} s, {int(h[0, 0])} evaluations; "
            f"later generations median {np.median(dt):5.2f} s, {np.median(de):6.0f} evaluations, "
            f"{np.median(dt / de) * 1e3:5.2f} ms / evaluation (ratio to baseline {np.median(dt / de) / base:.2f})"
        )


if __name__ == "__main__":
    main()
