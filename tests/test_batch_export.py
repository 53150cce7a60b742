"""``surfopt batch`` with every output format and the export options: each input gets what
``convert`` writes for it (companions included), the manifest records and verifies every file,
and stale files of an input are removed."""

import dataclasses
import json

import imageio.v3 as iio
import numpy as np
import pytest
import trimesh

from conftest import load_data_gen, run_cli
from surfopt.exceptions import ParameterError
from surfopt.export import ExportOptions
from surfopt.workflows import batch as B
from surfopt.workflows.convert import ConvertOptions, convert

G = load_data_gen("geotiff_dem")
OPTS = ConvertOptions(n=60, method="uniform")
OWN = {B.MANIFEST_NAME, B.SUMMARY_NAME, B.OVERVIEW_NAME, B.LOCK_NAME}


def _run(inp, out, options=OPTS, **kw):
    notes = []
    res = B.run_batch(inp, out, options, workers=1, warn=notes.append, **kw)
    return {r["input"]: r for r in res.rows}, notes


def _files(root):
    return {p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()} - OWN


def _entry(out, rel):
    return json.loads((out / B.MANIFEST_NAME).read_text())["entries"][rel]


@pytest.fixture
def geo_folder(tmp_path):
    z, valid, t = G.dem()
    inp = tmp_path / "in"
    (inp / "site").mkdir(parents=True)
    G.write(inp / "site" / "dem.tif", z, t)
    return inp


def test_every_format_and_export_option_matches_convert(geo_folder, tmp_path):
    inp, out = geo_folder, tmp_path / "out"
    options = dataclasses.replace(OPTS, export=ExportOptions(origin="auto", solid=5.0))
    fmt = "ply,obj,stl,glb"
    rows, _ = _run(inp, out, options, fmt=fmt, error_maps=True, pictures=True)
    assert rows["site/dem.tif"]["status"] == "done", rows
    assert rows["site/dem.tif"]["output"] == "site/dem.ply;site/dem.obj;site/dem.stl;site/dem.glb"
    meshes = [f"site/dem.{e}" for e in ("ply", "obj", "stl", "glb")]
    expected = {*meshes, "site/dem.prj", "site/dem.json", "site/dem.error.tif"}
    expected.add("site/dem.picture.png")  # an OBJ's texture would be dem.png
    assert _files(out) == expected
    # the manifest records every file with its hash
    e = _entry(out, "site/dem.tif")
    assert set(e["outputs"]) == set(e["output_files"]) == expected
    for rel, rec in e["output_files"].items():
        assert (
            B.file_sha256(out / rel) == rec["sha256"] and (out / rel).stat().st_size == rec["size"]
        )
    # the same files, byte for byte, as convert makes of this input alone with these options
    ref = tmp_path / "ref"
    ref.mkdir()
    alone = dataclasses.replace(
        options, export=dataclasses.replace(options.export, error_map=str(ref / "dem.error.tif"))
    )
    report = convert(
        inp / "site" / "dem.tif", [ref / m.split("/")[1] for m in meshes], alone, report_path=None
    )
    for rel in [*meshes, "site/dem.prj", "site/dem.error.tif"]:
        name = rel.split("/")[1]
        assert (out / rel).read_bytes() == (ref / name).read_bytes(), rel
    batch_report = json.loads((out / "site" / "dem.json").read_text())
    assert batch_report["world_offset"] == report["world_offset"] != [0.0, 0.0, 0.0]
    assert batch_report["solid_base"] == 5.0
    stl = trimesh.load(out / "site" / "dem.stl")
    assert stl.is_watertight and stl.volume > 0
    # a rerun verifies every file, companions included
    rows, _ = _run(inp, out, options, fmt=fmt, error_maps=True, pictures=True)
    assert rows["site/dem.tif"]["status"] == "unchanged"
    prj = out / "site" / "dem.prj"
    prj.write_text('LOCAL_CS["tampered"]')
    rows, _ = _run(inp, out, options, fmt=fmt, error_maps=True, pictures=True)
    assert rows["site/dem.tif"]["status"] == "done"
    assert prj.read_bytes() == (ref / "dem.prj").read_bytes()
    (out / "site" / "dem.error.tif").unlink()
    rows, _ = _run(inp, out, options, fmt=fmt, error_maps=True, pictures=True)
    assert rows["site/dem.tif"]["status"] == "done" and _files(out) == expected


