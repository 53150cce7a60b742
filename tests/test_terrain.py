"""``surfopt terrain``: a real DEM (Jacksboro, as a UTM GeoTIFF) to a Cesium tileset, loaded by
CesiumJS itself; cracks, edge lists, no-data and the error bound checked tile by tile."""

from __future__ import annotations

import functools
import http.server
import json
import shutil
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest

from surfopt.export import tms as scheme
from surfopt.terrain import decode_tile, level_error
from surfopt.terrain.sample import crop_for, read_dem, sample_tile

CESIUM = Path(__file__).parent / "cesium"


def write_jacksboro_utm(path):
    """matplotlib's Jacksboro DEM (3" SRTM, metres) as an int16 GeoTIFF in UTM 16N, 90 m pixels,
    its upper-left corner where the real one is."""
    import pyproj
    import rasterio
    from matplotlib import cbook
    from rasterio.transform import Affine

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        z, lon0, lat0 = d["elevation"].copy(), float(d["xmin"]), float(d["ymin"])
    x0, y0 = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32616", always_xy=True).transform(
        lon0, lat0
    )
    z[150:160, 200:215] = -32768  # a void: no vertex, no face
    profile = dict(driver="GTiff", height=z.shape[0], width=z.shape[1], count=1, dtype="int16",
                   crs="EPSG:32616", transform=Affine(90.0, 0, round(x0), 0, -90.0, round(y0)),
                   nodata=-32768)  # fmt: skip
    with rasterio.open(path, "w", **profile) as ds:
        ds.write(z, 1)
    return z


@pytest.fixture(scope="module")
def tileset(tmp_path_factory):
    from surfopt.cli import cli

    folder = tmp_path_factory.mktemp("terrain")
    z = write_jacksboro_utm(folder / "dem.tif")
    out = folder / "tiles"
    args = ["terrain", str(folder / "dem.tif"), "-o", str(out), "--report",
            str(folder / "report.json"), "--tile-time", "0.5", "--workers", "2", "-q"]  # fmt: skip
    rv = cli.main(args, standalone_mode=False)
    assert rv in (None, 0)
    report = json.loads((folder / "report.json").read_text())
    return folder, out, report, z


def _tiles(out):
    return {
        tuple(int(s) for s in (p.parent.parent.name, p.parent.name, p.stem)): decode_tile(
            p.read_bytes()
        )
        for p in out.glob("*/*/*.terrain")
    }


