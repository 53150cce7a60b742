"""Tiled meshing (issue 13): plan, borders, allocation, and the stitched mesh's validity against
naive twins on small tilings with adversarial borders."""

from __future__ import annotations

import numpy as np
import pytest

import surfopt
from conftest import assert_fails_cleanly, load_data_gen, run_cli
from naive import naive_cover_counts, naive_mesh_defects, naive_sse
from surfopt.exceptions import ParameterError
from surfopt.tiles import TileError, TilePlan, array_source, borders, mesh_tiled
from surfopt.tiles.plan import allocate, cuts
from surfopt.tiles.source import open_source

terrain = load_data_gen("synthetic_terrain")


# ---- plan, borders, allocation ------------------------------------------------------------


def test_cuts_and_windows_share_borders_and_allow_a_one_cell_last_tile():
    assert cuts(10, 4).tolist() == [0, 4, 8, 9]  # last tile: rows 8..9, one cell
    plan = TilePlan((10, 9), 4)
    assert plan.grid == (3, 2)
    assert plan.window(0, 0) == (0, 5, 0, 5)
    assert plan.window(2, 1) == (8, 10, 4, 9)  # shares row 8 with tile (1, 1), column 4 with (2, 0)
    segs = plan.segments()
    # 2 interior row cuts x 2 tile columns + 1 interior column cut x 3 tile rows
    assert len(segs) == 7 and len(set(segs)) == 7
    assert sum(len(plan.sides(*ij)) for ij in plan.tiles()) == 2 * len(segs)
    m = plan.line_mask(1, 1)  # rows 4..8, cols 4..8: shared top, bottom and left
    assert m[0].all() and m[-1].all() and m[:, 0].all() and not m[1:-1, 1:].any()


def test_line_greedy_takes_the_peak_of_a_tent_first_and_ends_are_vertices():
    z = np.array([0, 1, 2, 3, 9, 3, 2, 1, 0], float)
    valid = np.ones(9, bool)
    ends, order, keys = borders.line_greedy(z, valid, 5)
    assert ends.tolist() == [0, 8]
    assert order[0] == 4 and keys[0] == 9
    valid[:2] = False  # a no-data start: the first valid point is the end
    ends, _, _ = borders.line_greedy(z, valid, 5)
    assert ends.tolist() == [2, 8]
    # by hand: between (0, 0) and (4, 9) the line is 2.25 x, so the residues at x = 1, 2, 3 are
    # -1.25, -2.5, -3.75, and the same on the way down
    e, m = borders.profile_error(z, np.ones(9, bool), np.array([0, 4, 8]))
    assert e == pytest.approx(2 * (1.25**2 + 2.5**2 + 3.75**2))
    assert m == pytest.approx(3.75)


def test_choose_spends_the_budget_where_the_border_errs():
    flat = (np.zeros(50), np.ones(50, bool))
    rough = (np.random.default_rng(0).normal(size=50), np.ones(50, bool))
    vf, vr = borders.choose([flat, rough], 10)
    assert vf.tolist() == [0, 49] and len(vr) == 12


def test_allocate_equalises_marginal_error_and_sums_exactly():
    k = np.arange(0, 11, dtype=float)
    steep = (k, 1000.0 / (1 + k))
    gentle = (k, 10.0 / (1 + k))
    out = allocate([steep, gentle], 12, [100, 100])
    assert out.sum() == 12 and out[0] > out[1]
    # past both curves' ends the rest goes by free capacity
    out = allocate([steep, gentle], 50, [30, 100])
    assert out.sum() == 50 and out[0] <= 30
    with pytest.raises(ParameterError):
        allocate([steep], 5, [4])


# ---- the stitched mesh ----------------------------------------------------------------------


