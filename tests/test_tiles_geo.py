"""Georeferenced tiled output (issues 13/15): a GeoTIFF forced through ``--tiles on`` gives what
the untiled path gives: world coordinates at pixel centres, the ``--origin`` offset, the CRS and
transform in the report and a ``.prj`` beside every mesh, per-tile meshes included."""

from __future__ import annotations

import json

import numpy as np
import trimesh

from conftest import (
    assert_exact_world_ply,
    assert_fails_cleanly,
    assert_world_mesh,
    load_data_gen,
    pixel_centre,
    run_cli,
)

G = load_data_gen("geotiff_dem")
TILED = ("--tiles", "on", "--tile-size", 16, "--workers", 1, "--method", "greedy")


def convert(path, folder, *args):
    out, rep = folder / "dem.ply", folder / "dem.json"
    res = run_cli("convert", path, "-o", out, "-n", 150, "--report", rep, *args)
    assert res.exit_code == 0, res.output
    return out, json.loads(rep.read_text())


def test_tiled_geotiff_writes_world_coordinates_offset_crs_and_prj(utm_dem, tmp_path):
    path, z, valid, t = utm_dem
    tiles = tmp_path / "tiles"
    out, rep = convert(path, tmp_path, *TILED, "--tiles-out", tiles)
    assert rep["tiles"]["count"] == 12  # 3 x 4 tiles: the tiled path did run
    assert_world_mesh(out, rep, z, valid, t)
    vrc = np.asarray(rep["vertices_rc"])
    offset = np.asarray(rep["world_offset"])
    # the same georeferencing fields and .prj as the untiled path
    flat = tmp_path / "flat"
    flat.mkdir()
    _, untiled = convert(path, flat, "--tiles", "off", "--method", "greedy")
    for key in ("crs", "transform", "z_units"):
        assert rep[key] == untiled[key], key
    assert rep["crs"]["epsg"] == 32633 and rep["transform"] == list(t)
    prj = (tmp_path / "dem.prj").read_bytes()
    assert prj == (flat / "dem.prj").read_bytes() and prj.startswith(b"PROJCS")
    # every tile: its mesh in the same exported frame, a .prj, the offset in its report
    world = {}
    for mp in sorted(tiles.glob("tile_*.ply")):
        assert mp.with_suffix(".prj").read_bytes() == prj
        tr = json.loads(mp.with_suffix(".json").read_text())
        assert tr["world_offset"] == rep["world_offset"] and tr["crs"] == rep["crs"]
        tm = trimesh.load(mp, process=False)
        trc = np.asarray(tr["vertices_rc"])
        tx, ty = pixel_centre(t, trc[:, 0], trc[:, 1])
        np.testing.assert_allclose(tm.vertices[:, 0] + offset[0], tx, rtol=0, atol=1e-3)
        np.testing.assert_allclose(tm.vertices[:, 1] + offset[1], ty, rtol=0, atol=1e-3)
        world.update({tuple(rc): v for rc, v in zip(trc.tolist(), tm.vertices, strict=True)})
    assert len(world) == len(vrc)  # the tiles' union is the mesh


def test_tiled_origin_none_gives_exact_world_coordinates(utm_dem, tmp_path):
    path, _, _, t = utm_dem
    out, rep = convert(path, tmp_path, *TILED, "--origin", "none")
    assert_exact_world_ply(out, rep, t)
    bad = tmp_path / "w.stl"  # float32 would round UTM metres: refused, as untiled
    res = run_cli("convert", path, "-o", bad, "-n", 150, *TILED, "--origin", "none")
    assert_fails_cleanly(res, "float32", tmp_path, bad)


def test_tiled_plain_npy_keeps_its_pixel_frame(tmp_path):
    np.save(tmp_path / "a.npy", G.dem()[0].astype(np.float64))
    _, rep = convert(tmp_path / "a.npy", tmp_path, *TILED)
    assert rep["world_offset"] == [0.0, 0.0, 0.0]
    assert "crs" not in rep and "transform" not in rep
    assert not (tmp_path / "dem.prj").exists()


def test_tiled_geographic_and_reprojection_fail_cleanly(tmp_path):
    z = (np.arange(30 * 40).reshape(30, 40) % 97 + 10).astype(np.float32)
    p = tmp_path / "geo.tif"
    G.write(p, z, (0.001, 0.0, 14.5, 0.0, -0.001, 46.2), crs="EPSG:4326", nodata=None)
    out = tmp_path / "g.ply"
    res = run_cli("convert", p, "-o", out, "-n", 40, *TILED)
    assert_fails_cleanly(res, "geographic CRS", tmp_path, out)
    res = run_cli("convert", p, "-o", out, "-n", 40, *TILED, "--to-crs", "EPSG:32633")
    assert_fails_cleanly(res, "--to-crs", tmp_path, out)
    res = run_cli("convert", p, "-o", out, "-n", 40, *TILED, "--allow-geographic")
    assert res.exit_code == 0, res.output
    assert (tmp_path / "g.prj").exists()
    terrain = tmp_path / "g.terrain"
    res = run_cli("convert", p, "-o", terrain, "-n", 40, *TILED, "--allow-geographic")
    assert_fails_cleanly(res, ".terrain", tmp_path, terrain)
