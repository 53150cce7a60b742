"""Cylindrical scans: unwrapping meshes and point clouds, the seam, face000, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import assert_fails_cleanly
from conftest import run_cli as run
from surfopt.exceptions import InputError, ParameterError
from surfopt.io import guess_kind, read_surface
from surfopt.io.cylinder import _bin_median, angular_span, parse_axis, parse_grid
from surfopt.mesh import to_mesh, world_coordinates
from surfopt.optimize import optimize

ROOT = Path(__file__).resolve().parents[1]


def distances(mesh: trimesh.Trimesh, points) -> np.ndarray:
    """Unsigned distance from points to a mesh's surface (Open3D, independent of surfopt)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.asarray(mesh.vertices, np.float32)),
        o3d.core.Tensor(np.asarray(mesh.faces, np.uint32)),
    )
    q = o3d.core.Tensor(np.asarray(points, np.float32))
    return scene.compute_distance(q, nthreads=2).numpy().astype(float)


@pytest.fixture(scope="session")
def face000():
    import pymeshlab

    path = Path(pymeshlab.__file__).parent / "tests" / "sample_meshes" / "rangemaps" / "face000.ply"
    assert path.is_file()
    return path


# ----------------------------------------------------------------------------------------------
# Pieces


def test_parse_axis_and_grid():
    assert parse_axis(None)[1].tolist() == [0, 1, 0]
    assert parse_axis("-x")[1].tolist() == [-1, 0, 0]
    assert parse_axis("pca")[0] == "pca"
    k, d, p = parse_axis("0,0,2,1,2,3")
    assert d.tolist() == [0, 0, 1] and p.tolist() == [1, 2, 3]
    for bad in ("0,0,0", "1,2", "up", "1,2,3,4"):
        with pytest.raises(ParameterError, match="axis"):
            parse_axis(bad)
    assert parse_grid("256x128") == (256, 128) and parse_grid("64") == (64, 64)
    assert parse_grid(None) is None
    for bad in ("0x5", "axb", "1x2x3", "5000x5"):
        with pytest.raises(ParameterError, match="grid"):
            parse_grid(bad)


def test_angular_span_hand_cases():
    B = 36
    full = np.ones(B, bool)
    assert angular_span(full) == (-np.pi, 2 * np.pi, True)
    c = np.zeros(B, bool)
    c[10:20] = True  # covered bins 10..19: angles -π + [10, 20) * 10°
    start, span, ft = angular_span(c)
    w = 2 * np.pi / B
    assert not ft
    assert start == pytest.approx(-np.pi + 9 * w) and span == pytest.approx(12 * w)  # 1-bin margins
    c = np.zeros(B, bool)
    c[:3] = c[-4:] = True  # wraps through ±π
    start, span, _ = angular_span(c)
    assert np.mod(start + np.pi, 2 * np.pi) == pytest.approx(31 * w)
    assert span == pytest.approx(9 * w)


def test_bin_median_matches_naive():
    rng = np.random.default_rng(3)
    theta = rng.uniform(-1.0, 1.0, 500)
    zeta = rng.uniform(0.0, 2.0, 500)
    rho = rng.uniform(1.0, 2.0, 500)
    shape = (7, 9)
    got = _bin_median(theta, zeta, rho, -1.0, 2.0, 2.0, 2.0, shape)
    cells: dict = {}
    for t, z, r in zip(theta, zeta, rho, strict=True):
        c = int(np.floor((t + 1.0) / 2.0 * 9))
        row = min(int(np.floor((2.0 - z) / 2.0 * 7)), 6)
        cells.setdefault((row, c), []).append(r)
    want = np.full(shape, np.nan)
    for (row, c), vals in cells.items():
        want[row, c] = np.median(vals)
    assert np.allclose(got, want, equal_nan=True)


# ----------------------------------------------------------------------------------------------
# The closed 360° head


def test_head_unwraps_full_turn_onto_the_mesh(head):
    mesh, path = head
    assert mesh.is_watertight
    assert guess_kind(path) == "cylinder"
    s = read_surface(path, grid="40x80")
    f = s.cylinder
    assert s.kind == "cylinder" and s.shape == (40, 80) and f.full_turn and s.periodic
    assert s.valid.all()
    assert f.dtheta * 80 == pytest.approx(2 * np.pi)
    # Every grid point maps back onto the scan, at its own angle and height about the axis.
    rr, cc = np.nonzero(s.valid)
    p = world_coordinates(s, rr, cc, s.z[rr, cc])
    assert distances(mesh, p).max() < 1e-3  # mm, float32 ray casting
    q = (p - np.asarray(f.center)) @ np.asarray(f.rotation)
    theta = np.arctan2(q[:, 0], q[:, 2])
    dt = np.angle(np.exp(1j * (theta - (f.theta0 + cc * f.dtheta))))
    assert np.abs(dt).max() < 1e-6
    assert np.allclose(q[:, 1], f.zeta0 + rr * f.dzeta)


