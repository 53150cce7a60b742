"""The incremental engine against scipy: full evaluation, one vertex move, peak memory.

Run: ``.venv/bin/python benchmarks/bench_engine.py [--repeat 7] [--skip-memory]``.

1. Full evaluation of a 512x512 surface at n = 2,621 (1 %): scipy's ``Delaunay`` +
   ``LinearNDInterpolator`` over every grid point (the obvious way), against
   ``surfopt.sse`` (the public evaluator: the engine's canonical incremental Delaunay build
   without accounting, then one rasterisation; single-threaded; the target is >= 15x),
   ``surfopt.evaluate`` (the same, with per-triangle figures and the triangles), and building a
   canonical :class:`surfopt.engine.Tin` from scratch (what an optimizer does for a new point
   set: it gets the per-triangle state for later incremental moves with it). Medians and
   ratios from one process; the SSEs are printed so they can be compared (scipy's Qhull breaks
   cocircular ties its own way, so its figure differs slightly; ours are one figure).
2. One incremental vertex move on that mesh (remove + Delaunay re-insert + re-rasterise the
   changed triangles + update the total): the median over single moves called from Python
   (including the Python call), and the mean per move inside the kernel in
   batches of 100 (median over batches), for short moves (within 2 cells, as local search
   makes) and long ones (anywhere, as an exchange makes).
   Then the optimizers' trial moves with and without MODE_SSE's second heap (by max error,
   ``Tin(..., error_heap=False)``, what the practical optimizer builds): the same queue
   relocation from the same mesh on both, run alternately, median time ratio.
3. Peak memory (``ru_maxrss`` of a fresh subprocess) of greedy + the practical optimizer for a
   few seconds on a 2048x2048 surface at n = 1 %.

The machine is shared: the 1-minute load average is printed with the results.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

import surfopt
from surfopt import engine as _tin
from surfopt.engine import Tin
from surfopt.grid import GridSurface
from surfopt.optimize.greedy import greedy_insert

# data_gen/ is a folder of scripts, not a package: make it importable from the repo root.
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from data_gen.synthetic_terrain import hills  # noqa: E402

from inputs import paper_function  # noqa: E402
from timing import median_time, timings  # noqa: E402


def scipy_sse(z, v):
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import Delaunay

    H, W = z.shape
    tri = Delaunay(v[:, ::-1].astype(np.float64))
    f = LinearNDInterpolator(tri, z[v[:, 0], v[:, 1]])
    yy, xx = np.mgrid[0:H, 0:W]
    zi = f(xx, yy)
    return float(np.sum((zi - z) ** 2))


def bench_full(repeat):
    z = hills()
    s = GridSurface.from_array(z)
    v, _, _ = greedy_insert(s, 2621)
    Tin(s, v, canonical=True)  # a first run, not timed
    surfopt.evaluate(s, v)
    surfopt.sse(s, v)
    ts_sp, e_sp = timings(lambda: scipy_sse(z, v), max(3, repeat // 2))
    t_sp = float(np.median(ts_sp))
    t_ev, ev = median_time(lambda: surfopt.evaluate(s, v), repeat)
    t_tin, tin = median_time(lambda: Tin(s, v, canonical=True), repeat)
    t_fast, e_fast = median_time(lambda: surfopt.sse(s, v), repeat)
    print("1. full evaluation, 512x512, n = 2621")
    print(f"   {'method':<42}{'median ms':>10}{'speed-up':>10}{'SSE':>14}")
    print(
        f"   {'scipy Delaunay + LinearNDInterpolator':<42}{t_sp * 1e3:>10.1f}{1.0:>10.1f}{e_sp:>14.6f}"
    )
    print(f"   {'surfopt.sse (engine build + rasteriser)':<42}{t_fast * 1e3:>10.1f}{t_sp / t_fast:>10.1f}{e_fast:>14.6f}")  # fmt: skip
    print(f"   {'surfopt.evaluate (the same, all figures)':<42}{t_ev * 1e3:>10.1f}{t_sp / t_ev:>10.1f}{ev.sse:>14.6f}")  # fmt: skip
    print(f"   {'Tin from scratch (canonical, incremental)':<42}{t_tin * 1e3:>10.1f}{t_sp / t_tin:>10.1f}{tin.sse():>14.6f}")  # fmt: skip
    print(
        f"   surfopt.sse vs naive scipy (median of repeats): {t_sp / t_fast:.1f}x (target >= 15x)"
    )
    # scipy's point location sometimes falls back to a brute-force search and takes seconds
    # instead of ~0.1 s on these (cocircular) grid points: show the spread, and the ratio
    # against its fastest run as the conservative figure.
    print(
        f"   scipy runs {ts_sp.min() * 1e3:.1f} .. {ts_sp.max() * 1e3:.1f} ms; against its fastest"
        f" run: sse {ts_sp.min() / t_fast:.1f}x, evaluate {ts_sp.min() / t_ev:.1f}x"
    )
    return s, tin


def bench_moves(s, tin, n_single=3000, n_batches=200, batch=100):
    rng = np.random.default_rng(1)
    st = tin.state
    H, W = s.shape
    movable = np.flatnonzero(~tin.is_fixed())

    def targets(k, radius):
        vs = rng.choice(movable, size=k)
        if radius is None:
            return vs, rng.integers(0, H, k), rng.integers(0, W, k)
        rs = np.clip(st.vr[vs] + rng.integers(-radius, radius + 1, k), 0, H - 1)
        cs = np.clip(st.vc[vs] + rng.integers(-radius, radius + 1, k), 0, W - 1)
        return vs, rs, cs

    print(f"2. one incremental vertex move, 512x512, n = {tin.n_vertices}")
    for label, radius in (("short (<= 2 cells)", 2), ("long (anywhere)", None)):
        vs, rs, cs = targets(n_single, radius)
        single = []
        for v, r, c in zip(vs.tolist(), rs.tolist(), cs.tolist()):
            t0 = time.perf_counter()
            code = _tin.move_vertex(st, v, r, c)
            dt = time.perf_counter() - t0
            if code == 0:
                single.append(dt)
        per = []
        for _ in range(n_batches):
            vs, rs, cs = targets(batch, radius)
            t0 = time.perf_counter()
            bad = _tin.apply_moves(st, vs, rs, cs)
            dt = time.perf_counter() - t0
            if bad < batch:
                per.append(dt / (batch - bad))
        print(
            f"   {label:<20} single call median {np.median(single) * 1e6:6.1f} us "
            f"(p90 {np.percentile(single, 90) * 1e6:6.1f}); in-kernel {np.median(per) * 1e6:6.1f} us"
        )
    ev = surfopt.evaluate(s, tin.vertices_rc(), tin.triangles()).sse
    print(f"   after the moves: TIN total {tin.sse():.9g}, evaluator {ev:.9g}")


def bench_error_heap(s, points, repeat):
    from surfopt.optimize.ega.individual import NO_LOG, TOL_REL, Individual, load_queue, offsets

    dr, dc = offsets(1)
    ratios, same = [], True
    for _ in range(repeat):
        got = {}
        for flag in (True, False):
            ind = Individual(Tin(s, points, variant="sse", canonical=True, error_heap=flag), "x")
            q = ind.queue
            load_queue(q, ind.movable)
            t0 = time.perf_counter()
            tr, acc, _ = _tin.relocate_queue(
                ind.tin.state, dr, dc, TOL_REL, 40_000, q.queue, q.inq, q.qh, q.nb, NO_LOG, q.logn
            )
            got[flag] = (time.perf_counter() - t0, tr, acc, ind.tin.sse())
        ratios.append(got[False][0] / got[True][0])
        same &= got[False][1:] == got[True][1:]
    tr = got[True][1]
    print(
        f"   relocation trials without / with the max-error heap ({tr} trials): time ratio "
        f"median {np.median(ratios):.3f} (runs {min(ratios):.3f}-{max(ratios):.3f}); "
        f"same moves and SSE: {same}"
    )


def bench_trial_paths(name, s, points, repeat, trials):
    """ILS trials (the optimizers' kernel) from one relocated mesh under each way of making a
    trial: the long way (removal + re-insertion, heaps kept, every undone triangle measured
    anew), then with in-place moves, without heaps, and with the trial journal (all three:
    the optimizers' TIN). Same kicks for all; alternated; microseconds a trial."""
    from surfopt.engine import ils_mixed
    from surfopt.optimize.budget import Termination
    from surfopt.optimize.ega.individual import NO_LOG, TOL_REL, Individual, load_queue, offsets
    from surfopt.optimize.ega.search import LocalSearch
    from surfopt.optimize.problem import Problem

    dr, dc = offsets(1)
    fixed = Problem(s, len(points)).fixed
    base = Individual(Tin(s, points, variant="sse", fixed=fixed, canonical=True), "x")
    q = base.queue
    load_queue(q, base.movable)
    st = base.tin.state
    while q.qh[1] > 0:
        _tin.relocate_queue(st, dr, dc, TOL_REL, 10**7, q.queue, q.inq, q.qh, q.nb, NO_LOG, q.logn)
    start = base.tin.vertices_rc()
    ls = LocalSearch(np.random.default_rng(7), Termination())
    kicks = ls.kicks(base.movable, 1 << 16)
    ways = ("long way", "in place", "+ no heaps", "+ journal")
    per = {w: [] for w in ways}
    for _ in range(repeat):
        for k, way in enumerate(ways):
            tin = Tin(s, start, variant="sse", fixed=fixed, canonical=True, error_heap=False,
                      heaps=k < 2)  # fmt: skip
            st = tin.state
            st.in_place = k >= 1
            if k < 3:  # a journal without rows notes nothing
                st.set_journal_capacity(0)
            ind = Individual(tin, "x")
            q = ind.queue
            t0 = time.perf_counter()
            _, _, tr, _ = ils_mixed(
                st, *kicks, dr, dc, TOL_REL, trials, q.queue, q.inq, q.qh, q.nb, q.kv, q.log,
                q.logn, np.zeros((2, 3)),
            )  # fmt: skip
            per[way].append((time.perf_counter() - t0) / tr * 1e6)
    med = {w: float(np.median(v)) for w, v in per.items()}
    all_ = np.median(np.array(per["+ journal"]) / np.array(per["long way"]))
    print(
        f"   {name}: "
        + ", ".join(f"{w} {m:.2f} us" for w, m in med.items())
        + f"; all three / long way {all_:.3f} (median of {repeat} paired runs)"
    )


MEMORY_CHILD = r"""
import resource, time, numpy as np, surfopt
from surfopt.grid import GridSurface
import sys
sys.path.insert(0, ".")
from data_gen.synthetic_terrain import hills
z = hills(2048, 2048, seed=3)
s = GridSurface.from_array(z)
n = s.n_valid // 100
t0 = time.perf_counter()
r = surfopt.optimize(s, n, method="ega", seed=0, time_limit=float(SECONDS))
print(n, r.sse, r.info["greedy_sse"], time.perf_counter() - t0,
      resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)
"""


def bench_memory(seconds):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    code = MEMORY_CHILD.replace("SECONDS", str(seconds))
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=root, capture_output=True, text=True, check=True
    ).stdout.split()
    n, e, g, dt, mb = int(out[0]), float(out[1]), float(out[2]), float(out[3]), float(out[4])
    print(f"3. peak memory, 2048x2048, n = {n}, greedy + ega for {seconds} s")
    print(
        f"   peak RSS {mb:.0f} MB (target <= 1024 MB); run {dt:.1f} s; SSE / greedy-seed {e / g:.3f}"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--skip-memory", action="store_true")
    ap.add_argument("--memory-seconds", type=float, default=10.0)
    args = ap.parse_args()
    print(f"load average (1 min) {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    s, tin = bench_full(args.repeat)
    points = tin.vertices_rc()
    bench_moves(s, tin)
    bench_error_heap(s, points, args.repeat)
    print("   ILS trials by way of making a trial (in place, no heaps, journal: issue 12):")
    bench_trial_paths("512x512 hills, n = 1 %", s, points, args.repeat, 60_000)
    pf = paper_function()
    pf_points, _, _ = greedy_insert(pf, 160)
    bench_trial_paths("the paper's 30x30 function, n = 160", pf, pf_points, args.repeat, 200_000)
    if not args.skip_memory:
        bench_memory(args.memory_seconds)
    print(f"load average (1 min) {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