def check_stitched(z, tm, n):
    """Every validity property of a stitched mesh, against naive twins."""
    H, W = z.shape
    valid = np.isfinite(z)
    v, t = tm.vertices_rc, tm.triangles
    assert len(v) == n and len(np.unique(v[:, 0] * W + v[:, 1])) == n
    assert valid[v[:, 0], v[:, 1]].all()
    d = naive_mesh_defects(v, t)
    assert d["over_shared"] == 0 and d["flipped"] == 0 and d["degenerate"] == 0
    assert d["t_junctions"] == 0
    # boundary edges: only on the raster's outer border, or next to no data
    for (r0, c0), (r1, c1) in d["boundary"]:
        outer = (r0 == r1 and r0 in (0, H - 1)) or (c0 == c1 and c0 in (0, W - 1))
        if not outer:
            rr = np.linspace(r0, r1, 9).round().astype(int)
            cc = np.linspace(c0, c1, 9).round().astype(int)
            near = ~valid[
                np.clip(rr[:, None] + [-1, 0, 1], 0, H - 1).ravel(),
                np.clip(cc[:, None] + [-1, 0, 1], 0, W - 1).ravel(),
            ]
            assert near.any(), f"boundary edge {(r0, c0)}-{(r1, c1)} inside valid data"
    # every valid grid point in the union, no two triangles overlapping anywhere
    sse, max_abs, uncovered = naive_sse(np.nan_to_num(z), valid, v, t)
    assert uncovered == 0
    assert tm.sse == pytest.approx(sse, rel=1e-9, abs=1e-9)
    assert tm.max_error == pytest.approx(max_abs, rel=1e-9, abs=1e-12)
    rr, cc = np.mgrid[0 : H - 1, 0 : W - 1]
    probes = np.c_[rr.ravel() + 0.31, cc.ravel() + 0.57]
    counts = naive_cover_counts(v, t, probes)
    assert counts.max() == 1
    # the engine's evaluator on the whole raster agrees
    ev = surfopt.evaluate(surfopt.GridSurface.from_array(z), v, t)
    assert ev.sse == pytest.approx(tm.sse, rel=1e-9, abs=1e-9) and ev.uncovered == 0
    return counts


def test_ridge_along_a_tile_edge():
    H = W = 49
    rr, cc = np.mgrid[0:H, 0:W].astype(float)
    z = terrain.fbm(H, W, seed=3) * 0.1 + 40.0 * np.exp(-((rr - 16) ** 2) / 2.0)  # ridge on row 16
    n = 120
    tm = mesh_tiled(array_source(z), n, tile_size=16, method="greedy")
    counts = check_stitched(z, tm, n)
    assert counts.min() == 1  # a full grid: covered exactly once everywhere
    on_ridge = tm.vertices_rc[tm.vertices_rc[:, 0] == 16]
    assert len(on_ridge) >= 3  # the ridge's border got vertices


def test_no_data_across_a_tile_corner():
    H, W = 41, 45
    z = terrain.fbm(H, W, seed=4)
    rr, cc = np.mgrid[0:H, 0:W]
    z[(rr - 20) ** 2 + (cc - 20) ** 2 <= 30] = np.nan  # the corner of four tiles at (20, 20)
    z[20, 26:32] = np.nan  # and part of a shared segment
    n = 150
    tm = mesh_tiled(array_source(z), n, tile_size=20, method="greedy")
    assert not np.isnan(z[tm.vertices_rc[:, 0], tm.vertices_rc[:, 1]]).any()
    check_stitched(z, tm, n)


def test_one_cell_wide_last_tile_row_and_column():
    H, W = 34, 50  # cuts rows 0, 16, 32, 33 and cols 0, 16, 32, 48, 49
    z = terrain.fbm(H, W, seed=5)
    n = 140
    tm = mesh_tiled(array_source(z), n, tile_size=16, method="greedy")
    assert tm.plan.grid == (3, 4)
    counts = check_stitched(z, tm, n)
    assert counts.min() == 1


@pytest.mark.parametrize("method", ["ega", "fga", "uniform", "random", "pydelatin"])
def test_other_methods_keep_the_border_points(method):
    z = terrain.fbm(33, 33, seed=6)
    n = 60
    tm = mesh_tiled(array_source(z), n, tile_size=16, method=method, max_evaluations=300)
    check_stitched(z, tm, n)


def test_vertices_follow_error_not_area():
    H, W = 33, 65
    z = np.zeros((H, W))
    z[:, 33:] = terrain.fbm(H, 32, seed=7)  # the right tile rough, the left one (and the
    # column they share) flat: by area each would get half; by error the flat one needs only
    # its corners
    tm = mesh_tiled(array_source(z), 200, tile_size=32, method="greedy")
    per = {tuple(t["tile"]): t["n_vertices"] for t in tm.tiles}
    assert per[(0, 0)] == 4 and per[(0, 1)] == 200 - 4 + 2


def test_tiled_sse_close_to_untiled_greedy():
    z = terrain.fbm(257, 257, seed=8)
    n = 1300
    tm = mesh_tiled(array_source(z), n, tile_size=64, method="greedy")
    whole = surfopt.optimize(surfopt.GridSurface.from_array(z), n, method="greedy")
    assert tm.sse <= 1.10 * whole.sse


