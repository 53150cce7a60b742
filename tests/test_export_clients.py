"""Our files in the programs users open them in.

- three.js's ``GLTFLoader`` (what web viewers use) loads the ``.glb``: the terrain lies flat,
  its height along +Y, and its material is non-metallic and fully rough;
- the Khronos glTF validator reports 0 errors and 0 warnings on every kind of glTF we write;
- the STL of ``--solid 5 --print-size 180`` fits a 180 mm bed and is watertight in trimesh.

The Node packages are pinned in ``tests/js/package-lock.json`` and installed by ``make test``
(``npm ci``); the Node tests skip only when Node itself is missing.
"""

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import trimesh

from conftest import load_data_gen
from surfopt.export import ExportOptions
from surfopt.export.gltf import glb_bytes, gltf_bytes
from surfopt.workflows.convert import ConvertOptions, convert

JS = Path(__file__).resolve().parent / "js"
NODE = shutil.which("node")
needs_node = pytest.mark.skipif(
    NODE is None, reason="node is not installed: three.js and gltf-validator run in Node"
)

#: Jacksboro as the issue's users had it: int16 metres, UTM 14N, 10 m pixels, a no-data corner.
PIXEL = 10.0
TRANSFORM = (PIXEL, 0.0, 600_000.0, 0.0, -PIXEL, 3_680_000.0)


