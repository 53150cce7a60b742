"""Write the small input files the manual's examples use, into a folder.

Every command and snippet of the README and the manual names its inputs as these files do
(``dem.png``, ``dem.tif``, ``depth.png`` ...), so that they all run as written in the folder
this script fills; the tests run them there (``tests/test_docs.py``). The data are real where
installed packages ship them (matplotlib's Jacksboro DEM, scikit-image's motorcycle disparity
map, pymeshlab's face scan) and seeded synthetic otherwise (``data_gen/``), cut small so that
every example takes a second or two.

    .venv/bin/python docs/example_inputs.py DIR
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def jacksboro() -> np.ndarray:
    """Matplotlib's Jacksboro fault DEM (344 x 403, metres), float64."""
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        return d["elevation"].astype(np.float64)


def motorcycle() -> np.ndarray:
    """scikit-image's Middlebury motorcycle disparity map (500 x 741, +inf = no data)."""
    import skimage

    path = os.path.join(os.path.dirname(skimage.__file__), "data", "motorcycle_disp.npz")
    with np.load(path) as d:
        return d[d.files[0]].astype(np.float64)


def face000() -> Path:
    """pymeshlab's real face range scan."""
    import pymeshlab

    return Path(pymeshlab.__file__).parent / "tests/sample_meshes/rangemaps/face000.ply"


def _geotiff(path: Path, z: np.ndarray, transform, nodata=None, bands=1) -> None:
    import rasterio
    from rasterio.transform import Affine

    z = z if z.ndim == 3 else z[None]
    profile = dict(driver="GTiff", height=z.shape[1], width=z.shape[2], count=z.shape[0],
                   dtype=z.dtype, crs="EPSG:32633", transform=Affine(*transform))  # fmt: skip
    if nodata is not None:
        profile["nodata"] = nodata
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(z)


def write_all(out: Path) -> list[Path]:
    """Write every example input into ``out``; returns the paths written."""
    import imageio.v3 as iio
    from data_gen import geotiff_dem, render_depth
    from data_gen.head_mesh import head_mesh

    from surfopt.io.pfm import pfm_bytes

    out.mkdir(parents=True, exist_ok=True)
    written = []

    def put(name, fn):
        p = out / name
        p.parent.mkdir(parents=True, exist_ok=True)
        fn(p)
        written.append(p)

    j = jacksboro()[::4, ::4]  # 86 x 101
    lo, hi = j.min(), j.max()
    j16 = np.round((j - lo) / (hi - lo) * 65535).astype(np.uint16)
    put("dem.png", lambda p: iio.imwrite(p, j16))
    put("dem.npy", lambda p: np.save(p, j))
    rgb = np.stack([j16 >> 8, 255 - (j16 >> 8), np.full_like(j16 >> 8, 128)], -1).astype(np.uint8)
    put("rgb.png", lambda p: iio.imwrite(p, rgb))

    z, _, t = geotiff_dem.dem()  # 48 x 64 int16, UTM 33N, voids
    put("dem.tif", lambda p: geotiff_dem.write(p, z, t))
    ortho = np.stack([(z % 251), (z % 127) * 2, np.full_like(z, 90)]).clip(0, 255).astype(np.uint8)
    put("ortho.tif", lambda p: _geotiff(p, ortho, t))
    for k in range(2):
        zk, _, tk = geotiff_dem.dem(seed=k + 1)
        put(f"dems/site{k}.tif", lambda p, zk=zk, tk=tk: geotiff_dem.write(p, zk, tk))

    def depth(p):
        render_depth.write(p.with_suffix(""), width=80, height=60, f=75.0)
        (p.with_suffix(".json")).rename(p.parent / "camera.json")

    put("depth.png", depth)
    written.append(out / "camera.json")
    m = motorcycle()[100:400:3, 150:600:3]  # 100 x 150
    put("motorcycle.pfm", lambda p: p.write_bytes(pfm_bytes(m.astype(np.float32))))
    put("face000.ply", lambda p: shutil.copyfile(face000(), p))
    head = head_mesh(np.random.default_rng(0), n_lat=48, n_lon=96)
    put("head.ply", lambda p: head.export(p))
    put("head.xyz", lambda p: np.savetxt(p, head.vertices, fmt="%.4f"))

    for name, arr in (("a.png", j16[:60, :60]), ("b.png", j16[20:, 30:])):
        put(f"scans/{name}", lambda p, arr=arr: iio.imwrite(p, arr))
    put("scans/site1/c.npy", lambda p: np.save(p, j[10:70, 10:70]))
    for k in range(2):
        d, _, _ = render_depth.render(80, 60, 75.0)
        mm = np.round(np.roll(d, 3 * k, axis=1) * 1000).astype(np.uint16)
        put(f"rgbd/frame{k}.png", lambda p, mm=mm: iio.imwrite(p, mm))
        c = np.dstack([(mm >> 4).astype(np.uint8)] * 3)
        put(f"rgbd/frame{k}_rgb.png", lambda p, c=c: iio.imwrite(p, c))
    (out / "rgbd/camera.json").write_text(
        json.dumps({"fx": 75.0, "fy": 75.0, "cx": 39.5, "cy": 29.5})
    )
    return written


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folder", type=Path)
    args = ap.parse_args(argv)
    for p in write_all(args.folder):
        print(p)


if __name__ == "__main__":
    main()