@pytest.mark.parametrize("workers", [1, 2])
def test_a_failing_tile_names_its_window(workers):
    from surfopt.tiles import TileExecutor
    from tile_helpers import BrokenSource

    z = terrain.fbm(33, 33, seed=9)
    src = BrokenSource(None, z.shape, "float64", array=z, broken_from=(16, 16))
    with TileExecutor(workers=workers) as ex, pytest.raises(TileError) as err:
        mesh_tiled(src, 50, tile_size=16, executor=ex)
    # only tile (1, 1) starts at row 16, column 16
    assert str(err.value) == "tile (1, 1) rows 16:33 cols 16:33: OSError: disk on fire"


# ---- sources --------------------------------------------------------------------------------


def test_npy_and_geotiff_windows_match_the_array(tmp_path):
    import rasterio
    from rasterio.transform import from_origin

    z = terrain.fbm(70, 90, seed=10).astype(np.float32)
    z[3, 4] = -9999
    np.save(tmp_path / "a.npy", z)
    for name, tiled in (("tiled.tif", True), ("striped.tif", False)):
        prof = dict(driver="GTiff", width=90, height=70, count=1, dtype="float32", nodata=-9999,
                    transform=from_origin(1000, 2000, 2, 3))  # fmt: skip
        if tiled:
            prof.update(tiled=True, blockxsize=16, blockysize=16)
        with rasterio.open(tmp_path / name, "w", **prof) as ds:
            ds.write(z, 1)
            if tiled:
                ds.build_overviews([2])  # overviews are never read
    win = (2, 40, 3, 61)
    want = z[2:40, 3:61].astype(np.float64)
    src = open_source(tmp_path / "a.npy", invalid_value=-9999)
    got, valid = src.read(win)
    assert src.shape == (70, 90) and (~valid).sum() == 1 and np.array_equal(got[valid], want[valid])
    for name in ("tiled.tif", "striped.tif"):
        src = open_source(tmp_path / name)
        got, valid = src.read(win)
        assert src.nodata == -9999 and (~valid).sum() == 1
        assert np.array_equal(got[valid], want[valid])
        x, y = src.frame.world([0], [0], [0])[0, :2]  # pixel centre of (0, 0)
        assert (x, y) == (1001.0, 1998.5)


# ---- convert, CLI ---------------------------------------------------------------------------