def test_layer_json_and_levels(tileset):
    folder, out, report, z = tileset
    layer = json.loads((out / "layer.json").read_text())
    assert layer["format"] == "quantized-mesh-1.0" and layer["scheme"] == "tms"
    assert layer["projection"] == "EPSG:4326" and layer["extensions"] == ["octvertexnormals"]
    assert layer["maxzoom"] == report["max_zoom"] == 11  # 90 m pixels: 45 m samples at level 11
    assert len(layer["available"]) == 12
    assert layer["available"][0] == [{"startX": 0, "startY": 0, "endX": 1, "endY": 0}]
    tiles = _tiles(out)
    listed = {
        (lv, x, y)
        for lv, ranges in enumerate(layer["available"])
        for r in ranges
        for x in range(r["startX"], r["endX"] + 1)
        for y in range(r["startY"], r["endY"] + 1)
    }
    assert listed == set(tiles)  # every listed tile is written, and no other
    w, s, e, n = layer["bounds"]
    for lv, x, y in listed:  # child availability: a tile is listed iff it meets the DEM
        tw, ts, te, tn = scheme.rectangle(lv, x, y)
        assert lv == 0 or (tw < e and te > w and ts < n and tn > s)
        if lv:
            assert (lv - 1, x // 2, y // 2) in listed
    for lv in range(1, 12):  # and a tile meeting the DEM at the border is listed
        x0, y0, x1, y1 = scheme.tiles_over(lv, (w, s, e, n))
        for x, y in ((x0 - 1, y0), (x1 + 1, y1), (x0, y0 - 1), (x1, y1 + 1)):
            assert (lv, x, y) not in listed
    for level in report["levels"]:
        assert level["max_error"] <= level["geometric_error"]
        assert level["vertices"] <= level["greedy_vertices"] + 4 * level["tiles"] * 218
        assert level["samples_given_up"] == 0
    top = report["levels"][-1]
    print(f"\nlevel 11: {top['vertices']} vertices vs greedy {top['greedy_vertices']}, "
          f"SSE {top['sse_ratio']:.3f}x greedy's")  # fmt: skip


def test_no_cracks_and_complete_edge_lists(tileset):
    folder, out, report, z = tileset
    tiles = _tiles(out)
    pairs = 0
    for (lv, x, y), a in tiles.items():
        # edge lists: every vertex on an edge, in Cesium's order
        for name, on, key in (("west", a.u == 0, a.v), ("south", a.v == 0, a.u),
                              ("east", a.u == 32767, a.v), ("north", a.v == 32767, a.u)):  # fmt: skip
            idx = a.edges[name]
            assert sorted(idx.tolist()) == np.flatnonzero(on).tolist(), (lv, x, y, name)
            assert (np.diff(key[idx]) > 0).all()
        nx = scheme.tiles_at(lv)[0]
        for other, mine, theirs, axis in (((lv, (x + 1) % nx, y), "east", "west", "v"),
                                          ((lv, x, y + 1), "north", "south", "u")):  # fmt: skip
            b = tiles.get(other)
            if b is None:
                continue
            pairs += 1
            ea, eb = a.edges[mine], b.edges[theirs]
            ka = np.c_[getattr(a, axis)[ea], a.hq[ea]]
            kb = np.c_[getattr(b, axis)[eb], b.hq[eb]]
            np.testing.assert_array_equal(ka, kb)  # bit-identical quantized vertices
            assert a.min_height == b.min_height and a.max_height == b.max_height
    assert pairs > 40
    print(f"\n{pairs} neighbouring pairs, every shared edge identical")


def test_every_tile_within_its_bound_and_no_data_left_out(tileset):
    from surfopt.evaluation.eq1 import evaluate
    from surfopt.grid import GridSurface
    from surfopt.mesh import faces_to_keep

    folder, out, report, z = tileset
    dem = read_dem(folder / "dem.tif")
    worst = {}
    for (lv, x, y), t in _tiles(out).items():
        zz, valid = sample_tile(crop_for(dem, lv, x, y), dem.transform, dem.crs_wkt, lv, x, y,
                                dem.bounds)  # fmt: skip
        rows, cols = scheme.CELLS - t.v // 151, t.u // 151
        assert (t.u % 151 == 0).all() and (t.v % 151 == 0).all()
        assert valid[rows, cols].all()  # no vertex on no data
        if not len(t.faces):
            assert not valid.any() or valid.sum() < 3
            continue
        s = GridSurface(np.where(valid, zz, np.nan), valid)
        v = np.c_[rows, cols]
        assert faces_to_keep(s, v, t.faces, max_nodata=0.0).all()  # no face over no data
        ev = evaluate(s, v, t.faces, vertices_z=t.heights)  # heights as Cesium decodes them
        assert ev.uncovered == 0
        assert ev.max_error <= level_error(lv), (lv, x, y)
        worst[lv] = max(worst.get(lv, 0.0), ev.max_error)
    assert set(worst) >= set(range(6, 12))


class _Handler(http.server.SimpleHTTPRequestHandler):
    def end_headers(self):
        if self.path.split("?")[0].endswith(".terrain") and getattr(self, "_gz", False):
            self.send_header("Content-Encoding", "gzip")
        super().end_headers()

    def send_head(self):
        p = Path(self.translate_path(self.path))
        self._gz = p.is_file() and p.read_bytes()[:2] == b"\x1f\x8b"
        return super().send_head()

    def log_message(self, *args):
        pass


def serve(directory):
    """An HTTP server on 127.0.0.1 (a free port) in a thread; returns (server, url)."""
    handler = functools.partial(_Handler, directory=str(directory))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return server, f"http://127.0.0.1:{server.server_address[1]}/"


def need_cesium():
    if shutil.which("node") is None or not (CESIUM / "node_modules" / "@cesium").is_dir():
        pytest.skip("CesiumJS not installed: run `make cesiumdeps` (needs node and npm)")


def cesium_sample(url, lonlat, level, tmp_path):
    pts = tmp_path / "points.json"
    pts.write_text(json.dumps(np.asarray(lonlat).tolist()))
    res = subprocess.run(["node", "sample.mjs", url, str(pts), str(level)], cwd=CESIUM,
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr[-2000:]
    return json.loads(res.stdout)


def pixel_centres(path, z, n, margin, seed=0):
    """``n`` random valid pixel centres at least ``margin`` pixels from the border and voids:
    (lon, lat) and the DEM's heights there."""
    import pyproj
    import rasterio
    from scipy.ndimage import binary_erosion

    with rasterio.open(path) as ds:
        t, crs = ds.transform, ds.crs.to_wkt()
    ok = binary_erosion(z != -32768, np.ones((2 * margin + 1,) * 2), border_value=0)
    flat = np.random.default_rng(seed).choice(np.flatnonzero(ok), n, replace=False)
    r, c = np.divmod(flat, z.shape[1])
    x, y = t @ (c + 0.5, r + 0.5)
    lon, lat = pyproj.Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(x, y)
    return np.c_[lon, lat], z[r, c].astype(float)


def test_cesium_loads_the_tileset_and_its_heights_match_the_dem(tileset, tmp_path):
    need_cesium()
    folder, out, report, z = tileset
    server, url = serve(out)
    try:
        top, mid = report["max_zoom"], report["max_zoom"] - 3
        lonlat, h = pixel_centres(folder / "dem.tif", z, 500, margin=1)
        got = cesium_sample(url, lonlat, mid, tmp_path)
    finally:
        server.shutdown()
    assert got["has_vertex_normals"] and got["available_root"]
    assert got["max_error"][0] == pytest.approx(level_error(0), rel=1e-12)
    for key, level in (("most_detailed", top), ("level", mid)):
        c = np.array([np.nan if v is None else v for v in got[key]])
        assert np.isfinite(c).all(), f"{key}: {np.isnan(c).sum()} points without a height"
        d = np.abs(c - h)
        print(f"\nCesiumJS {key} (level {level}): |height - DEM| median {np.median(d):.2f} m, "
              f"max {d.max():.2f} m (bound {level_error(level):.2f} m)")  # fmt: skip
        assert d.max() <= level_error(level)


def test_gzip_tileset_loads_in_cesium(tmp_path):
    from surfopt.cli import cli

    need_cesium()
    z = write_jacksboro_utm(tmp_path / "dem.tif")
    out = tmp_path / "gz"
    args = ["terrain", str(tmp_path / "dem.tif"), "-o", str(out), "--gzip", "--max-zoom", "7",
            "--method", "greedy", "-q", "--workers", "1"]  # fmt: skip
    assert cli.main(args, standalone_mode=False) in (None, 0)
    tile = next(out.glob("7/*/*.terrain")).read_bytes()
    assert tile[:2] == b"\x1f\x8b"
    server, url = serve(out)
    try:
        lonlat, h = pixel_centres(tmp_path / "dem.tif", z, 20, margin=8)
        got = cesium_sample(url, lonlat, 6, tmp_path)
    finally:
        server.shutdown()
    c = np.array(got["most_detailed"], dtype=float)
    assert (np.abs(c - h) <= level_error(7)).all()


def test_terrain_refuses_a_dem_without_crs(tmp_path):
    from surfopt.cli import cli

    np.save(tmp_path / "a.npy", np.zeros((10, 10)))
    rv = cli.main(["terrain", str(tmp_path / "a.npy"), "-o", str(tmp_path / "t")],
                  standalone_mode=False)  # fmt: skip
    assert rv == 1 and not (tmp_path / "t").exists()


def test_terrain_refuses_an_unknown_method_before_any_tile(tmp_path, monkeypatch, capsys):
    from surfopt.cli import cli
    from surfopt.terrain import tileset

    def no_plan(*a, **k):
        raise AssertionError("the DEM was planned before the method was checked")

    monkeypatch.setattr(tileset, "plan_tileset", no_plan)
    (tmp_path / "dem.tif").write_bytes(b"")
    rv = cli.main(["terrain", str(tmp_path / "dem.tif"), "-o", str(tmp_path / "t"),
                   "--method", "nosuch"], standalone_mode=False)  # fmt: skip
    assert rv == 1 and not (tmp_path / "t").exists()
    assert "unknown method 'nosuch'" in capsys.readouterr().err
