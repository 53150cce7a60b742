"""Exporters: bytes that trimesh (and a plain parser) read back to the same mesh."""

import io
import json

import numpy as np
import pytest
import trimesh

import surfopt
from conftest import assert_fails_cleanly, load_data_gen, run_cli
from surfopt.export import obj_bytes, ply_bytes, write_atomic
from surfopt.export.orient import Z_TO_Y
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


# --- every format by extension, through the CLI, against the report's vertices -----------------

G = load_data_gen("geotiff_dem")


@pytest.fixture(scope="module")
def utm_run(tmp_path_factory):
    """One UTM GeoTIFF converted to every format with the same seed: (folder, report, valid)."""
    folder = tmp_path_factory.mktemp("formats")
    z, valid, t = G.dem()
    G.write(folder / "dem.tif", z, t)
    outs = [folder / f"m{ext}" for ext in (".ply", ".obj", ".stl", ".glb", ".gltf", ".terrain")]
    res = run_cli(
        "convert",
        folder / "dem.tif",
        *sum((["-o", p] for p in outs[:1]), []),
        "-n",
        150,
        "--method",
        "greedy",
        "--report",
        folder / "r.json",
    )
    assert res.exit_code == 0, res.output
    for p in outs[1:]:
        res = run_cli(
            "convert",
            folder / "dem.tif",
            "-o",
            p,
            "-n",
            150,
            "--method",
            "greedy",
            "--report",
            folder / f"{p.suffix[1:]}.json",
        )
        assert res.exit_code == 0, res.output
    report = json.loads((folder / "r.json").read_text())
    return folder, report, z, t


def _expected(report, z, t):
    """Report vertices in the exported frame, by the hand formula (pixel centre - offset)."""
    v = np.asarray(report["vertices_rc"])
    a, b, xoff, d, e, yoff = t
    x = a * (v[:, 1] + 0.5) + b * (v[:, 0] + 0.5) + xoff
    y = d * (v[:, 1] + 0.5) + e * (v[:, 0] + 0.5) + yoff
    return np.c_[x, y, z[v[:, 0], v[:, 1]]], np.asarray(report["world_offset"])


def test_every_format_has_the_same_run(utm_run):
    folder, report, z, t = utm_run
    for ext in ("obj", "stl", "glb", "gltf", "terrain"):
        other = json.loads((folder / f"{ext}.json").read_text())
        assert other["vertices_rc"] == report["vertices_rc"], ext
        assert other["faces_exported"] == report["faces_exported"], ext


def test_ply_obj_glb_gltf_round_trip_exact_vertices(utm_run):
    folder, report, z, t = utm_run
    world, offset = _expected(report, z, t)
    want = world - offset
    ply = trimesh.load(folder / "m.ply", process=False)
    np.testing.assert_allclose(ply.vertices, want, rtol=0, atol=1e-3)
    assert len(ply.faces) == report["faces_exported"]
    text = (folder / "m.obj").read_text()
    vs = np.array([ln.split()[1:4] for ln in text.splitlines() if ln.startswith("v ")], float)
    np.testing.assert_allclose(vs, want, rtol=0, atol=1e-6)
    fs = [ln.split()[1:4] for ln in text.splitlines() if ln.startswith("f ")]
    np.testing.assert_array_equal(
        np.array([[int(t.split("/")[0]) - 1 for t in f] for f in fs]), ply.faces
    )
    for ext in ("glb", "gltf"):
        scene = trimesh.load(folder / f"m.{ext}", process=False)
        (g,) = scene.geometry.values()
        # glTF is +Y up: (x, z, -y) of the Z-up export, in metres (the CRS's unit)
        np.testing.assert_allclose(g.vertices, want @ Z_TO_Y.T, rtol=0, atol=1e-3)
        np.testing.assert_array_equal(g.faces, ply.faces)
        assert (g.face_normals[:, 1] > 0).all()