@pytest.mark.parametrize("method", ["uniform", "greedy"])
def test_head_round_trip_is_closed(head, tmp_path, method):
    mesh, path = head
    out, rep = tmp_path / "h.ply", tmp_path / "h.json"
    res = run("convert", path, "-o", out, "-n", 300, "--grid", "40x80", "--method", method,
              "--report", rep, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    v = np.asarray(report["vertices_rc"])
    m = trimesh.load(out, process=False)
    assert len(m.vertices) == 300 == report["n_vertices"]  # the caps add faces, no vertex
    assert report["caps"] is True
    assert distances(mesh, m.vertices).max() < 1e-3
    # Closed: every edge in two faces, wound consistently, a sphere's Euler number.
    assert m.is_watertight and m.is_winding_consistent and m.euler_number == 2
    assert m.volume > 0  # faces point outwards
    # The tube's faces (those of the report) point away from the axis.
    tube = np.asarray(report["triangles"])
    assert len(m.faces) > len(tube)
    c = m.triangles_center[: len(tube)]
    axis_pt = np.asarray(read_surface(path, grid="40x80").cylinder.center)
    radial = (c - axis_pt) * [1, 0, 1]
    assert (np.einsum("ij,ij->i", m.face_normals[: len(tube)], radial) > 0).mean() > 0.97
    assert np.isin(v[:, 1], [0, 79]).sum() >= 4
    samples, _ = trimesh.sample.sample_surface(mesh, 2000, seed=0)
    assert np.median(distances(m, samples)) < 2.0  # mm, head ~160 mm wide
    sd = report["surface_distance"]
    assert 0 < sd["mean"] <= sd["rms"] <= sd["max"] < 20


def test_head_point_cloud_bins_like_the_mesh(head, tmp_path):
    mesh, path = head
    pts, _ = trimesh.sample.sample_surface(mesh, 60000, seed=1)
    xyz = tmp_path / "head.xyz"
    np.savetxt(xyz, pts, fmt="%.5f")
    grid = "30x60"
    cloud = read_surface(xyz, grid=grid)
    ray = read_surface(path, grid=grid)
    assert cloud.periodic and cloud.n_valid > 0.97 * cloud.n_points
    both = cloud.valid & ray.valid
    assert np.median(np.abs(cloud.z[both] - ray.z[both])) < 1.0  # mm; cells are ~8 mm
    # Default grid from the density: about POINTS_PER_CELL points per cell.
    auto = read_surface(xyz)
    assert 60000 / 8 < auto.n_points < 60000 / 2
    r = optimize(cloud, 200, method="uniform")
    m = to_mesh(cloud, r)
    assert distances(mesh, m.vertices).max() < 2.0


def test_pca_axis_finds_a_tilted_head(head, tmp_path):
    mesh, _ = head
    tilt = trimesh.transformations.rotation_matrix(0.4, [1, 0, 0])
    tilted = mesh.copy()
    tilted.apply_transform(tilt)
    path = tmp_path / "tilted.ply"
    tilted.export(path)
    s = read_surface(path, axis="pca", grid="20x40")
    axis = np.asarray(s.cylinder.rotation)[:, 1]
    assert abs(axis @ tilt[:3, 1]) > 0.99
    given = read_surface(path, axis=",".join(map(str, tilt[:3, 1])), grid="20x40")
    assert np.allclose(np.asarray(given.cylinder.rotation)[:, 1], tilt[:3, 1])


# ----------------------------------------------------------------------------------------------
# The real face scan


def test_face000_converts_onto_the_scan(face000, tmp_path):
    out, rep = tmp_path / "face.ply", tmp_path / "face.json"
    res = run("convert", face000, "--kind", "cylinder", "-o", out, "-n", 800,
              "--method", "uniform", "--report", rep, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    scan = trimesh.load(face000, process=False)
    size = float(np.linalg.norm(scan.bounds[1] - scan.bounds[0]))
    m = trimesh.load(out, process=False)
    report = json.loads(rep.read_text())
    assert len(m.vertices) == 800 == report["n_vertices"]
    assert np.median(distances(scan, m.vertices)) < 0.01 * size
    assert np.median(distances(scan, m.triangles_center)) < 0.01 * size
    assert report["kind"] == "cylinder" and report["uncovered_points"] == 0
    # A front scan, not a full turn; its grid is mostly face.
    s = read_surface(face000, kind="cylinder")
    assert not s.periodic and s.n_valid > 0.3 * s.n_points


# ----------------------------------------------------------------------------------------------
# Bad input: one line, no output


def test_bad_scans_one_line(tmp_path, head):
    _, head_path = head
    empty = tmp_path / "empty.ply"
    empty.write_text(
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n"
    )
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"\x00\x01garbage")
    nopts = tmp_path / "none.xyz"
    nopts.write_text("# no points\n")
    sparse = tmp_path / "sparse.xyz"
    rng = np.random.default_rng(0)
    d = rng.normal(size=(500, 3))
    np.savetxt(sparse, 80 * d / np.linalg.norm(d, axis=1, keepdims=True))
    out = tmp_path / "out.ply"
    cases = [
        ([empty], "no points or faces"),
        ([junk], "cannot be read"),
        ([nopts], "no points or faces"),
        ([sparse, "--grid", "256x256"], "too sparse"),
        ([head_path, "--axis", "0,1,0,500,0,0"], "misses the scan"),
        ([head_path, "--axis", "0,0,0"], "zero vector"),
        ([head_path, "--grid", "1x5"], "grid must be"),
    ]
    for args, message in cases:
        res = run("convert", *args, "-o", out, "-n", 50, "--method", "uniform")
        assert_fails_cleanly(res, message, tmp_path, out)


def test_sparse_cloud_works_on_a_coarse_grid(tmp_path):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(3000, 3))
    path = tmp_path / "ball.xyz"
    np.savetxt(path, 80 * d / np.linalg.norm(d, axis=1, keepdims=True))
    with pytest.raises(InputError, match="too sparse"):
        read_surface(path, grid="128x128")
    s = read_surface(path)  # the default grid fits the density
    assert s.periodic and s.n_valid > 0.8 * s.n_points
