"""Colour: images aligned with the grid, and a scan's vertex colours carried through the unwrap."""

import json

import numpy as np
import pytest
import trimesh

from conftest import load_data_gen, run_cli
from surfopt.io import read_surface
from surfopt.io.color import bin_mean_colors, hit_colors, read_color
from surfopt.mesh import world_coordinates


def height_colour(y, lo, hi):
    """The test scans' colour: red rises linearly with height, green and blue are fixed."""
    red = np.rint(200 * (np.asarray(y) - lo) / (hi - lo))
    return np.c_[red, np.full_like(red, 50), np.full_like(red, 120)].astype(np.uint8)


@pytest.fixture(scope="module")
def coloured_head(tmp_path_factory):
    mesh = load_data_gen("head_mesh").head_mesh(np.random.default_rng(0), n_lat=48, n_lon=96)
    y = mesh.vertices[:, 1]
    mesh.visual = trimesh.visual.ColorVisuals(
        mesh, vertex_colors=height_colour(y, y.min(), y.max())
    )
    path = tmp_path_factory.mktemp("chead") / "head.ply"
    mesh.export(path)
    return mesh, path, (y.min(), y.max())


def test_scan_colours_reach_the_grid(coloured_head):
    """Each grid cell gets the colour of the scan where its ray hits: a linear function of
    height is interpolated exactly (to rounding) by the barycentric blend."""
    mesh, path, (lo, hi) = coloured_head
    s = read_surface(path, grid="30x60")
    assert s.color is not None and s.color.shape == (30, 60, 3)
    rr, cc = np.nonzero(s.valid)
    p = world_coordinates(s, rr, cc, s.z[rr, cc])
    want = height_colour(p[:, 1], lo, hi)
    got = s.color[rr, cc]
    assert np.abs(got.astype(int) - want.astype(int)).max() <= 2
    plain = tmp = path.with_name("plain.ply")
    trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(tmp)
    assert read_surface(plain, grid="30x60").color is None


def test_coloured_scan_exports_a_texture(coloured_head, tmp_path):
    mesh, path, (lo, hi) = coloured_head
    out, rep = tmp_path / "h.glb", tmp_path / "h.json"
    res = run_cli(
        "convert",
        path,
        "-o",
        out,
        "-n",
        200,
        "--method",
        "greedy",
        "--grid",
        "30x60",
        "--report",
        rep,
    )
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    assert report["color"] == "the scan's vertex colours"
    (g,) = trimesh.load(out, process=False).geometry.values()
    v = np.asarray(report["vertices_rc"])
    uv = g.visual.uv
    np.testing.assert_array_equal(np.floor(uv[:, 0] * 60), v[:, 1])
    np.testing.assert_array_equal(np.floor((1 - uv[:, 1]) * 30), v[:, 0])
    tex = np.asarray(g.visual.material.baseColorTexture.convert("RGB"))
    # the texture's colour under each vertex is the scan's colour at that vertex's height
    want = height_colour(g.vertices[:, 1], lo, hi).astype(int)
    assert np.abs(tex[v[:, 0], v[:, 1]].astype(int) - want).max() <= 2


def test_hit_colors_and_bin_means_by_hand():
    faces = np.array([[0, 1, 2]])
    colors = np.array([[0, 0, 0], [90, 0, 30], [0, 60, 30]], dtype=np.uint8)
    ids = np.zeros((1, 2), dtype=np.int64)
    uvs = np.array([[[1 / 3, 1 / 3], [0.5, 0.0]]])
    out = hit_colors(faces, colors, ids, uvs, np.array([[True, False]]))
    np.testing.assert_array_equal(out, [[[30, 20, 20], [0, 0, 0]]])
    rows, cols = np.array([0, 0, 1, 5]), np.array([1, 1, 0, 9])
    inside = np.array([True, True, True, False])
    c = np.array([[10, 20, 30], [30, 40, 50], [1, 2, 3], [255, 255, 255]], dtype=np.uint8)
    m = bin_mean_colors(rows, cols, inside, c, (2, 2))
    np.testing.assert_array_equal(m[0, 1], [20, 30, 40])
    np.testing.assert_array_equal(m[1, 0], [1, 2, 3])
    assert (m[0, 0] == 0).all() and (m[1, 1] == 0).all()


def test_read_color_grey_and_16_bit(tmp_path):
    import imageio.v3 as iio

    import surfopt

    s = surfopt.GridSurface.from_array(np.zeros((4, 5)))
    iio.imwrite(tmp_path / "g.png", (np.arange(20).reshape(4, 5) * 10).astype(np.uint8))
    g = read_color(tmp_path / "g.png", s)
    assert g.shape == (4, 5, 3) and (g[..., 0] == g[..., 2]).all() and g[3, 4, 1] == 190
    import tifffile

    tifffile.imwrite(tmp_path / "w.tif", np.full((4, 5, 3), 65535, dtype=np.uint16))
    assert (read_color(tmp_path / "w.tif", s) == 255).all()