def test_stl_round_trip_binary(utm_run):
    folder, report, z, t = utm_run
    world, offset = _expected(report, z, t)
    ply = trimesh.load(folder / "m.ply", process=False)
    data = (folder / "m.stl").read_bytes()
    assert len(data) == 84 + 50 * len(ply.faces)  # binary STL: header, count, 50 B per facet
    stl = trimesh.load(folder / "m.stl", process=False)
    corners = stl.vertices.reshape(-1, 3, 3)
    np.testing.assert_allclose(corners, (world - offset)[ply.faces], rtol=0, atol=1e-3)


def test_terrain_decodes_to_the_report_vertices(utm_run):
    import pyproj

    from naive import decode_quantized_mesh
    from surfopt.export.mesh import terrain_order

    folder, report, z, t = utm_run
    world, _ = _expected(report, z, t)  # no offset in .terrain: it is on the globe
    tile = decode_quantized_mesh((folder / "m.terrain").read_bytes())
    lon, lat = pyproj.Transformer.from_crs("EPSG:32633", "EPSG:4326", always_xy=True).transform(
        world[:, 0], world[:, 1]
    )
    ply = trimesh.load(folder / "m.ply", process=False)
    order = terrain_order(ply.faces, len(world))
    ll = np.c_[lon, lat, world[:, 2]][order].astype(np.float32).astype(float)
    lo, hi = ll.min(axis=0), ll.max(axis=0)
    tt = json.loads((folder / "terrain.json").read_text())["terrain_tile"]
    w, s, e, n = tt["rectangle"]  # u, v span the true tile's rectangle
    lo[:2], hi[:2] = (w, s), (e, n)
    assert len(tile["uvh"]) == len(world) and tile["uvh"].min() >= 0 and tile["uvh"].max() <= 32767
    back = lo + tile["uvh"] / 32767 * (hi - lo)
    # the encoder truncates to 15 bits: within one quantization step of each coordinate
    assert (np.abs(back - ll) <= (hi - lo) / 32767 + 1e-9).all()
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    np.testing.assert_array_equal(tile["faces"], rank[ply.faces])
    assert tile["header"]["minimumHeight"] == pytest.approx(world[:, 2].min())
    assert len(tile["extensions"][1]) == 2 * len(world)  # oct-encoded normals, 2 bytes each
    on_edge = ((tile["uvh"][:, :2] == 0) | (tile["uvh"][:, :2] == 32767)).any(axis=1).sum()
    assert (sum(len(e) for e in tile["edges"].values()) > 0) == (on_edge > 0)  # a true tile


def test_terrain_needs_a_crs(tmp_path, jacksboro_png):
    out = tmp_path / "j.terrain"
    res = run_cli("convert", jacksboro_png, "-o", out, "-n", 30, "--method", "greedy")
    assert_fails_cleanly(res, "georeferenced", tmp_path, out)


# --- colour and texture -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def rgbd(tmp_path_factory):
    """A depth + colour pair: 16-bit depth (mm, 0 = no data) and an RGB frame of its size."""
    import imageio.v3 as iio

    folder = tmp_path_factory.mktemp("rgbd")
    H, W = 40, 56
    rr, cc = np.mgrid[0:H, 0:W]
    depth = (1500 + 8 * rr + 3 * cc + 200 * np.sin(cc / 7.0)).astype(np.uint16)
    depth[:4, :6] = 0
    rgb = np.dstack([cc * 4, rr * 6, (rr * cc) % 256]).astype(np.uint8)
    iio.imwrite(folder / "depth.png", depth)
    iio.imwrite(folder / "color.png", rgb)
    return folder, depth, rgb


def _run_rgbd(folder, out, *extra):
    args = ["--kind", "range", "--depth-scale", 0.001, "--fx", 50, "--fy", 50, "--cx", 28]
    args += ["--cy", 20, "-n", 80, "--method", "greedy", "--color", folder / "color.png"]
    rep = out.with_suffix(".json")
    res = run_cli("convert", folder / "depth.png", "-o", out, *args, "--report", rep, *extra)
    assert res.exit_code == 0, res.output
    return np.asarray(json.loads(rep.read_text())["vertices_rc"])


