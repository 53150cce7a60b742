"""Tiled convert of large rasters (issue 13) against pydelatin and untiled greedy, in one run.

Every measured step runs in its own child process; peak RSS is the largest sum of RSS over that
process and its children, sampled every 50 ms (psutil).

    PYTHONPATH=src python benchmarks/bench_tiles.py [--size 8192] [--fraction 0.001]
        [--workers 2] [--tile-size 2048] [--geotiff 16384 --geotiff-fraction 0.0005]
        [--default] [--skip-pydelatin] [--skip-untiled]

Targets: 8192², n = 0.1 %, greedy, 2 workers: whole convert <= 1.0x pydelatin's time, SSE <=
1.03x untiled greedy's, peak RSS <= 1.5 GB; 16384² float32 GeoTIFF, n = 0.05 %: completes with
peak RSS <= 2.5 GB. ``--default``, issue 12: 8192², n = 0.1 %, the default method with no
budget, 2 workers: ends within its cap (the tiled path's total default, 60 s there), SSE <=
0.70x tiled greedy's.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
ENV = dict(os.environ, PYTHONPATH=f"{ROOT / 'src'}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")


def measured(args, cwd):
    """Run ``args``; return (wall seconds, peak RSS bytes of the process tree, stdout)."""
    import psutil

    t0 = time.perf_counter()
    proc = subprocess.Popen(args, cwd=cwd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    ps = psutil.Process(proc.pid)
    peak = 0
    while proc.poll() is None:
        try:
            procs = [ps, *ps.children(recursive=True)]
            peak = max(peak, sum(p.memory_info().rss for p in procs if p.is_running()))
        except psutil.Error:
            pass
        time.sleep(0.05)
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{args[:4]} failed: {err.decode()[-2000:]}")
    return wall, peak, out.decode()


PYDELATIN = """
import sys, time, numpy as np
from pydelatin import Delatin
z = np.load(sys.argv[1]).astype(np.float64)
t = Delatin(z, max_error=0.0, max_points=int(sys.argv[2]))
print(len(t.vertices))
"""

UNTILED = """
import sys, numpy as np, surfopt
s = surfopt.GridSurface.from_array(np.load(sys.argv[1]))
r = surfopt.optimize(s, int(sys.argv[2]), method="greedy")
print(r.sse)
"""


def convert(path, n, workers, tile_size, cwd, extra=(), method="greedy"):
    """A tiled ``surfopt convert`` (``method`` None: the default method and budget)."""
    out, rep = Path(cwd) / "out.ply", Path(cwd) / "out.json"
    args = [PY, "-m", "surfopt", "convert", str(path), "-o", str(out), "-n", str(n),
            *(["--method", method] if method else []), "--tiles", "on", "--workers",
            str(workers), "--report", str(rep), "-q",
            *(["--tile-size", str(tile_size)] if tile_size else []), *extra]  # fmt: skip
    wall, peak, _ = measured(args, cwd)
    r = json.loads(rep.read_text())
    out.unlink()
    rep.unlink()
    return wall, peak, r


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=8192, help="the .npy case (0: skip it)")
    ap.add_argument("--fraction", type=float, default=0.001)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tile-size", type=int, default=0, help="0: surfopt's automatic size")
    ap.add_argument("--geotiff", type=int, default=0, help="also the SIZE² GeoTIFF case")
    ap.add_argument("--geotiff-fraction", type=float, default=0.0005)
    ap.add_argument("--skip-untiled", action="store_true")
    ap.add_argument("--skip-pydelatin", action="store_true")
    ap.add_argument("--default", action="store_true",
                    help="also the default method (ega, no budget): wall vs its cap, SSE vs greedy")  # fmt: skip
    a = ap.parse_args()
    gen = str(ROOT / "data_gen" / "large_raster.py")
    with tempfile.TemporaryDirectory(dir="/tmp") as d:
        if a.size:
            npy_case(a, d, gen)
        if a.geotiff:
            tif = Path(d) / "fbm.tif"
            subprocess.run([PY, gen, str(tif), str(a.geotiff)], check=True, env=ENV)
            m = max(3, round(a.geotiff_fraction * a.geotiff**2))
            t_g, rss_g, rep = convert(tif, m, a.workers, a.tile_size, d)
            print(f"{a.geotiff}² float32 GeoTIFF ({tif.stat().st_size / 1e9:.2f} GB), n = {m}: "
                  f"{t_g:.1f} s, peak RSS {rss_g / 1e9:.2f} GB (target <= 2.5), "
                  f"{rep['tiles']['count']} tiles of {rep['tiles']['tile_size']}, SSE {rep['sse']:.6g}")  # fmt: skip
            tif.unlink()


def npy_case(a, d, gen):
    """The .npy case: pydelatin, tiled convert and untiled greedy on one array."""
    npy = Path(d) / "fbm.npy"
    subprocess.run([PY, gen, str(npy), str(a.size)], check=True, env=ENV)
    n = max(3, round(a.fraction * a.size * a.size))
    print(f"{a.size}² fbm float32 .npy, n = {n} ({a.fraction:.3%}), greedy, "
          f"{a.workers} workers, tile size {a.tile_size or 'auto'} (machine shared with other jobs)")  # fmt: skip
    t_ti, rss_ti, rep = convert(npy, n, a.workers, a.tile_size, d)
    print(f"  tiled convert:    {t_ti:7.1f} s  peak RSS {rss_ti / 1e9:.2f} GB  "
          f"{rep['tiles']['count']} tiles of {rep['tiles']['tile_size']}, SSE {rep['sse']:.6g}, n {rep['n_vertices']}")  # fmt: skip
    if not a.skip_pydelatin:
        t_pd, rss_pd, _ = measured([PY, "-c", PYDELATIN, str(npy), str(n)], d)
        print(f"  pydelatin:        {t_pd:7.1f} s  peak RSS {rss_pd / 1e9:.2f} GB")
        print(f"  time ratio tiled / pydelatin: {t_ti / t_pd:.2f} (target <= 1.0)")
    print(f"  peak RSS tiled: {rss_ti / 1e9:.2f} GB (target <= 1.5)")
    if a.default:
        # issue 12: the default (ega, no budget) ends within its cap, SSE <= 0.70x greedy's
        t_de, rss_de, rde = convert(npy, n, a.workers, a.tile_size, d, method=None)
        b = rde["time_budget"]
        print(f"  tiled default ({rde['method']}): {t_de:6.1f} s wall (cap {b['total_seconds']:g} s, "
              f"ratio {t_de / b['total_seconds']:.2f}, target <= 1.0)  peak RSS {rss_de / 1e9:.2f} GB  "
              f"SSE {rde['sse']:.6g}, median tile limit {b['tile_limit_seconds']['median']:.2f} s")  # fmt: skip
        print(f"  SSE ratio default / tiled greedy: {rde['sse'] / rep['sse']:.3f} (target <= 0.70)")
    if not a.skip_untiled:
        t_un, rss_un, out = measured([PY, "-c", UNTILED, str(npy), str(n)], d)
        sse_un = float(out.strip().splitlines()[-1])
        print(
            f"  untiled greedy:   {t_un:7.1f} s  peak RSS {rss_un / 1e9:.2f} GB  SSE {sse_un:.6g}"
        )
        print(f"  SSE ratio tiled / untiled greedy: {rep['sse'] / sse_un:.4f} (target <= 1.03)")
    npy.unlink()


if __name__ == "__main__":
    main()
