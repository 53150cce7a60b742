"""Seeded generators of the data of the paper's experiments (a) and (c).

* (a) ``paper_matching_opt.npy``: the 16x16 binary target ``opt`` with 34 ones. The paper's
  Fig. 5 is not in the text, so the target is a seeded, clustered pattern: the 34 largest cells
  of a smoothed Gaussian noise field (a few blobs, closer to a "mesh" target than scattered
  cells).
* (c) ``paper_face_40x40.npy``: a 40x40 height grid (mm) resampled from the real range scan
  ``pymeshlab/tests/sample_meshes/rangemaps/face000.ply`` (a statue's head scanned from the
  front). The scan is a range map seen along -z, so the orthographic depth ``z(x, y)`` is a
  faithful "3-D image" of the face: small stray scan fragments are dropped, a 100 mm square
  window over eyebrows, eyes, nose, mouth and chin is sampled by linear interpolation of the
  scan points, grid points farther than 1.5 mm from any scan point count as holes and take the
  nearest sampled height. Heights are shifted so the lowest is 0; rows run down the face.
  This stands in for the paper's cylindrical face image (Fig. 12); the cylinder importer of
  ``surfopt.io`` is not needed at run time.
* (b) is analytic and needs no file: see :func:`surfopt.workflows.paper.function_surface`.

Run ``python data_gen/paper_data.py`` to (re)write both files into ``src/surfopt/data/``; the
files are committed, so ``surfopt paper`` needs neither this script nor pymeshlab.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

OPT_SEED = 1
OPT_SHAPE = (16, 16)
OPT_ONES = 34

FACE_SIZE = 40
FACE_WINDOW = (-10.0, 30.0, 100.0)  # centre x, top y, side (mm, scan frame)
FACE_HOLE_MM = 1.5

DATA_DIR = Path(__file__).resolve().parents[1] / "src" / "surfopt" / "data"


def matching_target(seed: int = OPT_SEED, shape=OPT_SHAPE, ones: int = OPT_ONES) -> np.ndarray:
    """The seeded target of experiment (a).

    Returns
    -------
    ndarray of shape ``shape``, bool
        Exactly ``ones`` True cells.
    """
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    field = gaussian_filter(rng.standard_normal(shape), sigma=1.5, mode="reflect")
    order = np.argsort(field.ravel(), kind="stable")[::-1]
    opt = np.zeros(shape[0] * shape[1], dtype=bool)
    opt[order[:ones]] = True
    return opt.reshape(shape)


def face_scan_path() -> Path:
    """face000.ply inside the installed pymeshlab package."""
    import pymeshlab

    path = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "rangemaps" / "face000.ply"
    if not path.exists():
        raise FileNotFoundError(path)
    return path


def face_grid(path=None, size: int = FACE_SIZE, window=FACE_WINDOW) -> np.ndarray:
    """Orthographic depth of the face scan on a ``size x size`` grid.

    Returns
    -------
    ndarray of shape (size, size), float64
        Height in mm towards the scanner, minimum 0; row 0 is the top of the window.
    """
    import trimesh
    from scipy.interpolate import griddata
    from scipy.spatial import cKDTree

    mesh = trimesh.load(path or face_scan_path(), process=False)
    parts = mesh.split(only_watertight=False)
    keep = max(len(p.vertices) for p in parts) // 100
    v = np.concatenate([np.asarray(p.vertices) for p in parts if len(p.vertices) >= keep])
    cx, top, side = window
    xs = np.linspace(cx - side / 2, cx + side / 2, size)
    ys = np.linspace(top, top - side, size)
    X, Y = np.meshgrid(xs, ys)
    Z = griddata(v[:, :2], v[:, 2], (X, Y), method="linear")
    dist, _ = cKDTree(v[:, :2]).query(np.column_stack([X.ravel(), Y.ravel()]))
    hole = np.isnan(Z) | (dist.reshape(X.shape) > FACE_HOLE_MM)
    Z[hole] = np.nan
    ok = ~hole
    Z[hole] = griddata(np.column_stack([X[ok], Y[ok]]), Z[ok], (X[hole], Y[hole]), method="nearest")
    return Z - Z.min()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=DATA_DIR)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    opt = matching_target()
    np.save(args.out / "paper_matching_opt.npy", opt)
    face = face_grid()
    np.save(args.out / "paper_face_40x40.npy", face.astype(np.float64))
    print(f"opt: {opt.shape}, {int(opt.sum())} ones; face: {face.shape}, 0..{face.max():.1f} mm")


if __name__ == "__main__":
    main()
