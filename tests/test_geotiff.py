"""GeoTIFF input: world coordinates from the affine transform, no-data, CRS, origin offset."""

import io
import json

import numpy as np
import pytest
import rasterio
import tifffile

from conftest import (
    assert_exact_world_ply,
    assert_fails_cleanly,
    assert_world_mesh,
    load_data_gen,
    pixel_centre,
    run_cli,
)
from surfopt import read_surface
from surfopt.exceptions import InputError
from surfopt.export.mesh import needs_float64
from surfopt.mesh import to_mesh, world_coordinates

G = load_data_gen("geotiff_dem")


def test_geotiff_reads_transform_crs_nodata_units(utm_dem):
    path, z, valid, t = utm_dem
    s = read_surface(path)
    assert s.kind == "height" and s.transform == t
    assert s.crs.epsg == 32633 and not s.crs.geographic and s.crs.units == "metre"
    assert s.z_units == "metre"
    np.testing.assert_array_equal(s.valid, valid)
    assert not np.isnan(s.z[valid]).any() and (s.z[valid] > 0).all()
    np.testing.assert_array_equal(s.z[valid], z[valid].astype(float))


def test_cli_geotiff_to_ply_world_coordinates_to_1mm(utm_dem, tmp_path):
    """Done-when: UTM int16 GeoTIFF with no-data -> PLY whose x, y + world_offset are the pixel
    centres to 1 mm, and no vertex on a void."""
    path, z, valid, t = utm_dem
    out, rep = tmp_path / "dem.ply", tmp_path / "dem.json"
    res = run_cli("convert", path, "-o", out, "-n", 120, "--method", "greedy", "--report", rep)
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    assert_world_mesh(out, report, z, valid, t)
    assert report["crs"]["epsg"] == 32633 and "UTM zone 33N" in report["crs"]["wkt"]
    assert report["transform"] == list(t) and report["z_units"] == "metre"
    prj = (tmp_path / "dem.prj").read_text()
    assert "UTM_Zone_33N" in prj and prj.startswith("PROJCS")


def test_origin_none_writes_float64_ply_with_exact_coordinates(utm_dem, tmp_path):
    path, z, valid, t = utm_dem
    out, rep = tmp_path / "w.ply", tmp_path / "w.json"
    args = ["-n", 60, "--method", "greedy", "--origin", "none", "--report", rep]
    assert run_cli("convert", path, "-o", out, *args).exit_code == 0
    assert_exact_world_ply(out, json.loads(rep.read_text()), t)
    # A float32 format refuses rather than round UTM coordinates silently.
    bad = tmp_path / "w.stl"
    res = run_cli("convert", path, "-o", bad, *args[:-2], "--origin", "none")
    assert_fails_cleanly(res, "float32", tmp_path, bad)


def test_float32_rule():
    utm = np.array([[512345.3, 5123456.7, 300.0], [514000.1, 5125000.9, 900.0]])
    assert needs_float64(utm)
    assert not needs_float64(utm - [513000.0, 5124000.0, 0.0])


def test_rotated_transform_places_pixel_centres():
    import surfopt

    t = (10.0, 4.0, 1000.0, 3.0, -8.0, 2000.0)  # rotated and sheared
    s = surfopt.GridSurface.from_array(np.arange(20.0).reshape(4, 5), transform=t)
    r, c = np.array([0, 3, 2]), np.array([0, 4, 1])
    xyz = world_coordinates(s, r, c, s.z[r, c])
    for k in range(3):
        assert tuple(xyz[k, :2]) == pytest.approx(pixel_centre(t, r[k], c[k]))
    res = surfopt.optimize(s, 8, method="greedy")
    m = to_mesh(s, res)
    # det(a e - b d) < 0 here: the faces still face up.
    assert (m.face_normals[:, 2] > 0).all()
    t2 = (10.0, 0.0, 0.0, 0.0, 10.0, 0.0)  # south-up: rows run along +y, no mirror
    s2 = surfopt.GridSurface.from_array(np.arange(20.0).reshape(4, 5), transform=t2)
    assert (to_mesh(s2, surfopt.optimize(s2, 8, method="greedy")).face_normals[:, 2] > 0).all()


