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
        surfopt.export(mesh, tmp_path / "m.stl")


# ----------------------------------------------------------------------------------------------
# One commit for all of a result's files (issue 10, items 1 and 4)


def test_write_outputs_is_all_or_none(tmp_path, monkeypatch):
    """A rename failing half-way puts back what was there and leaves no new file behind."""
    import os

    from surfopt.export.files import WriteError, write_outputs

    a, b, c = tmp_path / "a.ply", tmp_path / "b.json", tmp_path / "c.png"
    a.write_bytes(b"old mesh")
    real = os.replace
    calls = []

    def flaky(src, dst):
        calls.append(dst)
        if str(dst) == str(c):
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", flaky)
    with pytest.raises(WriteError, match=r"c\.png: cannot be written \(No space left"):
        write_outputs({a: b"new mesh", b: b"{}", c: b"png"})
    monkeypatch.setattr(os, "replace", real)
    assert str(c) in map(str, calls)  # the failure came after a and b were renamed
    assert a.read_bytes() == b"old mesh"
    assert not b.exists() and not c.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.ply"]  # no temporaries
    assert write_outputs({a: b"new", b: b"{}"}) == [a, b]
    assert a.read_bytes() == b"new" and b.read_bytes() == b"{}"


def test_every_name_is_checked_before_anything_is_written(tmp_path):
    import os

    from surfopt.exceptions import InputError
    from surfopt.export.files import name_max, write_outputs

    long = tmp_path / ("r" * (name_max(tmp_path) - 12) + ".json")
    with pytest.raises(InputError, match="longer than this file system allows"):
        write_outputs({tmp_path / "m.ply": b"mesh", long: b"{}"})
    with pytest.raises(InputError, match="does not exist"):
        write_outputs({tmp_path / "m.ply": b"mesh", tmp_path / "no" / "r.json": b"{}"})
    assert os.listdir(tmp_path) == []


def test_an_output_is_never_an_input(tmp_path):
    import os

    from surfopt.exceptions import ParameterError
    from surfopt.export.files import check_not_inputs, write_outputs

    face = tmp_path / "face.ply"
    face.write_bytes(b"scan")
    os.link(face, tmp_path / "hard.ply")
    os.symlink(face, tmp_path / "soft.ply")
    (tmp_path / "d").mkdir()
    same = [
        face,
        tmp_path / "d" / ".." / "face.ply",
        tmp_path / "face.PLY",  # a case-insensitive file system makes these one file
        tmp_path / "hard.ply",
        tmp_path / "soft.ply",
    ]
    for out in same:
        with pytest.raises(ParameterError, match="would overwrite the input"):
            check_not_inputs([tmp_path / "ok.json", out], [face])
        with pytest.raises(ParameterError, match="would overwrite the input"):
            write_outputs({out: b"mesh"}, inputs=[face])
    with pytest.raises(ParameterError, match="given twice"):
        check_not_inputs([tmp_path / "m.ply", tmp_path / "M.ply"], [face])
    check_not_inputs([tmp_path / "m.ply", tmp_path / "d" / "face.ply"], [face])
    assert face.read_bytes() == b"scan"
