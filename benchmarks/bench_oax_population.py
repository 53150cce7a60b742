"""The case for and against OAX generations: ``ega`` at population 1 (the default) against 2 and 4.

At population 1 the default ``ega`` is greedy seeding and iterated local search; with a
population of 2 or more it also runs the EGA's OAX generations (children built from two
polished parents). Each configuration gets the same time limit, the same seeds and the default
2 workers; the table gives each population's SSE as a ratio to population 1's (median over the
seeds, worst in brackets): below 1 means OAX paid on that input.

    .venv/bin/python benchmarks/bench_oax_population.py [--seconds 5] [--seeds 2] [--only NAME ...]
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import surfopt  # noqa: E402
from bench_time_to_quality import surfaces  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--populations", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--only", nargs="*", default=None)
    args = ap.parse_args(argv)
    pops = args.populations
    print(f"ega, time_limit={args.seconds:g} s, seeds 0-{args.seeds - 1}, 2 workers")
    print("| surface | n | " + " | ".join(f"population {p} / 1" for p in pops[1:]) + " |")
    print("|---|---|" + "---|" * (len(pops) - 1))
    seen = set()
    for name, s, n in surfaces():
        if (name, n) in seen or (args.only and name not in args.only):
            continue
        seen.add((name, n))
        sse = {p: [] for p in pops}
        for seed in range(args.seeds):
            for p in pops:  # interleaved, so a change of load hits every population alike
                r = surfopt.optimize(s, n, seed=seed, time_limit=args.seconds, population=p)
                sse[p].append(r.sse)
        cells = []
        for p in pops[1:]:
            ratio = np.array(sse[p]) / np.array(sse[pops[0]])
            cells.append(f"{np.median(ratio):.3f} ({ratio.max():.3f})")
        print(f"| {name} | {n} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
