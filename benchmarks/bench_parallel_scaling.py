"""How much two threads give on this machine: the ceiling of issue 12's 2-worker target.

Run: ``.venv/bin/python benchmarks/bench_parallel_scaling.py [--repeats 5] [--trials 60000]``.

Three workloads, each run alone (1 thread) and twice at once (2 threads, no shared writable
memory), in one process; the speed-up is ``2 * t(1 thread) / t(2 threads)`` (2.0 = perfect):

* ``spin``: a floating-point loop that touches no memory (the cores themselves);
* ``random reads``: random loads from a 128 MB array (the memory system);
* ``ILS kernel``: the engine's iterated local search (:func:`surfopt.engine.ils_mixed`,
  through the GIL-free wrapper the region workers use) on two private copies of a polished
  Jacksboro mesh (n = 1386), a fixed number of trial moves each: the region search's ceiling.

And the first relocation with 2 workers on the motorcycle map (n = 3432), with the stripes cut
anew when one's queue falls below half of another's (``RESPLIT_MIN`` of
:mod:`surfopt.optimize.ega.regions`, the default) and without (the stripes of the first cut kept to the end, as before): wall time of
the phase (the serial border pass included), median ratio over ``--repeats`` seeds, run
alternately.

Issue 12 asks for the SSE of 2 workers at 2 s to reach the 1-worker SSE at 5 s: 2.5x the
1-worker search rate, where this measures what two threads can give at most. The medians of
``--repeats`` runs are printed; the machine may be shared (the load average is printed).
"""

from __future__ import annotations

import argparse
import os
import sys
import threading
import time
from functools import partial

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))


def spin(x):
    """A floating-point loop over a small private buffer (numpy's ufunc loops run without
    the GIL): the cores themselves."""
    for _ in range(400):
        np.sin(x, out=x)


def random_reads(a, idx):
    """Random loads from a large shared array (``take`` runs without the GIL): the memory
    system."""
    for _ in range(4):
        a.take(idx)


def timed_threads(jobs) -> float:
    """Wall seconds to run every callable of ``jobs`` at once, one thread each."""
    threads = [threading.Thread(target=j) for j in jobs]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return time.perf_counter() - t0


def ils_jobs(k: int, trials: int, seed: int):
    """``k`` callables, each running ``trials`` ILS trial moves on its own copy of the mesh."""
    import surfopt
    from inputs import jacksboro
    from surfopt.engine import Tin, ils_mixed
    from surfopt.optimize.budget import Termination
    from surfopt.optimize.ega.individual import TOL_REL, Individual
    from surfopt.optimize.ega.search import LocalSearch

    if "mesh" not in ils_jobs.__dict__:  # read and polish once, not for every repeat
        s = jacksboro()
        r = surfopt.optimize(s, s.n_valid // 100, seed=0, max_evaluations=200_000, workers=1)
        ils_jobs.surface, ils_jobs.mesh = s, r.vertices_rc
    base = Tin(ils_jobs.surface, ils_jobs.mesh, variant="sse", canonical=True)
    ls = LocalSearch(np.random.default_rng(seed), Termination(), 1, 20000, 1)
    jobs = []
    for _ in range(k):
        ind = Individual(base.copy(), "copy")
        kicks = ls.kicks(ind.movable, 1 << 16)

        def job(ind=ind, kicks=kicks):
            q = ind.queue
            q.inq[:] = 0
            q.qh[:] = 0
            ils_mixed(
                ind.tin.state, *kicks, ls.near[0], ls.near[1], TOL_REL, trials, q.queue, q.inq,
                q.qh, q.nb, q.kv, q.log, q.logn, np.zeros((2, 3)),
            )  # fmt: skip

        jobs.append(job)
    return jobs


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--trials", type=int, default=60_000)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    a = np.random.default_rng(0).random(1 << 24)
    rng = np.random.default_rng(1)
    idx = rng.integers(0, a.size, 1 << 22)
    ils_jobs(1, 100, 0)[0]()  # compile and polish once
    workloads = {
        "spin": lambda k, rep: [partial(spin, np.ones(1 << 15)) for _ in range(k)],
        "random reads": lambda k, rep: [lambda: random_reads(a, idx)] * k,
        "ILS kernel": lambda k, rep: ils_jobs(k, args.trials, rep),
    }
    for name, make in workloads.items():
        ups = []
        for rep in range(args.repeats):
            one = timed_threads(make(1, rep))
            two = timed_threads(make(2, rep))
            ups.append(2 * one / two)
        print(f"{name:13s} 2-thread speed-up: median {np.median(ups):.2f} "
              f"(runs {', '.join(f'{u:.2f}' for u in ups)})", flush=True)  # fmt: skip
    print("target of issue 12's 2-worker row: 2.5x the 1-worker search rate")
    relocation(args.repeats)


def relocation(repeats: int) -> None:
    """The first relocation with and without re-cut stripes (see the module docstring)."""
    from inputs import motorcycle
    from surfopt.optimize.budget import Termination
    from surfopt.optimize.ega import regions
    from surfopt.optimize.ega.practical import Practical
    from surfopt.optimize.problem import Problem

    s = motorcycle()
    n = s.n_valid // 100
    default = regions.RESPLIT_MIN, regions.RESPLIT_CALL
    got = {"re-cut": [], "one cut": []}
    for seed in range(repeats):
        for name in got:
            big = 1 << 60
            regions.RESPLIT_MIN, regions.RESPLIT_CALL = default if name == "re-cut" else (big, big)
            opt = Practical(Problem(s, n), np.random.default_rng(seed),
                            Termination(max_evaluations=big), workers=2)  # fmt: skip
            ind = opt.seeds()[0]
            t0 = time.perf_counter()
            opt._relocate(ind, opt.near)
            got[name].append((time.perf_counter() - t0, ind.sse))
    regions.RESPLIT_MIN, regions.RESPLIT_CALL = default
    a, b = np.array(got["re-cut"]), np.array(got["one cut"])
    print(f"first relocation, motorcycle n = {n}, 2 workers: re-cut {np.median(a[:, 0]):.3f} s, "
          f"one cut {np.median(b[:, 0]):.3f} s, ratio {np.median(a[:, 0] / b[:, 0]):.3f}; "
          f"SSE ratio {np.median(a[:, 1] / b[:, 1]):.4f}")  # fmt: skip


if __name__ == "__main__":
    main()
