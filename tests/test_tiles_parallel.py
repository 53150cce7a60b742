"""Tiles on a local pool and on a loopback Dask cluster give the serial run's bytes; memory is
bounded by the tile, not the raster."""

from __future__ import annotations

import hashlib
import tracemalloc

import numpy as np
import pytest

from conftest import load_data_gen
from surfopt.tiles import TileExecutor, mesh_tiled, open_source
from surfopt.tiles.pipeline import heap_bound
from surfopt.workflows.convert import ConvertOptions, convert
from surfopt.workflows.tiled import TileOptions

terrain = load_data_gen("synthetic_terrain")


def _convert(path, out, **tiles):
    from pathlib import Path

    opts = ConvertOptions(n=400, method="greedy", seed=3)
    rep = convert(path, Path(out), opts, tiles=TileOptions(mode="on", tile_size=40, **tiles))
    return hashlib.sha256(Path(out).read_bytes()).hexdigest(), rep


@pytest.fixture(scope="module")
def raster(tmp_path_factory):
    d = tmp_path_factory.mktemp("tiles")
    z = terrain.fbm(101, 121, seed=21)
    z[40:55, 35:50] = np.nan  # no data across a corner (40, 40)
    np.save(d / "r.npy", z)
    return d / "r.npy"


def test_local_pool_gives_the_serial_bytes(raster, tmp_path):
    h1, rep1 = _convert(raster, tmp_path / "serial.ply", workers=1)
    h2, rep2 = _convert(raster, tmp_path / "pool.ply", workers=2)
    assert rep1["tiles"]["executor"] == "serial" and rep2["tiles"]["executor"] == "local"
    assert h1 == h2 and rep1["sse"] == rep2["sse"] and rep1["n_vertices"] == 400


def test_dask_loopback_cluster_gives_the_local_bytes(raster, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
        host="127.0.0.1",
    ) as cluster:  # fmt: skip
        h_dask, rep = _convert(raster, tmp_path / "dask.ply", scheduler=cluster.scheduler_address)
        with distributed.Client(cluster, set_as_default=False) as client:
            ran = client.run(lambda: True)
    assert len(ran) == 2 and rep["tiles"]["executor"] == "dask"
    h_local, _ = _convert(raster, tmp_path / "local.ply", workers=2)
    assert h_dask == h_local


def test_peak_memory_grows_with_the_tile_not_the_raster(tmp_path):
    """Heap peak (tracemalloc) of a serial tiled run on a memory-mapped raster 4x larger than
    the bound: the stated formula holds and the peak barely moves with the raster."""
    z = terrain.fbm(600, 600, seed=22).astype(np.float64)
    np.save(tmp_path / "big.npy", np.tile(z, (2, 2)))  # 1200 x 1200, 11.5 MB on disk
    np.save(tmp_path / "small.npy", z)
    tile, n = 100, 800
    # imports allocate once, before anything is measured
    mesh_tiled(open_source(tmp_path / "small.npy"), 100, tile_size=300, method="greedy")
    peaks = {}
    for name in ("small", "big"):
        src = open_source(tmp_path / f"{name}.npy")
        tracemalloc.start()
        try:
            mesh_tiled(src, n, tile_size=tile, method="greedy", executor=TileExecutor(workers=1))
            peaks[name] = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
    for name, size in (("small", 600), ("big", 1200)):
        assert peaks[name] <= heap_bound((size, size), tile, n), (peaks, name)
    big, small = 1200 * 1200 * 8, 600 * 600 * 8
    assert heap_bound((1200, 1200), tile, n) < big / 4
    # the raster grew by 8.6 MB; the peak by a small fraction of that (border lines, records)
    assert peaks["big"] - peaks["small"] < 0.12 * (big - small), peaks


def test_pool_workers_do_not_outlive_a_killed_parent(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    psutil = pytest.importorskip("psutil")
    np.save(tmp_path / "r.npy", terrain.fbm(700, 700, seed=23))
    env = dict(os.environ)
    proc = subprocess.Popen(
        [sys.executable, "-m", "surfopt", "convert", str(tmp_path / "r.npy"), "-o",
         str(tmp_path / "r.ply"), "-n", "20000", "--method", "greedy", "--tiles", "on",
         "--tile-size", "40", "--workers", "2", "-q"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + 120
    kids = []
    while time.monotonic() < deadline and proc.poll() is None:
        kids = [p for p in parent.children(recursive=True) if "python" in p.name().lower()]
        if len(kids) >= 2:
            break
        time.sleep(0.1)
    assert len(kids) >= 2, "the pool never started"
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    gone, alive = psutil.wait_procs(kids, timeout=15)
    for p in alive:
        p.kill()
    assert not alive, f"{len(alive)} worker(s) outlived the parent"
    assert not (tmp_path / "r.ply").exists()
