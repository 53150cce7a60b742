"""The compiled engine against the numba engine it replaced, side by side on one machine.

Run from the repository root::

    git worktree add ../surfopt-numba ec764e5      # the last numba commit
    .venv/bin/python benchmarks/bench_vs_numba.py --numba-tree ../surfopt-numba \
        --numba-python /path/to/a/venv/with/numba/bin/python [--repeat 5]

The same probe (public API only: ``surfopt.sse``, ``surfopt.optimize``, greedy) runs in a child
process per engine: this tree, then the numba tree (``PYTHONPATH=<tree>/src``, with the editable
install stepped aside). The numba child first runs every probe once, unmeasured, so its kernels
are compiled (or loaded from numba's cache) before any clock starts. Each figure is the median
of ``--repeat`` runs; the table gives compiled / numba (time: < 1 is faster; SSE: 1 is equal)
and whether the two engines' results are the same to the last bit (same vertex set, same SSE).

Probes: ``surfopt.sse`` at 512 x 512 (the hills of ``bench_engine``, n = 2,621 greedy points, and
2,617 random points); greedy at 1024 x 1024 (n = 1 %) and 4096 x 4096 (n = 0.1 %); the practical
optimizer with a fixed number of evaluations (so both engines do the same work: microseconds a
trial) on the hills and on the paper's function, one worker and two; and the default at its
5-s cap on Jacksboro and the paper's function.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PROBE = r"""
import hashlib, json, os, sys, time
import numpy as np
sys.path.insert(0, os.path.join(ROOT, "benchmarks"))
sys.path.insert(0, ROOT)
import surfopt
from surfopt.grid import GridSurface
from surfopt.optimize.greedy import greedy_insert
from data_gen.synthetic_terrain import hills
from inputs import jacksboro, paper_function

REPEAT = int(sys.argv[1])
WARM = sys.argv[2] == "warm"

def digest(rc):
    rc = np.asarray(rc, np.int64)
    rc = rc[np.lexsort((rc[:, 1], rc[:, 0]))]
    return hashlib.sha1(rc.tobytes()).hexdigest()[:12]

def timed(fn):
    ts, out = [], None
    for _ in range(1 if WARM else REPEAT):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out

out = {}
z = hills()
s512 = GridSurface.from_array(z)
v, _, _ = greedy_insert(s512, 2621)
t, e = timed(lambda: surfopt.sse(s512, v))
out["sse 512^2 hills (greedy points)"] = (t, float(e), digest(v))
rng = np.random.default_rng(1)
cells = rng.choice(512 * 512, 2617, replace=False)
rv = np.c_[cells // 512, cells % 512]
rv = np.vstack([rv, [[0, 0], [0, 511], [511, 0], [511, 511]]])
rv = np.unique(rv, axis=0)
t, e = timed(lambda: surfopt.sse(s512, rv))
out["sse 512^2 random points"] = (t, float(e), digest(rv))
for size, frac in ((1024, 100), (4096, 1000)):
    sz = GridSurface.from_array(hills(size, size, seed=3))
    n = sz.n_valid // frac
    t, r = timed(lambda: surfopt.optimize(sz, n, method="greedy"))
    out[f"greedy {size}^2 n = {n}"] = (t, float(r.sse), digest(r.vertices_rc))
pf = paper_function()
for name, surf, n, ev in (("hills 512^2", s512, 2621, 300_000), ("paper f", pf, 160, 300_000)):
    for w in (1, 2):
        t, r = timed(lambda: surfopt.optimize(surf, n, seed=0, max_evaluations=ev, workers=w))
        out[f"ega {name} {ev} evaluations, {w} worker(s)"] = (
            t, float(r.sse), digest(r.vertices_rc), r.evaluations)
if not WARM:
    for name, surf, n in (("jacksboro", jacksboro(), 1386), ("paper f", pf, 160)):
        ts, es = [], []
        for seed in range(REPEAT):
            t0 = time.perf_counter()
            r = surfopt.optimize(surf, n, seed=seed)
            ts.append(time.perf_counter() - t0)
            es.append(r.sse)
        out[f"default 5-s cap {name} n = {n}"] = (float(np.median(ts)), float(np.median(es)),
                                                  "", None)
print("RESULT " + json.dumps(out))
"""


def run(tree, repeat, warm, skip_editable, python=sys.executable):
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.path.join(os.path.abspath(tree), "src")
        # An editable install's import hook would otherwise serve this tree's package.
        env["MESONPY_EDITABLE_SKIP"] = skip_editable
    code = PROBE.replace("ROOT", repr(ROOT))
    p = subprocess.run(
        [python, "-c", code, str(repeat), "warm" if warm else "measure"],
        env=env, capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip
    if p.returncode != 0:
        sys.exit(f"probe failed in {tree or 'this tree'}:\n{p.stderr[-3000:]}")
    line = [ln for ln in p.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT ") :])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--numba-tree", required=True, help="a worktree of the last numba commit")
    ap.add_argument(
        "--numba-python",
        default=sys.executable,
        help="an interpreter with numba and the dependencies (default: this one)",
    )
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    skip = os.path.join(ROOT, "build", "release")
    print(f"load average (1 min) {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    run(args.numba_tree, 1, True, skip, args.numba_python)  # numba compiles or loads, unmeasured
    new = run(None, args.repeat, False, skip)
    old = run(args.numba_tree, args.repeat, False, skip, args.numba_python)
    print(f"{'probe':<52}{'compiled s':>11}{'numba s':>10}{'time':>7}{'SSE':>8}  same mesh")
    for key, (t_new, e_new, d_new, *_rest) in new.items():
        t_old, e_old, d_old, *_ = old[key]
        same = "yes" if (d_new == d_old and e_new == e_old) else ("-" if not d_new else "NO")
        print(
            f"{key:<52}{t_new:>11.4f}{t_old:>10.4f}{t_new / t_old:>7.3f}{e_new / e_old:>8.4f}"
            f"  {same}"
        )
    print(f"load average (1 min) {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
