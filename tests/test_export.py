"""Exporters: bytes that trimesh (and a plain parser) read back to the same mesh."""

import io

import numpy as np
import pytest
import trimesh

import surfopt
from surfopt.export import obj_bytes, ply_bytes, write_atomic
from surfopt.mesh import to_mesh, world_coordinates


@pytest.fixture
def small_result():
    rng = np.random.default_rng(0)
    z = rng.normal(size=(20, 30))
    s = surfopt.GridSurface.from_array(z, spacing=(2.0, 0.5), origin=(100.0, -3.0))
    return s, surfopt.optimize(s, 40, method="random", seed=1)


def test_world_coordinates_of_height_fields(small_result):
    s, _ = small_result
    xyz = world_coordinates(s, np.array([0, 3]), np.array([0, 4]), np.array([1.0, 2.0]))
    np.testing.assert_allclose(xyz, [[-3.0, 100.0, 1.0], [-3.0 + 4 * 0.5, 100.0 - 3 * 2.0, 2.0]])


def test_mesh_keeps_vertex_order_and_normals_point_up(small_result):
    s, r = small_result
    mesh = to_mesh(s, r)
    v = r.vertices_rc
    np.testing.assert_allclose(
        mesh.vertices, world_coordinates(s, v[:, 0], v[:, 1], s.z[v[:, 0], v[:, 1]])
    )
    assert len(mesh.faces) == len(r.triangles)
    assert (mesh.face_normals[:, 2] > 0).all()


@pytest.mark.parametrize("ascii", [False, True])
def test_ply_round_trip(small_result, ascii):
    s, r = small_result
    mesh = to_mesh(s, r)
    data = ply_bytes(mesh, ascii=ascii)
    header = data.split(b"end_header")[0]
    assert (b"format ascii" in header) == ascii and b"property float nx" in header
    back = trimesh.load(io.BytesIO(data), file_type="ply", process=False)
    np.testing.assert_allclose(back.vertices, mesh.vertices, rtol=1e-6, atol=1e-5)
    np.testing.assert_array_equal(back.faces, mesh.faces)
    # The normals come from the file, not recomputed by the loader: load_ply returns them only
    # when the file has nx/ny/nz.
    from trimesh.exchange.ply import load_ply

    stored = load_ply(io.BytesIO(data))
    np.testing.assert_allclose(stored["vertex_normals"], mesh.vertex_normals, atol=1e-6)


def test_obj_round_trip_plain_parse(small_result):
    s, r = small_result
    mesh = to_mesh(s, r)
    text = obj_bytes(mesh).decode()
    vs = np.array(
        [list(map(float, ln.split()[1:4])) for ln in text.splitlines() if ln.startswith("v ")]
    )
    vn = [ln for ln in text.splitlines() if ln.startswith("vn ")]
    fs = np.array(
        [
            [int(t.split("/")[0]) - 1 for t in ln.split()[1:4]]
            for ln in text.splitlines()
            if ln.startswith("f ")
        ]
    )
    np.testing.assert_allclose(vs, mesh.vertices, rtol=1e-7, atol=1e-6)
    np.testing.assert_array_equal(fs, mesh.faces)
    assert len(vn) == len(vs)


def test_write_atomic_leaves_no_temporary(tmp_path):
    p = write_atomic(tmp_path / "a.bin", b"hello")
    assert p.read_bytes() == b"hello" and [q.name for q in tmp_path.iterdir()] == ["a.bin"]

    with pytest.raises(TypeError):
        write_atomic(tmp_path / "b.bin", object())  # type: ignore[arg-type]
    assert [q.name for q in tmp_path.iterdir()] == ["a.bin"]


def test_export_by_extension(small_result, tmp_path):
    s, r = small_result
    mesh = to_mesh(s, r)
    surfopt.export(mesh, tmp_path / "m.ply")
    surfopt.export(mesh, tmp_path / "m.obj")
    assert len(trimesh.load(tmp_path / "m.ply", process=False).vertices) == 40
    with pytest.raises(surfopt.ParameterError, match="unsupported output type"):
        surfopt.export(mesh, tmp_path / "m.xyz")
