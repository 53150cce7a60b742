"""A large DEM to a complete Cesium terrain tileset: time, peak memory, tiles, bytes, and per
level the vertices and SSE of the optimized tiles against greedy-only tiles at the same bounds.

    python benchmarks/bench_terrain.py [SIZE] [--workers 2] [--tile-time 0.5]

The DEM is matplotlib's Jacksboro DEM resampled (cubic) to SIZE x SIZE (default 8192), with a
little seeded fractal detail, written as a GeoTIFF in EPSG:4326 whose pixels shrink with SIZE
(3" at 403 columns). Every tile's greedy count and SSE come from the same run (greedy is step 2
of each tile), so the ratios compare like with like.
"""

from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

import numpy as np


def make_dem(path, size: int, seed: int = 0) -> None:
    import rasterio
    from matplotlib import cbook
    from rasterio.transform import Affine
    from scipy.ndimage import zoom

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        z, lon0, lat0, dx = (
            d["elevation"].astype(np.float32),
            float(d["xmin"]),
            float(d["ymin"]),
            float(d["dx"]),
        )
    f = size / z.shape[1]
    big = zoom(z, (size / z.shape[0], f), order=3).astype(np.float32)
    rng = np.random.default_rng(seed)
    noise = zoom(rng.normal(size=(size // 16, size // 16)).astype(np.float32), 16, order=1)
    big += 2.0 * noise[: big.shape[0], : big.shape[1]]
    profile = dict(driver="GTiff", height=size, width=size, count=1, dtype="float32",
                   crs="EPSG:4326", transform=Affine(dx / f, 0, lon0, 0, -dx / f, lat0),
                   tiled=True, blockxsize=512, blockysize=512, nodata=np.nan)  # fmt: skip
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(big, 1)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("size", nargs="?", type=int, default=8192)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tile-time", type=float, default=0.5)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    from surfopt.terrain import build_tileset

    with tempfile.TemporaryDirectory() as tmp:
        dem = Path(tmp) / "dem.tif"
        make_dem(dem, a.size)
        t0 = time.perf_counter()
        rep = build_tileset(dem, Path(tmp) / "tiles", workers=a.workers, time_limit=a.tile_time)
        seconds = time.perf_counter() - t0
    peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
               resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024  # fmt: skip
    print(f"{a.size}^2 DEM, {a.workers} workers: {seconds:.1f} s, peak RSS {peak:.0f} MB "
          f"(largest process), levels 0-{rep['max_zoom']}, {rep['tiles']} tiles, "
          f"{rep['bytes'] / 1e6:.2f} MB")  # fmt: skip
    print("level  tiles  bound_m  vertices  greedy_v  v_ratio  sse_ratio  optimized")
    for lv in rep["levels"]:
        vr = lv["vertices"] / max(1, lv["greedy_vertices"])
        print(f"{lv['level']:5d} {lv['tiles']:6d} {lv['geometric_error']:8.2f} {lv['vertices']:9d} "
              f"{lv['greedy_vertices']:9d} {vr:8.3f} {lv['sse_ratio']:10.3f} {lv['optimized_tiles']:10d}")  # fmt: skip
    if a.json:
        Path(a.json).write_text(
            json.dumps({**rep, "wall_seconds": seconds, "peak_mb": peak}, indent=1)
        )


if __name__ == "__main__":
    main()