def test_an_input_that_now_fails_loses_every_file_it_had(geo_folder, tmp_path):
    inp, out = geo_folder, tmp_path / "out"
    rows, _ = _run(inp, out, fmt=["ply", "obj"], error_maps=True)
    assert rows["site/dem.tif"]["status"] == "done"
    assert "site/dem.prj" in _files(out) and "site/dem.error.tif" in _files(out)
    (inp / "site" / "dem.tif").write_bytes(b"II*\0 not a tiff any more")
    rows, _ = _run(inp, out, fmt=["ply", "obj"], error_maps=True)
    row = rows["site/dem.tif"]
    assert row["status"] == "failed"
    assert _files(out) == set()  # mesh, report, .prj and error map all gone
    removed = row["message"].split("its earlier outputs were removed: ")[1].rstrip(")")
    assert set(removed.split(", ")) == {
        "site/dem.ply",
        "site/dem.obj",
        "site/dem.json",
        "site/dem.error.tif",
        "site/dem.prj",
    }


def test_terrain_in_batch_needs_a_crs_per_input(geo_folder, tmp_path):
    inp, out = geo_folder, tmp_path / "out"
    np.save(inp / "plain.npy", np.random.default_rng(0).normal(size=(30, 30)).cumsum(0))
    rows, _ = _run(inp, out, fmt="terrain")
    assert rows["site/dem.tif"]["status"] == "done"
    assert rows["plain.npy"]["status"] == "failed"
    assert ".terrain needs a georeferenced input" in rows["plain.npy"]["message"]
    assert _files(out) == {"site/dem.terrain", "site/dem.json"}  # no .prj for a terrain tile


@pytest.fixture
def rgbd_folder(tmp_path):
    """Two depth frames, each with its colour frame ``NAME_rgb.png`` beside it."""
    inp = tmp_path / "in"
    inp.mkdir()
    H, W = 30, 40
    rr, cc = np.mgrid[0:H, 0:W]
    for k in range(2):
        depth = (1500 + 8 * rr + (3 + k) * cc + 200 * np.sin(cc / 7.0)).astype(np.uint16)
        iio.imwrite(inp / f"f{k}.png", depth)
        rgb = np.dstack([cc * 6, rr * 8, (rr * cc + 40 * k) % 256]).astype(np.uint8)
        iio.imwrite(inp / f"f{k}_rgb.png", rgb)
    return inp


RANGE = {"depth_scale": 0.001, "fx": 40.0, "fy": 40.0, "cx": 20.0, "cy": 15.0}


def test_color_pattern_gives_each_input_its_texture(rgbd_folder, tmp_path):
    inp, out = rgbd_folder, tmp_path / "out"
    options = ConvertOptions(n=50, method="uniform", kind="range", importer=dict(RANGE))
    kw = dict(fmt="obj", color_pattern="{stem}_rgb.png", pictures=True)
    rows, notes = _run(inp, out, options, **kw)
    assert sorted(rows) == ["f0.png", "f1.png"]  # the colour frames are not inputs
    assert sum("the colour image of" in n for n in notes) == 2
    names = {f"f{k}.{e}" for k in range(2) for e in ("obj", "mtl", "png", "json")}
    names |= {"f0.picture.png", "f1.picture.png"}
    assert _files(out) == names
    ref = tmp_path / "ref"
    ref.mkdir()
    for k in range(2):
        alone = dataclasses.replace(options, export=ExportOptions(color=str(inp / f"f{k}_rgb.png")))
        convert(inp / f"f{k}.png", ref / f"f{k}.obj", alone)
        for e in ("obj", "mtl", "png"):
            assert (out / f"f{k}.{e}").read_bytes() == (ref / f"f{k}.{e}").read_bytes()
        assert set(_entry(out, f"f{k}.png")["output_files"]) == {
            f"f{k}.obj",
            f"f{k}.mtl",
            f"f{k}.png",
            f"f{k}.json",
            f"f{k}.picture.png",
        }
    # the colour image's bytes are part of what the manifest checks
    rows, _ = _run(inp, out, options, **kw)
    assert {r["status"] for r in rows.values()} == {"unchanged"}
    rgb = iio.imread(inp / "f1_rgb.png")
    iio.imwrite(inp / "f1_rgb.png", 255 - rgb)
    rows, _ = _run(inp, out, options, **kw)
    assert rows["f0.png"]["status"] == "unchanged" and rows["f1.png"]["status"] == "done"
    # without colours now: the .mtl and texture of the earlier run are stale, and removed
    rows, notes = _run(inp, out, options, fmt="obj", pattern="f?.png")
    assert {r["status"] for r in rows.values()} == {"done"}
    assert _files(out) == {f"f{k}.{e}" for k in range(2) for e in ("obj", "json")}
    assert any("f0.mtl" in n and "left by an earlier run" in n for n in notes)


