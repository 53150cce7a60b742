"""--solid: watertight print solids on a real DEM and a real disparity map, and by hand."""

import json

import numpy as np
import pytest
import trimesh

import surfopt
from conftest import run_cli
from surfopt.mesh import close_solid, to_mesh


def check_solid(path, report, base, up=1.0):
    """The solid at ``path`` (PLY, vertex order kept): watertight, consistently wound, positive
    volume; its first n vertices are the report's, the next n their copies on the base plane."""
    m = trimesh.load(path, process=False)
    n = report["n_vertices"]
    assert len(m.vertices) >= 2 * n
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    top, bottom = m.vertices[:n], m.vertices[n : 2 * n]
    used = np.unique(m.faces[(m.faces < n).all(axis=1)])
    lowest = (top[used, 2] * up).min() * up
    np.testing.assert_allclose(bottom[:, :2], top[:, :2])
    np.testing.assert_allclose(bottom[:, 2], lowest - up * base, rtol=1e-6)
    return m


def test_solid_on_a_dem(jacksboro_png, tmp_path):
    out, rep = tmp_path / "j.ply", tmp_path / "j.json"
    args = ["-n", 400, "--method", "greedy", "--report", rep, "--solid", 25]
    res = run_cli("convert", jacksboro_png, "-o", out, *args)
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    m = check_solid(out, report, 25.0)
    v = np.asarray(report["vertices_rc"])
    np.testing.assert_array_equal(m.vertices[: len(v), 0], v[:, 1])  # x = col, exactly
    np.testing.assert_array_equal(m.vertices[: len(v), 1], -v[:, 0])
    # The same solid as STL: merged on load, still watertight.
    stl = tmp_path / "j.stl"
    assert run_cli("convert", jacksboro_png, "-o", stl, *args[:-4], "--solid", 25).exit_code == 0
    s = trimesh.load(stl)
    assert s.is_watertight and s.is_winding_consistent
    assert s.volume == pytest.approx(m.volume, rel=1e-5)


@pytest.fixture(scope="module")
def motorcycle_pfm(tmp_path_factory):
    from pathlib import Path

    import skimage

    from surfopt.io.pfm import pfm_bytes

    with np.load(Path(skimage.__file__).parent / "data" / "motorcycle_disp.npz") as d:
        disp = d["arr_0"].copy()
    path = tmp_path_factory.mktemp("moto") / "motorcycle.pfm"
    path.write_bytes(pfm_bytes(disp))
    return path, disp


def test_solid_on_the_motorcycle_disparity_map(motorcycle_pfm, tmp_path):
    """A range image with unknown pixels and depth jumps: the walls follow the outline of the
    kept faces, and the top faces are exactly those of the plain export."""
    path, disp = motorcycle_pfm
    out, rep, plain = tmp_path / "m.ply", tmp_path / "m.json", tmp_path / "p.ply"
    args = ["-n", 1500, "--method", "greedy"]
    res = run_cli("convert", path, "-o", out, *args, "--report", rep, "--solid", 5)
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    assert report["kind"] == "range"
    m = check_solid(out, report, 5.0, up=-1.0)
    assert run_cli("convert", path, "-o", plain, *args).exit_code == 0
    p = trimesh.load(plain, process=False)
    n = report["n_vertices"]
    np.testing.assert_array_equal(m.vertices[:n], p.vertices)
    top = m.faces[(m.faces < n).all(axis=1)]
    assert {tuple(f) for f in top.tolist()} <= {tuple(f) for f in p.faces.tolist()}
    assert len(top) == len(p.faces)  # every face of the plain export is on top
    # The plain export has holes (unknown disparities, depth jumps), so the solid has walls
    # inside its outline too: more wall faces than a simple rectangle's.
    walls = len(m.faces) - 2 * len(top)
    assert walls > 4 * (disp.shape[0] + disp.shape[1]) / 50


def test_close_solid_by_hand_square_with_a_pinch():
    """Triangles touching at one vertex (a bowtie): each fan gets its own base vertex there."""
    v = np.array([[0, 0, 1], [1, 0, 1], [1, 1, 1], [2, 1, 1], [2, 2, 1], [1, 2, 2.0]])
    faces = np.array([[0, 1, 2], [2, 3, 4], [2, 4, 5]])  # fan {0} and fan {1, 2} meet at 2
    verts, f, source = close_solid(v, faces, 0.5)
    m = trimesh.Trimesh(verts, f, process=False)
    assert m.is_watertight and m.is_winding_consistent
    # base plane at 1 - 0.5; three prisms of area 1/2 under mean heights 0.5, 0.5, 2.5/3
    assert m.volume == pytest.approx(0.5 * (0.5 + 0.5 + 2.5 / 3))
    assert len(verts) == 13 and np.allclose(verts[6:, 2], 0.5)
    np.testing.assert_array_equal(f[:3], faces)  # the top keeps every face
    assert source[12] == 2 and np.allclose(verts[12], [1, 1, 0.5])
    # a single triangle: top + bottom + three walls of two triangles = 8 faces, a prism
    verts, f, _ = close_solid(v[:3], faces[:1], 2.0)
    m = trimesh.Trimesh(verts, f, process=False)
    assert len(f) == 8 and m.is_watertight and m.volume == pytest.approx(0.5 * 2.0)


def test_solid_refuses_scans_and_bad_bases():
    s = surfopt.GridSurface.from_array(np.random.default_rng(0).normal(size=(8, 9)))
    r = surfopt.optimize(s, 10, method="greedy")
    with pytest.raises(surfopt.ParameterError, match="positive"):
        to_mesh(s, r, solid=0.0)
    assert to_mesh(s, r, solid=1.0).is_watertight
