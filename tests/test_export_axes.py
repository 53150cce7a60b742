"""Up axes, units and print scaling of the exported files (the programs' own view of them is
in ``test_export_clients.py``)."""

import io
import json

import numpy as np
import pytest
import trimesh

import surfopt
from conftest import assert_fails_cleanly, run_cli
from surfopt.exceptions import ParameterError
from surfopt.export import ExportOptions, bundle
from surfopt.export.gltf import GREY, gltf_document
from surfopt.export.orient import CAMERA_FLIP, Z_TO_Y, metres_per_unit, oriented
from surfopt.grid import CRSInfo
from surfopt.mesh import to_mesh


@pytest.fixture(scope="module")
def small():
    rng = np.random.default_rng(3)
    z = rng.normal(size=(20, 30)).cumsum(axis=1) + 50
    s = surfopt.GridSurface.from_array(z, spacing=(2.0, 0.5))
    return s, surfopt.optimize(s, 40, method="random", seed=1)


def _files(s, r, tmp_path, exts, **options):
    out = bundle(s, r, [tmp_path / f"m{e}" for e in exts], ExportOptions(**options))
    return out, {p.suffix: data for p, data in out.files.items()}


def _load(data: bytes, ext: str):
    return trimesh.load(io.BytesIO(data), file_type=ext[1:], process=False)


def test_rotations_are_proper():
    for rot in (Z_TO_Y, CAMERA_FLIP):
        assert np.linalg.det(rot) == 1 and np.allclose(rot @ rot.T, np.eye(3))


def test_up_y_turns_ply_obj_stl_and_keeps_vertex_order(small, tmp_path):
    s, r = small
    exts = (".ply", ".obj", ".stl")
    zrep, zup = _files(s, r, tmp_path, exts)
    yrep, yup = _files(s, r, tmp_path, exts, up="y")
    assert zrep.report["up"] == "z" and yrep.report["up"] == "y"
    for ext in (".ply", ".obj"):
        a, b = _load(zup[ext], ext), _load(yup[ext], ext)
        np.testing.assert_allclose(b.vertices, a.vertices @ Z_TO_Y.T, atol=1e-5)
        np.testing.assert_array_equal(b.faces, a.faces)
        assert (b.face_normals[:, 1] > 0).all()  # still up, now along +Y
    a, b = _load(zup[".stl"], ".stl"), _load(yup[".stl"], ".stl")
    np.testing.assert_allclose(b.vertices, a.vertices @ Z_TO_Y.T, atol=1e-4)
    assert (b.face_normals[:, 1] > 0).all()
    surfopt.export(to_mesh(s, r), tmp_path / "api.ply", up="y")  # the Python API's writer
    assert (tmp_path / "api.ply").read_bytes() == yup[".ply"]


def test_up_y_from_the_command_line(jacksboro_png, jacksboro, tmp_path):
    out, rep = tmp_path / "j.obj", tmp_path / "j.json"
    args = ["-n", 60, "--method", "greedy", "--up", "y", "--report", rep, "-q"]
    res = run_cli("convert", jacksboro_png, "-o", out, *args)
    assert res.exit_code == 0, res.output
    vrc = np.asarray(json.loads(rep.read_text())["vertices_rc"])
    v = np.array([ln.split()[1:] for ln in out.read_text().splitlines() if ln[:2] == "v "], float)
    # (x, z, -y) of x = col, y = -row, z = height: Blender's OBJ importer shows it lying flat
    np.testing.assert_array_equal(v, np.c_[vrc[:, 1], jacksboro[vrc[:, 0], vrc[:, 1]], vrc[:, 0]])


def test_range_images_turn_to_the_gl_camera_frame():
    z = np.full((12, 16), 2.0) + np.linspace(0, 1, 16)
    s = surfopt.GridSurface.from_array(z, kind="range")
    r = surfopt.optimize(s, 12, method="uniform")
    m = to_mesh(s, r)
    assert m.metadata["frame"] == "camera"
    y = oriented(m, "y")
    np.testing.assert_allclose(y.vertices, m.vertices @ CAMERA_FLIP.T)
    assert (y.face_normals[:, 2] > 0).all()  # towards the viewer, as towards the camera
    doc, _ = gltf_document(m)
    assert doc["accessors"][0]["max"][2] == pytest.approx(-2.0)  # in front of the viewer