def test_textured_glb_maps_each_vertex_to_its_pixel(rgbd):
    folder, depth, rgb = rgbd
    vrc = _run_rgbd(folder, folder / "t.glb")
    scene = trimesh.load(folder / "t.glb", process=False)
    (g,) = scene.geometry.values()
    assert len(g.vertices) == len(vrc)
    H, W = depth.shape
    uv = g.visual.uv
    np.testing.assert_array_equal(np.floor(uv[:, 0] * W), vrc[:, 1])
    np.testing.assert_array_equal(np.floor((1 - uv[:, 1]) * H), vrc[:, 0])
    tex = np.asarray(g.visual.material.baseColorTexture.convert("RGB"))
    np.testing.assert_array_equal(tex, rgb)


def test_textured_obj_has_mtl_and_image_and_ply_vertex_colours(rgbd):
    import imageio.v3 as iio
    from trimesh.exchange.ply import load_ply

    folder, depth, rgb = rgbd
    vrc = _run_rgbd(folder, folder / "t.obj")
    mtl = (folder / "t.mtl").read_text()
    assert "map_Kd t.png" in mtl and "mtllib t.mtl" in (folder / "t.obj").read_text()
    np.testing.assert_array_equal(iio.imread(folder / "t.png")[..., :3], rgb)
    obj = trimesh.load(folder / "t.obj", process=False, maintain_order=True)
    assert obj.visual.kind == "texture" and len(obj.visual.uv) == len(vrc)
    vrc = _run_rgbd(folder, folder / "t.ply")
    loaded = load_ply(io.BytesIO((folder / "t.ply").read_bytes()))
    np.testing.assert_array_equal(loaded["vertex_colors"][:, :3], rgb[vrc[:, 0], vrc[:, 1]])


def test_python_export_of_a_textured_obj_writes_mtl_and_image_all_or_none(rgbd, tmp_path):
    """``surfopt.export`` used to write only the OBJ: its mtllib named a missing file."""
    import imageio.v3 as iio

    from surfopt.io.color import read_color

    folder, depth, rgb = rgbd
    s = surfopt.read_surface(
        folder / "depth.png", kind="range", depth_scale=0.001, fx=50, fy=50, cx=28, cy=20
    )
    r = surfopt.optimize(s, 60, method="greedy")
    mesh = to_mesh(s, r, texture=read_color(folder / "color.png", s))
    assert surfopt.export(mesh, tmp_path / "t.obj") == tmp_path / "t.obj"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.mtl", "t.obj", "t.png"]
    assert "mtllib t.mtl" in (tmp_path / "t.obj").read_text()
    assert "map_Kd t.png" in (tmp_path / "t.mtl").read_text()
    np.testing.assert_array_equal(iio.imread(tmp_path / "t.png")[..., :3], rgb)
    back = trimesh.load(tmp_path / "t.obj", process=False, maintain_order=True)
    assert back.visual.kind == "texture" and len(back.visual.uv) == len(r.vertices_rc)
    # all or none: the texture's name is taken by a folder, so not even the OBJ is written
    other = tmp_path / "other"
    other.mkdir()
    (other / "u.png").mkdir()
    with pytest.raises(surfopt.InputError, match="u.png: is a folder"):
        surfopt.export(mesh, other / "u.obj")
    assert sorted(p.name for p in other.iterdir()) == ["u.png"]


