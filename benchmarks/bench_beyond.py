"""The options beyond the paper's model: time and SSE against the pure model, in one process.

Run: ``.venv/bin/python benchmarks/bench_beyond.py [--repeat 3] [--loop 2]``. On jacksboro and
the motorcycle map at 1 % of N: greedy alone (the baseline), then the same selection with
``ddt``, ``lsq``, both, and both with ``--loop`` seconds of in-loop exchanges; for each the median
wall time, its ratio to greedy's, and the SSE ratio to greedy's. Also the kernels alone: the
least-squares solve and one full DDT pass from Delaunay, with the evaluator's full evaluation as
the yardstick.
"""

from __future__ import annotations

import argparse
import os

import numpy as np
from matplotlib import cbook

from surfopt.evaluation.eq1 import evaluate
from surfopt.grid import GridSurface
from surfopt.optimize import optimize
from surfopt.optimize.refine import fit_model
from timing import median_time  # noqa: E402


def inputs():
    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        yield "jacksboro", GridSurface.from_array(d["elevation"])
    import skimage

    path = os.path.join(os.path.dirname(skimage.__file__), "data", "motorcycle_disp.npz")
    with np.load(path) as d:
        z = d[d.files[0]].astype(float)
    yield "motorcycle", GridSurface.from_array(z, invalid_value=0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--loop", type=float, default=2.0)
    args = ap.parse_args()
    tiny = GridSurface.from_array(np.random.default_rng(0).normal(size=(16, 16)).cumsum(0))
    optimize(tiny, 12, "greedy", triangulation="ddt", heights="lsq", in_loop=0.2)  # compile
    variants = [
        ("greedy", {}),
        ("+ddt", {"triangulation": "ddt"}),
        ("+lsq", {"heights": "lsq"}),
        ("+ddt+lsq", {"triangulation": "ddt", "heights": "lsq"}),
        (
            f"+ddt+lsq+loop={args.loop:g}",
            {"triangulation": "ddt", "heights": "lsq", "in_loop": args.loop},
        ),
    ]
    for name, s in inputs():
        n = round(0.01 * s.n_valid)
        print(f"\n{name}: {s.shape[0]}x{s.shape[1]}, n = {n}")
        print(f"{'variant':<24}{'median s':>10}{'x greedy':>10}{'SSE':>12}{'SSE/greedy':>12}")
        base_t = base_e = None
        for label, kw in variants:
            rep = 1 if "in_loop" in kw else args.repeat
            t, r = median_time(lambda kw=kw, s=s, n=n: optimize(s, n, "greedy", **kw), rep)
            if base_t is None:
                base_t, base_e = t, r.sse
            print(f"{label:<24}{t:>10.3f}{t / base_t:>10.2f}{r.sse:>12.4g}{r.sse / base_e:>12.3f}")
        r = optimize(s, n, "greedy")
        t_eval, _ = median_time(
            lambda r=r, s=s: evaluate(s, r.vertices_rc, r.triangles), args.repeat
        )
        t_fit, _ = median_time(
            lambda r=r, s=s: fit_model(s, r.vertices_rc, triangulation="ddt", heights="lsq"),
            args.repeat,
        )
        t_lsq, _ = median_time(
            lambda r=r, s=s: fit_model(s, r.vertices_rc, triangulation="delaunay", heights="lsq"),
            args.repeat,
        )
        print(
            f"full evaluation {t_eval * 1e3:.1f} ms; LSQ on Delaunay {t_lsq * 1e3:.1f} ms "
            f"({t_lsq / t_eval:.1f}x); DDT<->LSQ to convergence {t_fit * 1e3:.1f} ms "
            f"({t_fit / t_eval:.1f}x)"
        )


if __name__ == "__main__":
    main()