def test_a_missing_colour_image_fails_that_input_alone(rgbd_folder, tmp_path):
    inp, out = rgbd_folder, tmp_path / "out"
    (inp / "f1_rgb.png").unlink()
    options = ConvertOptions(n=50, method="uniform", kind="range", importer=dict(RANGE))
    rows, _ = _run(inp, out, options, fmt="ply", color_pattern="{stem}_rgb.png")
    assert rows["f0.png"]["status"] == "done"
    assert rows["f1.png"]["status"] == "failed"
    assert "f1_rgb.png: no such colour image" in rows["f1.png"]["message"]
    ply = trimesh.load(out / "f0.ply", process=False)
    assert ply.visual.kind == "vertex"  # coloured from f0_rgb.png


def test_batch_refuses_one_colour_or_error_map_for_every_input(tmp_path):
    inp = tmp_path / "in"
    inp.mkdir()
    np.save(inp / "a.npy", np.zeros((5, 5)))
    for export, word in [
        (ExportOptions(color="c.png"), "--color-pattern"),
        (ExportOptions(error_map="e.tif"), "--error-maps"),
    ]:
        with pytest.raises(ParameterError, match=word):
            B.run_batch(inp, tmp_path / "out", dataclasses.replace(OPTS, export=export))
    with pytest.raises(ParameterError, match="--color-pattern"):
        B.run_batch(inp, tmp_path / "out", OPTS, color_pattern="{nope}.png", workers=1)
    assert not (tmp_path / "out").exists()


def test_cli_batch_formats_and_export_options(geo_folder, tmp_path):
    out = tmp_path / "out"
    args = ["-n", 60, "--method", "uniform", "-f", "ply", "-f", "glb,stl", "--origin", "auto"]
    res = run_cli("batch", geo_folder, "-o", out, *args, "--error-maps", "--workers", 1, "-q")
    assert res.exit_code == 0, res.output
    assert _files(out) == {
        "site/dem.ply",
        "site/dem.glb",
        "site/dem.stl",
        "site/dem.prj",
        "site/dem.json",
        "site/dem.error.tif",
    }
    res = run_cli("batch", geo_folder, "-o", out, "-n", 60, "-f", "fbx")
    assert res.exit_code != 0 and "--format must be among" in res.output


def test_a_manifest_of_version_2_vouches_for_nothing(geo_folder, tmp_path):
    """Version 2 did not record the companions (a .prj, an error map): nothing it says about
    an input is trusted, but the files it listed are still removed if that input fails."""
    inp, out = geo_folder, tmp_path / "out"
    rows, _ = _run(inp, out)
    assert rows["site/dem.tif"]["status"] == "done"
    m = json.loads((out / B.MANIFEST_NAME).read_text())
    assert m["version"] == B.MANIFEST_VERSION == 3
    e = m["entries"]["site/dem.tif"]
    m["version"] = 2
    e["output_files"] = {k: v for k, v in e["output_files"].items() if not k.endswith(".prj")}
    (out / B.MANIFEST_NAME).write_text(json.dumps(m))
    rows, _ = _run(inp, out)
    assert rows["site/dem.tif"]["status"] == "done"  # converted again, not "unchanged"
    rows, _ = _run(inp, out)
    assert rows["site/dem.tif"]["status"] == "unchanged"
    with pytest.raises(ParameterError, match="--solid does not apply to .terrain"):
        B.run_batch(
            inp, out, dataclasses.replace(OPTS, export=ExportOptions(solid=2.0)), fmt="terrain"
        )
