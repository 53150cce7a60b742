"""The tiled path's time budget: one cap for the whole conversion, shared out
across tiles as they start; an evaluation budget keeps the mesh a function of the seed."""

from __future__ import annotations

import heapq
import json
import time
from dataclasses import dataclass, field

import numpy as np
import pytest

from conftest import load_data_gen, run_cli
from surfopt.optimize.budget import default_time_cap
from surfopt.tiles import array_source, mesh_tiled, pipeline
from surfopt.tiles.pipeline import MIN_TILE_SECONDS, TimeShares

terrain = load_data_gen("synthetic_terrain")


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def perf_counter(self):
        return self.now


@dataclass
class Task:
    """Stands for a MeshTask: TimeShares only replaces ``run``."""

    run: dict = field(default_factory=dict)


def simulate(monkeypatch, work, slots, deadline, use=1.0):
    """List scheduling on ``slots`` slots, each tile running ``use`` times its limit; returns
    (limits, end times). The next tile is prepared when a slot frees, as the executor does."""
    clock = FakeClock()
    monkeypatch.setattr(pipeline, "time", clock)
    shares = TimeShares(clock.now + deadline, work, slots)
    start = clock.now
    free = [(start, s) for s in range(slots)]
    heapq.heapify(free)
    limits, ends = [], []
    for k in range(len(work)):
        t, s = heapq.heappop(free)
        clock.now = max(clock.now, t)
        lim = shares(k, Task()).run["time_limit"]
        limits.append(lim)
        ends.append(clock.now + use * lim)
        heapq.heappush(free, (ends[-1], s))
    return np.array(limits), np.array(ends) - start


@pytest.mark.parametrize("slots", [1, 2, 3])
def test_time_shares_end_every_tile_by_the_deadline(monkeypatch, slots):
    rng = np.random.default_rng(slots)
    for _ in range(20):
        work = rng.integers(1, 400, size=rng.integers(1, 60)).astype(float)
        work[rng.integers(len(work))] *= 50  # one tile holds most of the work
        limits, ends = simulate(monkeypatch, work, slots, 10.0)
        above = limits > MIN_TILE_SECONDS  # (a tile at the floor may end just past it)
        assert ends[above].max() <= 10.0 + 1e-9
        assert (limits >= MIN_TILE_SECONDS).all() and above.mean() > 0.5


def test_time_shares_use_the_time_and_pass_on_what_a_tile_leaves(monkeypatch):
    work = np.full(40, 100.0)
    limits, ends = simulate(monkeypatch, work, 2, 10.0)
    assert ends.max() >= 9.5  # equal tiles: the slots stay busy to the end
    np.testing.assert_allclose(limits, limits[0], rtol=0.06)  # and share it evenly
    # tiles that stop at half their limit (ega stalled): the later ones get what they left
    limits, ends = simulate(monkeypatch, work, 2, 10.0, use=0.5)
    assert limits[-1] > 2 * limits[0] and ends.max() <= 10.0 + 1e-9


def test_time_shares_follow_the_work_and_never_go_below_the_floor(monkeypatch):
    limits, _ = simulate(monkeypatch, [100.0, 300.0], 2, 8.0)
    # 16 s of slots: 1/4 of it; then all 12 left, but one slot has only 8 s to the deadline
    np.testing.assert_allclose(limits, [4.0, 8.0])
    # out of time before meshing (a slow survey): every tile gets the floor (greedy seed)
    limits, _ = simulate(monkeypatch, [100.0] * 5, 2, -1.0)
    np.testing.assert_allclose(limits, MIN_TILE_SECONDS)


def test_time_shares_hand_ega_its_stall_keyed_default():
    t = TimeShares(time.perf_counter() + 5.0, [1.0], 1, key="default_time_limit")
    out = t(0, Task({"time_limit": None, "max_evaluations": None}))
    assert set(out.run) == {"max_evaluations", "default_time_limit"}
    assert 4.0 < out.run["default_time_limit"] <= 5.0


def test_default_time_cap_scales_with_the_raster():
    assert default_time_cap(8192 * 8192) == 60.0
    assert default_time_cap(1000 * 1000) == 5.0  # the untiled default's cap
    assert default_time_cap(16384 * 16384) == 60.0
    assert 16.0 < default_time_cap(4097 * 4097) < 17.0