def node(script: str, *args) -> object:
    """Run ``tests/js/SCRIPT`` with Node; its stdout parsed as JSON."""
    if not (JS / "node_modules" / "three").is_dir():
        pytest.fail("tests/js/node_modules is missing: run `make jsdeps` (npm ci in tests/js)")
    res = subprocess.run(
        [NODE, str(JS / script), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


@pytest.fixture(scope="module")
def runs(tmp_path_factory, jacksboro):
    """The Jacksboro GeoTIFF converted once per export style, every glTF kind written.

    Returns ``{name: (folder, report)}`` for ``plain`` (.glb .gltf .ply), ``color`` (a
    ``--color`` drape: .glb .gltf .ply), ``print`` (``--solid 5 --print-size 180``: .stl .glb)
    and ``range`` (a textured depth image: .glb .gltf .ply).
    """
    import imageio.v3 as iio

    g = load_data_gen("geotiff_dem")
    folder = tmp_path_factory.mktemp("clients")
    z = jacksboro.astype(np.int16)
    z[:40, :50] = g.NODATA
    tif = folder / "jacksboro.tif"
    g.write(tif, z, TRANSFORM, crs="EPSG:32614")
    rr, cc = np.mgrid[0 : z.shape[0], 0 : z.shape[1]]
    rgb = np.dstack([cc * 255 // z.shape[1], rr * 255 // z.shape[0], np.full_like(rr, 90)])
    iio.imwrite(folder / "ortho.png", rgb.astype(np.uint8))
    base = dict(n=500, method="greedy")
    styles = {
        "plain": (ExportOptions(), (".glb", ".gltf", ".ply")),
        "color": (ExportOptions(color=str(folder / "ortho.png")), (".glb", ".gltf", ".ply")),
        "print": (ExportOptions(solid=5.0, print_size=180.0), (".stl", ".glb")),
    }
    out = {}
    for name, (export, exts) in styles.items():
        sub = folder / name
        sub.mkdir()
        options = ConvertOptions(**base, export=export)
        report = convert(tif, [sub / f"j{ext}" for ext in exts], options)
        out[name] = (sub, report)
    rgbd = folder / "range"
    rgbd.mkdir()
    H, W = 40, 56
    rr, cc = np.mgrid[0:H, 0:W]
    iio.imwrite(rgbd / "depth.png", (1500 + 8 * rr + 3 * cc).astype(np.uint16))
    iio.imwrite(rgbd / "color.png", np.dstack([cc * 4, rr * 6, rr * 0 + 50]).astype(np.uint8))
    options = ConvertOptions(
        n=80,
        method="greedy",
        kind="range",
        importer=dict(depth_scale=0.001, fx=50.0, fy=50.0, cx=28.0, cy=20.0),
        export=ExportOptions(color=str(rgbd / "color.png")),
    )
    exts = (".glb", ".gltf", ".ply")
    out["range"] = (rgbd, convert(rgbd / "depth.png", [rgbd / f"d{e}" for e in exts], options))
    return out


def _bbox(vertices):
    v = np.asarray(vertices, dtype=np.float64)
    return v.min(axis=0), v.max(axis=0)


@needs_node
@pytest.mark.parametrize("style", ["plain", "color"])
def test_three_js_shows_the_terrain_lying_flat_and_not_metal(runs, style):
    folder, report = runs[style]
    (mesh,) = node("load_three.mjs", folder / "j.glb")["meshes"]
    ply = trimesh.load(folder / "j.ply", process=False)  # the same run, Z-up
    assert mesh["vertices"] == len(ply.vertices) == report["n_vertices"]
    lo, hi = _bbox(ply.vertices)
    # glTF (X, Y, Z) = (x, z, -y) of the Z-up export: height along +Y, north towards -Z
    np.testing.assert_allclose(mesh["min"], [lo[0], lo[2], -hi[1]], atol=1e-2)
    np.testing.assert_allclose(mesh["max"], [hi[0], hi[2], -lo[1]], atol=1e-2)
    assert hi[2] - lo[2] < 0.25 * min(hi[0] - lo[0], hi[1] - lo[1])  # flat: relief << extent
    nx, ny, nz = mesh["mean_normal"]
    assert ny > 0.8 and ny > 4 * max(abs(nx), abs(nz))  # faces look up (Jacksboro is steep)
    mat = mesh["material"]
    assert mat["type"] == "MeshStandardMaterial"
    assert mat["metalness"] == 0 and mat["roughness"] == 1
    if style == "color":  # the texture is the colour, at full brightness
        assert mat["map"] and mat["color"] == [1, 1, 1]
    else:  # a neutral grey
        assert not mat["map"] and mat["color"] == [0.5, 0.5, 0.5]
    assert mat["side"] == 2  # an open surface is seen from below too (THREE.DoubleSide)


@needs_node
def test_three_js_shows_a_print_in_metres_standing_on_the_ground(runs):
    folder, report = runs["print"]
    (mesh,) = node("load_three.mjs", folder / "j.glb")["meshes"]
    lo, hi = np.asarray(mesh["min"]), np.asarray(mesh["max"])
    # on the ground (Y = 0), the bed's corner at the origin, north (the print's +y) along -Z
    np.testing.assert_allclose([lo[0], lo[1], hi[2]], 0.0, atol=1e-6)
    assert max(hi[0] - lo[0], hi[2] - lo[2]) == pytest.approx(0.180, abs=1e-6)  # mm in metres
    assert mesh["material"]["metalness"] == 0 and mesh["material"]["side"] == 0  # a closed solid


@needs_node
def test_range_image_in_three_js_is_seen_as_the_camera_saw_it(runs):
    folder, _ = runs["range"]
    (mesh,) = node("load_three.mjs", folder / "d.glb")["meshes"]
    ply = trimesh.load(folder / "d.ply", process=False)  # OpenCV camera frame
    lo, hi = _bbox(ply.vertices)
    # glTF camera convention: (x, -y, -z): in front of the viewer, image up along +Y
    np.testing.assert_allclose(mesh["min"], [lo[0], -hi[1], -hi[2]], atol=1e-5)
    np.testing.assert_allclose(mesh["max"], [hi[0], -lo[1], -lo[2]], atol=1e-5)
    assert mesh["mean_normal"][2] > 0.9  # faces look back at the camera
    assert mesh["material"]["map"] and mesh["material"]["metalness"] == 0


@needs_node
def test_the_khronos_validator_finds_nothing_wrong(runs, head, tmp_path):
    files = [p for folder, _ in runs.values() for p in sorted(folder.glob("*.gl*"))]
    # the writers on a scan (in its own frame) and on a mesh with vertex colours
    head_mesh, _ = head
    scan = head_mesh.copy()
    scan.metadata["frame"] = "scan"
    box = trimesh.creation.box()
    box.visual.vertex_colors = np.tile([200, 30, 30, 255], (len(box.vertices), 1))
    (tmp_path / "head.glb").write_bytes(glb_bytes(scan))
    (tmp_path / "colors.gltf").write_bytes(gltf_bytes(box))
    files += [tmp_path / "head.glb", tmp_path / "colors.gltf"]
    assert len(files) == 9
    reports = node("validate.mjs", *files)
    for rep in reports:
        assert rep["validatorVersion"] == "2.0.0-dev.3.10"
        assert (rep["numErrors"], rep["numWarnings"]) == (0, 0), (rep["file"], rep["messages"])


def test_print_stl_fits_the_bed_and_is_watertight(runs, jacksboro):
    folder, report = runs["print"]
    stl = trimesh.load(folder / "j.stl")  # merged on load, as slicers do
    assert stl.is_watertight and stl.is_winding_consistent and stl.volume > 0
    lo, hi = stl.bounds
    np.testing.assert_allclose(lo, 0.0, atol=1e-4)  # standing on the bed at its corner
    assert max(hi[0], hi[1]) == pytest.approx(180.0, abs=1e-3) and max(hi[:2]) <= 180.0 + 1e-3
    scale = report["print"]["scale"]
    # the DEM's 10 m pixels: 402 columns -> 180 mm, heights with the same scale (no --z-scale)
    assert scale == pytest.approx(180.0 / (PIXEL * 402), rel=1e-9)
    assert report["print"]["base_mm"] == pytest.approx(5 * scale)
    vrc = np.asarray(report["vertices_rc"])
    heights = jacksboro[vrc[:, 0], vrc[:, 1]].astype(float)
    top = stl.vertices[stl.vertices[:, 2] > 1e-6]
    assert top[:, 2].min() == pytest.approx(5 * scale, rel=1e-5)  # the base, below the lowest
    assert hi[2] == pytest.approx((5 + np.ptp(heights)) * scale, rel=1e-5)
    # the report says where the bed's origin is in the world: world = exported / scale + offset
    x0, y0, z0 = report["world_offset"]
    assert z0 == pytest.approx(heights.min() - 5)
    assert x0 == pytest.approx(TRANSFORM[2] + PIXEL * 0.5)  # the first column's pixel centre
