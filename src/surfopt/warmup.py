"""Compile every numba kernel a conversion uses into the package's on-disk kernel cache.

Run once at install time (``make`` does it after ``pip install -e``)::

    python -m surfopt.warmup

so that the first ``surfopt convert`` of a fresh install loads compiled kernels instead of
spending tens of seconds compiling them. It converts a tiny synthetic height map with the
default method, with ``greedy``, and with the ``ddt`` + ``lsq`` refinements, through the same
code a conversion runs (optimizer, evaluation, export), in a temporary folder it removes.
The compiled kernels go to the package's own ``__pycache__`` folders, whatever
``NUMBA_CACHE_DIR`` says (:mod:`surfopt.engine.jit_cache`), so a user's numba cache setting,
or a new empty one, does not send the first conversion back to compiling.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

import numpy as np


def warm_up(verbose: bool = False) -> float:
    """Run the tiny conversions; returns the seconds they took.

    Returns
    -------
    float
    """
    from .grid import GridSurface
    from .optimize import optimize, registry

    t0 = time.perf_counter()
    z = np.add.outer(np.sin(np.arange(24.0) / 3), np.cos(np.arange(28.0) / 4))
    s = GridSurface.from_array(z)
    for name in registry.names():
        registry.warm_up(name)
    optimize(s, 30, method="ega", max_evaluations=3000, workers=2)
    optimize(s, 30, method="ega", max_evaluations=3000, workers=1)
    optimize(s, 30, method="greedy")
    optimize(s, 30, method="ega", max_evaluations=500, triangulation="ddt", heights="lsq")
    optimize(s, 30, method="ega", max_evaluations=500, positions="free")  # --quality best
    try:  # the export and report path of a real conversion
        from .cli import cli

        with tempfile.TemporaryDirectory() as d:
            src = os.path.join(d, "tiny.npy")
            np.save(src, z)
            for ext in ("ply", "obj"):
                cli.main(
                    [
                        "convert",
                        src,
                        "-o",
                        os.path.join(d, f"tiny.{ext}"),
                        "-n",
                        "30",
                        "--max-evaluations",
                        "2000",
                        "--report",
                        os.path.join(d, f"tiny.{ext}.json"),
                        "--quiet",
                    ],
                    standalone_mode=False,
                )
    except Exception as exc:  # the optimizer's kernels are cached already
        if verbose:
            print(f"warm-up: the conversion step failed ({exc})", file=sys.stderr)
    dt = time.perf_counter() - t0
    if verbose:
        print(f"surfopt: numba kernels compiled and cached in {dt:.1f} s", file=sys.stderr)
    return dt


if __name__ == "__main__":
    warm_up(verbose=True)