def test_plain_tiff_gdal_nodata_tag_is_honoured(tmp_path):
    """Issue 10 item 7: an int16 TIFF whose GDAL_NODATA tag says -32768 must not keep its voids
    as heights (tifffile writes the tag, no georeferencing)."""
    z = (np.arange(48, dtype=np.int16).reshape(6, 8) * 3) + 100
    z[2:4, 3:5] = -32768
    p = tmp_path / "plain.tif"
    tifffile.imwrite(p, z, extratags=[(42113, "s", 0, "-32768", True)])
    s = read_surface(p, kind="height")
    assert s.n_valid == 48 - 4 and not s.valid[2:4, 3:5].any()
    assert s.transform is None and s.crs is None  # plain: x = c*sx, y = -r*sy as before
    assert (s.z[s.valid] >= 100).all()
    xyz = world_coordinates(s, np.array([5]), np.array([7]), np.array([0.0]))
    assert tuple(xyz[0]) == (7.0, -5.0, 0.0)


def test_geographic_crs_refused_unless_allowed_or_reprojected(tmp_path):
    z = (np.arange(30 * 40).reshape(30, 40) % 97 + 10).astype(np.float32)
    t = (0.001, 0.0, 14.5, 0.0, -0.001, 46.2)  # degrees, near 15 E (UTM zone 33)
    p = tmp_path / "geo.tif"
    G.write(p, z, t, crs="EPSG:4326", nodata=None)
    with pytest.raises(InputError, match="geographic CRS") as info:
        read_surface(p)
    assert "--to-crs" in str(info.value) and "\n" not in str(info.value)
    s = read_surface(p, allow_geographic=True)
    assert s.crs.geographic and s.crs.epsg == 4326
    u = read_surface(p, to_crs="EPSG:32633")
    assert u.crs.epsg == 32633 and not u.crs.geographic
    a, b, xoff, d, e, yoff = u.transform
    assert 50 < a < 100 and b == 0 and 400_000 < xoff < 700_000 and 5e6 < yoff < 5.2e6
    # The reprojected heights are bilinear samples of the original range.
    assert z.min() - 1e-3 <= u.z[u.valid].min() and u.z[u.valid].max() <= z.max() + 1e-3
    out = tmp_path / "g.ply"
    res = run_cli("convert", p, "-o", out, "-n", 10, "--method", "greedy")
    assert_fails_cleanly(res, "geographic CRS", tmp_path, out)


def test_error_map_and_error_statistics(utm_dem, tmp_path):
    from naive import naive_errors

    path, z, valid, t = utm_dem
    out, rep, emap = tmp_path / "e.ply", tmp_path / "e.json", tmp_path / "err.tif"
    args = ["-n", 80, "--method", "greedy", "--report", rep, "--error-map", emap]
    assert run_cli("convert", path, "-o", out, *args).exit_code == 0
    report = json.loads(rep.read_text())
    with rasterio.open(emap) as ds:
        assert tuple(ds.transform)[:6] == t and ds.crs.to_epsg() == 32633
        err = ds.read(1)
    assert np.isnan(err[~valid]).all()
    vrc = np.asarray(report["vertices_rc"])
    d = naive_errors(z.astype(float), valid, vrc, np.asarray(report["triangles"]))
    assert np.isfinite(err).sum() == len(d)
    np.testing.assert_allclose(
        np.sort(np.abs(err[np.isfinite(err)])), np.sort(np.abs(d)), atol=1e-3
    )
    assert report["mean_abs_error"] == pytest.approx(np.abs(d).mean(), rel=1e-9)
    assert report["abs_error_p95"] == pytest.approx(np.percentile(np.abs(d), 95), rel=1e-9)
    assert report["abs_error_p99"] == pytest.approx(np.percentile(np.abs(d), 99), rel=1e-9)
    assert report["rmse"] == pytest.approx(np.sqrt((d * d).mean()), rel=1e-9)