def test_a_killed_write_leaves_backups_the_next_write_removes(tmp_path):
    """A plain convert killed during its renames left ``.NAME.*.old.part`` (only batch cleaned
    them); the next write to the same names removes them, but never a live writer's."""
    import fcntl
    import os
    import subprocess
    import sys
    import textwrap

    from surfopt.export import write_outputs

    a, b = tmp_path / "m.ply", tmp_path / "m.json"
    write_outputs({a: b"old mesh", b: b"old report"})
    script = textwrap.dedent(
        f"""
        import os, signal
        from surfopt.export import files
        real = os.replace
        def replace(src, dst):
            real(src, dst)
            if str(dst).endswith("m.ply"):
                os.kill(os.getpid(), signal.SIGKILL)  # killed between the two renames
        files.os.replace = replace
        files.write_outputs({{files.Path({str(a)!r}): b"new mesh",
                              files.Path({str(b)!r}): b"new report"}})
        """
    )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.run([sys.executable, "-c", script], env=env, timeout=120)
    assert proc.returncode == -9
    left = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("."))
    assert any(n.startswith(".m.ply.") and n.endswith(".old.part") for n in left), left
    assert any(n.startswith(".m.json.") and not n.endswith(".old.part") for n in left), left
    # a live writer's temporary (held under flock) and a file of another name stay
    live = tmp_path / ".m.json.abcd1234.part"
    live.write_bytes(b"being written")
    other = tmp_path / ".x.ply.abcd1234.part"
    other.write_bytes(b"not ours")
    fd = os.open(live, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        write_outputs({a: b"mesh 2", b: b"report 2"})
        names = sorted(p.name for p in tmp_path.iterdir())
        assert names == [live.name, other.name, "m.json", "m.ply"]
    finally:
        os.close(fd)
    write_outputs({a: b"mesh 3", b: b"report 3"})
    assert sorted(p.name for p in tmp_path.iterdir()) == [other.name, "m.json", "m.ply"]
    assert a.read_bytes() == b"mesh 3" and b.read_bytes() == b"report 3"


def test_convert_removes_what_a_killed_convert_left(tmp_path):
    import subprocess
    import sys
    import textwrap

    np.save(tmp_path / "a.npy", np.random.default_rng(0).normal(size=(20, 20)).cumsum(0))
    out, rep = tmp_path / "a.ply", tmp_path / "a.json"
    args = ["-n", 12, "--method", "greedy", "--report", rep]
    assert run_cli("convert", tmp_path / "a.npy", "-o", out, *args).exit_code == 0
    script = textwrap.dedent(
        f"""
        import os, signal, sys
        from surfopt.export import files
        real = os.replace
        def replace(src, dst):
            real(src, dst)
            # Killed after its first rename of an output (numba's cache writes rename too).
            if os.path.dirname(os.path.abspath(dst)) == {str(tmp_path)!r}:
                os.kill(os.getpid(), signal.SIGKILL)
        files.os.replace = replace
        from surfopt.cli import cli
        sys.argv = ["surfopt", "convert", {str(tmp_path / "a.npy")!r}, "-o", {str(out)!r},
                    "-n", "14", "--method", "greedy", "--report", {str(rep)!r}, "-q"]
        cli()
        """
    )
    import os

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    assert subprocess.run([sys.executable, "-c", script], env=env, timeout=300).returncode == -9
    assert list(tmp_path.glob(".a.*.old.part"))  # the leftover of issue 10's safety pass
    res = run_cli("convert", tmp_path / "a.npy", "-o", out, *args)
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "a.npy", "a.ply"]
    assert json.loads(rep.read_text())["n_vertices"] == 12


def test_colour_of_another_size_fails_cleanly(rgbd, tmp_path):
    import imageio.v3 as iio

    folder, depth, rgb = rgbd
    iio.imwrite(tmp_path / "small.png", rgb[:10, :10])
    out = tmp_path / "x.ply"
    res = run_cli(
        "convert",
        folder / "depth.png",
        "-o",
        out,
        "--kind",
        "range",
        "-n",
        20,
        "--method",
        "greedy",
        "--color",
        tmp_path / "small.png",
    )
    assert_fails_cleanly(res, "10x10 pixels", tmp_path, out)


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