def test_scans_keep_their_own_frame():
    box = trimesh.creation.box()
    box.metadata["frame"] = "scan"
    assert oriented(box, "y") is box
    doc, buf = gltf_document(box)
    pos = np.frombuffer(buf[: 12 * len(box.vertices)], dtype=np.float32).reshape(-1, 3)
    np.testing.assert_array_equal(pos, box.vertices.astype(np.float32))


def test_gltf_materials_are_not_metal(small):
    s, r = small
    doc, _ = gltf_document(to_mesh(s, r))
    (mat,) = doc["materials"]
    pbr = mat["pbrMetallicRoughness"]
    assert pbr == {"baseColorFactor": GREY, "metallicFactor": 0.0, "roughnessFactor": 1.0}
    texture = np.zeros((*s.shape, 3), dtype=np.uint8)
    doc, _ = gltf_document(to_mesh(s, r, texture=texture))
    pbr = doc["materials"][0]["pbrMetallicRoughness"]
    assert pbr["baseColorFactor"] == [1.0, 1.0, 1.0, 1.0] and pbr["metallicFactor"] == 0.0
    assert pbr["baseColorTexture"] == {"index": 0} and pbr["roughnessFactor"] == 1.0


def test_metres_per_unit_of_a_crs():
    assert metres_per_unit(CRSInfo(wkt="x", units="metre")) == 1.0
    assert metres_per_unit(CRSInfo(wkt="x", units="US survey foot")) == pytest.approx(0.3048006)
    assert metres_per_unit(CRSInfo(wkt="x", units="degree", geographic=True)) is None
    assert metres_per_unit(None) is None


def test_print_base_in_millimetres(small, tmp_path):
    s, r = small
    out, files = _files(s, r, tmp_path, (".stl", ".glb"), print_size=100.0, print_base=3.0)
    stl = _load(files[".stl"], ".stl")
    stl.merge_vertices()
    assert stl.is_watertight and stl.volume > 0
    lo, hi = stl.bounds
    np.testing.assert_allclose(lo, 0, atol=1e-4)
    assert hi[:2].max() == pytest.approx(100.0, abs=1e-4)  # 29 columns x 0.5 = 14.5 units
    assert out.report["print"]["scale"] == pytest.approx(100.0 / 38.0)  # 19 rows x 2 = 38 units
    top = stl.vertices[stl.vertices[:, 2] > 1e-6]
    assert top[:, 2].min() == pytest.approx(3.0, abs=1e-4)
    assert out.report["print"]["base_mm"] == pytest.approx(3.0)
    assert out.report["metres_per_unit"] == 0.001
    g = _load(files[".glb"], ".glb")
    extent = g.bounds[1] - g.bounds[0]
    assert extent[[0, 2]].max() == pytest.approx(0.1, abs=1e-6)  # glTF: metres, Y up


def test_a_range_print_has_its_top_up(tmp_path):
    z = 2.0 + np.sin(np.linspace(0, 3, 16))[None, :] + np.zeros((12, 1))
    s = surfopt.GridSurface.from_array(z, kind="range")
    r = surfopt.optimize(s, 20, method="uniform")
    out, files = _files(s, r, tmp_path, (".ply",), solid=0.5, print_size=50.0)
    m = _load(files[".ply"], ".ply")
    assert m.is_watertight and m.volume > 0
    n_top = len(to_mesh(s, r).faces)
    assert (m.face_normals[:n_top, 2] > 0).all()  # the side that faced the camera is on top
    assert m.bounds[0][2] == pytest.approx(0, abs=1e-5)


@pytest.mark.parametrize(
    "options, message",
    [
        (dict(print_size=180.0), "--print-size scales a print solid"),
        (dict(print_base=3.0), "--print-base needs --print-size"),
        (dict(solid=5.0, print_size=180.0, print_base=3.0), "give one"),
        (dict(solid=5.0, print_size=-1.0), "positive number of millimetres"),
        (dict(up="x"), "--up must be z or y"),
    ],
)
def test_print_options_are_checked(options, message):
    with pytest.raises(ParameterError, match=message):
        ExportOptions(**options)


def test_print_size_without_a_solid_fails_cleanly(jacksboro_png, tmp_path):
    out = tmp_path / "j.stl"
    res = run_cli("convert", jacksboro_png, "-o", out, "-n", 30, "--print-size", 180)
    assert_fails_cleanly(res, "--print-size scales a print solid", tmp_path, out)