def test_bad_geo_options_fail_cleanly(utm_dem, tmp_path, jacksboro_png):
    path = utm_dem[0]
    out = tmp_path / "x.ply"
    cases = [
        ([path, "--to-crs", "EPSG:999999"], "unknown CRS"),
        ([jacksboro_png, "--to-crs", "EPSG:32633"], "not georeferenced"),
        ([path, "--spacing", "2"], "georeferenced raster"),
        ([path, "--error-map", tmp_path / "e.png"], "--error-map"),
        ([path, "--origin", "middle"], "origin"),
        ([path, "--solid", "-1"], "--solid"),
    ]
    for args, message in cases:
        res = run_cli("convert", *args, "-o", out, "-n", 20, "--method", "greedy")
        assert_fails_cleanly(res, message, tmp_path, out, tmp_path / "x.prj")


def test_georeferenced_colour_is_resampled_onto_the_grid(utm_dem, tmp_path):
    """An orthophoto at half the pixel size over the same area lands on the DEM's pixels."""
    path, z, valid, t = utm_dem
    H, W = z.shape
    rgb = np.zeros((3, 2 * H, 2 * W), dtype=np.uint8)
    rgb[0] = (np.arange(2 * W) // 2 * 3)[None, :]  # red: the DEM column
    rgb[1] = (np.arange(2 * H) // 2 * 5)[:, None]  # green: the DEM row
    rgb[2] = 77
    half = (t[0] / 2, 0.0, t[2], 0.0, t[4] / 2, t[5])
    ortho = tmp_path / "ortho.tif"
    profile = dict(driver="GTiff", height=2 * H, width=2 * W, count=3, dtype="uint8")
    with rasterio.open(
        ortho, "w", crs="EPSG:32633", transform=rasterio.Affine(*half), **profile
    ) as ds:
        ds.write(rgb)
    from surfopt.io.color import read_color

    s = read_surface(path)
    col = read_color(ortho, s)
    assert col.shape == (H, W, 3)
    cc, rr = np.meshgrid(np.arange(W), np.arange(H))
    # bilinear at the DEM pixel centre = the mean of the 2x2 block, which is constant
    np.testing.assert_allclose(col[..., 0], cc * 3, atol=1)
    np.testing.assert_allclose(col[..., 1], rr * 5, atol=1)
    assert (col[..., 2] == 77).all()
    out = tmp_path / "c.ply"
    res = run_cli("convert", path, "-o", out, "-n", 40, "--method", "greedy", "--color", ortho)
    assert res.exit_code == 0, res.output
    from trimesh.exchange.ply import load_ply

    loaded = load_ply(io.BytesIO(out.read_bytes()))
    assert "vertex_colors" in loaded


def test_vrt_reads_like_its_source(utm_dem, tmp_path):
    path, z, valid, t = utm_dem
    H, W = z.shape
    gt = ", ".join(repr(v) for v in (t[2], t[0], t[1], t[5], t[3], t[4]))  # GDAL order
    vrt = tmp_path / "dem.vrt"
    vrt.write_text(
        f'<VRTDataset rasterXSize="{W}" rasterYSize="{H}"><SRS>EPSG:32633</SRS>'
        f"<GeoTransform>{gt}</GeoTransform>"
        '<VRTRasterBand dataType="Int16" band="1"><NoDataValue>-32768</NoDataValue>'
        f'<SimpleSource><SourceFilename relativeToVRT="0">{path}</SourceFilename>'
        "<SourceBand>1</SourceBand></SimpleSource></VRTRasterBand></VRTDataset>"
    )
    s = read_surface(vrt)
    assert s.transform == t and s.crs.epsg == 32633
    np.testing.assert_array_equal(s.valid, valid)