def test_default_budget_bounds_the_whole_tiled_run(monkeypatch):
    # a 2-s default: before, each of the 16 tiles ran ega to its own stall or 5-s cap
    from surfopt.optimize import budget

    monkeypatch.setattr(budget, "DEFAULT_CAP_MIN", 2.0)
    monkeypatch.setattr(budget, "DEFAULT_CAP_PER_MPOINT", 0.0)
    from surfopt.workflows.convert import ConvertOptions
    from surfopt.workflows.deadline import conversion_deadline

    z = terrain.fbm(129, 129, seed=3)
    t0 = time.perf_counter()
    deadline = conversion_deadline(ConvertOptions(n=700, method="ega"), z.size, t0, tiled=True)
    assert deadline.keeps_stall and deadline.default
    tm = mesh_tiled(array_source(z), 700, tile_size=32, method="ega", seed=1, deadline=deadline)
    wall = time.perf_counter() - t0
    b = tm.time_budget
    assert b["default"] and b["total_seconds"] == 2.0 and b["slots"] == 1
    assert b["tile_limit_seconds"]["max"] <= 2.0
    assert wall < 2.0 + 1.5  # the per-tile evaluation and stitching are outside the limits
    greedy = mesh_tiled(array_source(z), 700, tile_size=32, method="greedy")
    assert tm.sse < greedy.sse  # the shares are spent searching: better than the seeds


def test_evaluation_budget_alone_sets_no_clock():
    z = terrain.fbm(65, 65, seed=4)
    a = mesh_tiled(array_source(z), 120, tile_size=32, method="ega", max_evaluations=400)
    b = mesh_tiled(array_source(z), 120, tile_size=32, method="ega", max_evaluations=400)
    assert a.time_budget is None
    assert np.array_equal(a.vertices_rc, b.vertices_rc)
    assert np.array_equal(a.triangles, b.triangles)
    assert mesh_tiled(array_source(z), 120, tile_size=32, method="greedy").time_budget is None


def test_cli_time_limit_bounds_the_conversion_and_is_reported(tmp_path):
    np.save(tmp_path / "a.npy", terrain.fbm(97, 97, seed=5))
    rep = tmp_path / "a.json"
    res = run_cli("convert", tmp_path / "a.npy", "-o", tmp_path / "a.ply", "-n", 150, "--tiles",
                  "on", "--tile-size", 32, "--time-limit", 2, "--workers", 1, "--report", rep)  # fmt: skip
    assert res.exit_code == 0, res.output
    r = json.loads(rep.read_text())
    assert r["time_budget"]["total_seconds"] == 2.0 and not r["time_budget"]["default"]
    assert r["seconds_total"] < 2.0 + 1.5


def _ega(path, out, **tiles):
    import hashlib
    from pathlib import Path

    from surfopt.workflows.convert import ConvertOptions, convert
    from surfopt.workflows.tiled import TileOptions

    budget = {k: tiles.pop(k) for k in ("max_evaluations", "time_limit") if k in tiles}
    opts = ConvertOptions(n=300, method="ega", seed=3, **budget)
    rep = convert(path, Path(out), opts, tiles=TileOptions(mode="on", tile_size=40, **tiles))
    return hashlib.sha256(Path(out).read_bytes()).hexdigest(), rep


def test_ega_by_evaluations_gives_the_same_bytes_serial_pool_and_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    z = terrain.fbm(81, 121, seed=8)
    np.save(tmp_path / "r.npy", z)
    r = tmp_path / "r.npy"
    h1, rep1 = _ega(r, tmp_path / "s.ply", workers=1, max_evaluations=500)
    h2, rep2 = _ega(r, tmp_path / "p.ply", workers=2, max_evaluations=500)
    assert "time_budget" not in rep1 and h1 == h2 and rep1["sse"] == rep2["sse"]
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
        host="127.0.0.1",
    ) as cluster:  # fmt: skip
        addr = cluster.scheduler_address
        h3, _ = _ega(r, tmp_path / "d.ply", scheduler=addr, max_evaluations=500)
        # a time budget on Dask: tiles are fed as slots free up, each with its share
        _, rep4 = _ega(r, tmp_path / "t.ply", scheduler=addr, time_limit=4.0)
    assert h3 == h1
    b = rep4["time_budget"]
    assert b["slots"] == 2 and not b["default"] and rep4["n_vertices"] == 300
    assert len(rep4["tiles"]["per_tile"]) == rep4["tiles"]["count"] == 6