def test_cli_tiles_one_mesh_and_per_tile_meshes_whose_union_is_it(tmp_path):
    import json

    import trimesh

    z = terrain.fbm(80, 70, seed=11)
    np.save(tmp_path / "a.npy", z)
    res = run_cli("convert", tmp_path / "a.npy", "-o", tmp_path / "a.ply", "-n", 300, "--method",
                  "greedy", "--tiles", "on", "--tile-size", 32, "--workers", 1, "--report",
                  tmp_path / "a.json", "--tiles-out", tmp_path / "t", "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    rep = json.loads((tmp_path / "a.json").read_text())
    assert rep["n_vertices"] == 300 and rep["tiles"]["count"] == 9
    assert sum(t["n_vertices"] for t in rep["tiles"]["per_tile"]) >= 300  # borders counted twice
    whole = trimesh.load(tmp_path / "a.ply", process=False)
    assert len(whole.vertices) == 300
    faces = set()
    for f in sorted((tmp_path / "t").glob("tile_*.ply")):
        m = trimesh.load(f, process=False)
        assert (tmp_path / "t" / (f.stem + ".json")).exists()
        for tri in np.round(m.vertices[m.faces], 9):
            faces.add(tuple(sorted(map(tuple, tri))))
    want = {tuple(sorted(map(tuple, tri))) for tri in np.round(whole.vertices[whole.faces], 9)}
    assert faces == want
    sse, _, unc = naive_sse(z, np.isfinite(z), np.array(rep["vertices_rc"]),
                            np.array(rep["triangles"]))  # fmt: skip
    assert unc == 0 and rep["sse"] == pytest.approx(sse, rel=1e-9)


def test_cli_tiles_refuses_what_it_cannot_do(tmp_path):
    np.save(tmp_path / "a.npy", terrain.fbm(40, 40, seed=12))
    res = run_cli("convert", tmp_path / "a.npy", "-o", tmp_path / "a.ply", "-n", 50,
                  "--tiles", "on", "--triangulation", "ddt")  # fmt: skip
    assert_fails_cleanly(res, "--tiles on does not work with --triangulation ddt", tmp_path,
                         tmp_path / "a.ply")  # fmt: skip
    res = run_cli("convert", tmp_path / "a.npy", "-o", tmp_path / "a.ply", "-n", 2,
                  "--tiles", "on", "--tile-size", 8)  # fmt: skip
    assert_fails_cleanly(res, "n = 2", tmp_path, tmp_path / "a.ply")


@pytest.mark.parametrize("workers", [1, 2])
def test_cli_failing_tile_writes_nothing(tmp_path, monkeypatch, workers):
    import surfopt.tiles as T

    real = T.open_source

    def broken(*a, **k):
        src = real(*a, **k)
        src.path = str(tmp_path / "gone.npy")  # the file vanishes after the header was read
        return src

    monkeypatch.setattr(T, "open_source", broken)
    np.save(tmp_path / "a.npy", terrain.fbm(40, 40, seed=13))
    res = run_cli("convert", tmp_path / "a.npy", "-o", tmp_path / "a.ply", "-n", 60, "--tiles",
                  "on", "--tile-size", 16, "--workers", workers, "--report", tmp_path / "a.json")  # fmt: skip
    # serially tile (0, 0) fails first; with a pool, this process reads the borders while the
    # workers survey, and may be the first to find the file gone
    first = "tile (0, 0) rows 0:17 cols 0:17" if workers == 1 else "gone.npy"
    assert_fails_cleanly(res, first, tmp_path, tmp_path / "a.ply", tmp_path / "a.json")


def test_cli_tiles_fraction_counts_the_valid_points(tmp_path):
    import json

    z = terrain.fbm(60, 50, seed=14)
    z[:10, :10] = np.nan
    np.save(tmp_path / "a.npy", z)
    res = run_cli("convert", tmp_path / "a.npy", "-o", tmp_path / "a.obj", "--fraction", 0.05,
                  "--method", "greedy", "--tiles", "on", "--tile-size", 20, "--workers", 1,
                  "--report", tmp_path / "a.json", "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    rep = json.loads((tmp_path / "a.json").read_text())
    valid = int(np.isfinite(z).sum())
    assert rep["valid_points"] == valid and rep["n_vertices"] == round(0.05 * valid)


def test_auto_tiles_above_4096_squared_points(tmp_path):
    from surfopt.workflows.convert import ConvertOptions
    from surfopt.workflows.tiled import TileOptions, wants_tiles

    opts = ConvertOptions(n=100, method="greedy")
    for name, shape, want in (("small", (4096, 4096), False), ("big", (4097, 4096), True)):
        # only the header is read: a sparse file of the right shape is enough
        np.lib.format.open_memmap(tmp_path / f"{name}.npy", "w+", np.float32, shape).flush()
        assert wants_tiles(tmp_path / f"{name}.npy", opts, TileOptions()) is want
    assert not wants_tiles(tmp_path / "big.npy", opts, TileOptions(mode="off"))
    assert wants_tiles(tmp_path / "small.npy", opts, TileOptions(mode="on"))
    with pytest.raises(ParameterError, match="--tiles-out needs tiling"):
        wants_tiles(tmp_path / "small.npy", opts, TileOptions(mode="off", tiles_out="x"))


def test_cli_tiled_geotiff_world_coordinates_and_no_data(tmp_path):
    import json

    import rasterio
    import trimesh
    from rasterio.transform import Affine

    z = terrain.fbm(50, 60, seed=15).astype(np.float32)
    z[20:26, 25:31] = -9999  # no data across the tile corner (24, 24)
    t = Affine(2.0, 0.0, 1000.0, 0.0, -3.0, 5000.0)
    with rasterio.open(tmp_path / "d.tif", "w", driver="GTiff", width=60, height=50, count=1,
                       dtype="float32", nodata=-9999, transform=t) as ds:  # fmt: skip
        ds.write(z, 1)
    res = run_cli("convert", tmp_path / "d.tif", "-o", tmp_path / "d.ply", "-n", 200, "--method",
                  "greedy", "--tiles", "on", "--tile-size", 24, "--workers", 1, "--report",
                  tmp_path / "d.json", "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    rep = json.loads((tmp_path / "d.json").read_text())
    v = np.array(rep["vertices_rc"])
    assert (z[v[:, 0], v[:, 1]] != -9999).all()
    mesh = trimesh.load(tmp_path / "d.ply", process=False)
    # pixel centres through the transform, heights as stored; exported + world_offset = world
    want = np.c_[1000 + 2 * (v[:, 1] + 0.5), 5000 - 3 * (v[:, 0] + 0.5), z[v[:, 0], v[:, 1]]]
    assert rep["world_offset"][2] == 0 and rep["world_offset"][0] != 0  # auto, as untiled
    assert np.allclose(mesh.vertices + rep["world_offset"], want)
    zz = np.where(z == -9999, np.nan, z).astype(np.float64)
    sse, _, unc = naive_sse(np.nan_to_num(zz), np.isfinite(zz), v, np.array(rep["triangles"]))
    assert unc == 0 and rep["sse"] == pytest.approx(sse, rel=1e-9)
    # upward normals: faces wind counter-clockwise seen from above
    assert (mesh.face_normals[:, 2] > 0).all()
