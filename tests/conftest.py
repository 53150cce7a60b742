import importlib.util
from pathlib import Path

import numpy as np
import pytest


@pytest.fixture(scope="session")
def jacksboro():
    """The real DEM matplotlib ships: (344, 403) int16 elevations."""
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        return d["elevation"].copy()


@pytest.fixture(scope="session")
def jacksboro_png(tmp_path_factory, jacksboro):
    """Jacksboro saved as a 16-bit grey PNG (elevations are positive metres)."""
    import imageio.v3 as iio

    path = tmp_path_factory.mktemp("dem") / "jacksboro.png"
    assert jacksboro.min() >= 0
    iio.imwrite(path, jacksboro.astype(np.uint16))
    return path


def random_surface(rng, H, W, holes=False):
    z = rng.normal(size=(H, W)).cumsum(0).cumsum(1) / 10 + rng.normal(size=(H, W))
    if holes:
        z[rng.random((H, W)) < 0.1] = np.nan
    return z


def random_selection(rng, valid, n, corners=True):
    H, W = valid.shape
    flat = np.flatnonzero(valid)
    pick = rng.choice(flat, size=n, replace=False)
    v = np.c_[pick // W, pick % W]
    if corners:
        v = np.unique(np.concatenate([[[0, 0], [0, W - 1], [H - 1, 0], [H - 1, W - 1]], v]), axis=0)
    return v


ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args):
    """Invoke the ``surfopt`` command in-process; arguments may be paths or numbers."""
    from click.testing import CliRunner

    from surfopt.cli import cli

    return CliRunner().invoke(cli, [str(a) for a in args])


def load_data_gen(name):
    """Import ``data_gen/NAME.py`` (not a package: the generators are scripts)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "data_gen" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def assert_fails_cleanly(res, message, folder, *never):
    """A CLI run that failed as a user mistake should: non-zero exit, one stderr line holding
    ``message``, no traceback, none of the ``never`` paths written, no temporary file left."""
    assert res.exit_code != 0, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert "Traceback" not in res.output
    assert not any(p.exists() for p in never)
    assert not list(folder.glob(".*.part"))


def crashy(task):
    """A batch task function for the worker-crash test: kills its worker process for an input
    named ``bad`` (like a segfaulting decoder), succeeds otherwise. Module-level, so spawned
    workers unpickle it by name."""
    import os
    import time

    if "bad" in task["input"]:
        os._exit(3)
    time.sleep(0.05)
    return {"ok": True, "result": {"input": task["input"]}, "pid": os.getpid()}


def batch_cli(*args, timeout=240):
    """``surfopt batch ARGS`` as a separate process (the console script of this interpreter)."""
    import subprocess
    import sys

    exe = str(Path(sys.executable).parent / "surfopt")
    return subprocess.run(
        [exe, "batch", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def small_inputs(folder: Path, names, seed: int = 1, shape=(40, 50)) -> Path:
    """``.npy`` random surfaces at ``folder/name`` for each name (folders created)."""
    rng = np.random.default_rng(seed)
    for name in names:
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        np.save(p, rng.normal(size=shape).cumsum(0).cumsum(1) / 10 + rng.normal(size=shape))
    return folder


def pixel_centre(transform, r, c):
    """The hand formula: x = a(c+.5) + b(r+.5) + xoff, y = d(c+.5) + e(r+.5) + yoff."""
    a, b, xoff, d, e, yoff = transform
    return a * (c + 0.5) + b * (r + 0.5) + xoff, d * (c + 0.5) + e * (r + 0.5) + yoff


@pytest.fixture(scope="module")
def utm_dem(tmp_path_factory):
    """(path, z, valid, transform): a 48 x 64 UTM 33N int16 GeoTIFF with no-data voids."""
    g = load_data_gen("geotiff_dem")
    z, valid, t = g.dem()
    path = tmp_path_factory.mktemp("geo") / "dem.tif"
    g.write(path, z, t)
    return path, z, valid, t


def assert_world_mesh(mesh_path, report, z, valid, transform):
    """The exported mesh's vertices + ``world_offset`` are the pixel centres to 1 mm, with the
    grid's heights; no vertex on a void; the offset is the automatic one; faces point up."""
    import trimesh

    vrc = np.asarray(report["vertices_rc"])
    assert valid[vrc[:, 0], vrc[:, 1]].all()  # no vertex on a void
    offset = np.asarray(report["world_offset"])
    assert offset[2] == 0 and np.abs(offset[:2]).min() > 1e5  # auto: near the data
    mesh = trimesh.load(mesh_path, process=False)
    assert len(mesh.vertices) == len(vrc)
    x, y = pixel_centre(transform, vrc[:, 0], vrc[:, 1])
    np.testing.assert_allclose(mesh.vertices[:, 0] + offset[0], x, rtol=0, atol=1e-3)
    np.testing.assert_allclose(mesh.vertices[:, 1] + offset[1], y, rtol=0, atol=1e-3)
    np.testing.assert_allclose(mesh.vertices[:, 2], z[vrc[:, 0], vrc[:, 1]], atol=1e-3)
    assert (mesh.face_normals[:, 2] > 0).all()
    return mesh


def assert_exact_world_ply(mesh_path, report, transform):
    """``--origin none``: a float64 PLY whose x, y are the pixel centres exactly (no offset)."""
    import trimesh

    assert report["world_offset"] == [0.0, 0.0, 0.0]
    assert b"property double x" in Path(mesh_path).read_bytes()[:300]
    vrc = np.asarray(report["vertices_rc"])
    mesh = trimesh.load(mesh_path, process=False)
    x, y = pixel_centre(transform, vrc[:, 0], vrc[:, 1])
    np.testing.assert_array_equal(mesh.vertices[:, 0], x)
    np.testing.assert_array_equal(mesh.vertices[:, 1], y)


@pytest.fixture(scope="session")
def head(tmp_path_factory):
    """A closed head (``data_gen/head_mesh.py``, seed 0, 48 x 96) and its PLY file (read only)."""
    mesh = load_data_gen("head_mesh").head_mesh(np.random.default_rng(0), n_lat=48, n_lon=96)
    path = tmp_path_factory.mktemp("head") / "head.ply"
    mesh.export(path)
    return mesh, path
