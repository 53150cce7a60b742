"""The tiled and untiled conversions share one path after the selection: same report fields,
same option effects, same export rules; an option tiling cannot honour is refused by the rule
its definition declares."""

import dataclasses
import json

import numpy as np
import pytest
import trimesh

from conftest import run_cli as run


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    """200 x 200 heights with a block of no data (the shape of the ``--max-nodata`` bug)."""
    rng = np.random.default_rng(3)
    y, x = np.mgrid[0:200, 0:200]
    z = np.sin(x / 17.0) * np.cos(y / 23.0) * 30 + 0.002 * x * y + rng.normal(0, 0.3, (200, 200))
    z[60:110, 40:95] = np.nan
    path = tmp_path_factory.mktemp("dem") / "dem.npy"
    np.save(path, z)
    return path


def convert(dem, out, *extra, tiles="on"):
    args = ["convert", dem, "-o", out, "-n", 300, "--method", "greedy", "--tile-size", 100]
    args += ["--workers", 1] if tiles == "on" else []
    res = run(*args, "--tiles", tiles, "--report", out.with_suffix(".json"), "-q", *extra)
    assert res.exit_code == 0, res.output
    return json.loads(out.with_suffix(".json").read_text())


def test_tiled_report_has_every_field_of_the_untiled_one(dem, tmp_path):
    whole = convert(dem, tmp_path / "w.ply", tiles="off")
    tiled = convert(dem, tmp_path / "t.ply")
    assert set(tiled) - set(whole) == {"tiles"}
    assert set(whole) - set(tiled) == set()
    for key in ("kind", "grid_shape", "valid_points", "method", "seed", "n_vertices", "spacing",
                "origin", "world_offset", "up", "uncovered_points"):  # fmt: skip
        assert tiled[key] == whole[key], key
    assert tiled["vertices_exported"] == tiled["n_vertices"]
    assert tiled["stopped_by"] == whole["stopped_by"] == "completed"


def test_tiled_error_figures_are_those_of_the_stitched_mesh_on_the_whole_grid(dem, tmp_path):
    from surfopt import read_surface
    from surfopt.evaluation.eq1 import evaluate
    from surfopt.export.report import error_statistics

    rep = convert(dem, tmp_path / "t.ply")
    s = read_surface(dem)
    ev = evaluate(s, np.array(rep["vertices_rc"]), np.array(rep["triangles"]), error_map=True)
    assert rep["sse"] == pytest.approx(ev.sse, rel=1e-9)
    assert rep["max_error"] == pytest.approx(ev.max_error, rel=1e-12)
    assert rep["valid_points"] == ev.valid_points
    stats = error_statistics(ev.error_map)
    assert rep["mean_abs_error"] == pytest.approx(stats["mean_abs_error"], rel=1e-9)
    # from each tile's order statistics (surfopt.tiles.errors), dense in the tail
    assert rep["abs_error_p95"] == pytest.approx(stats["abs_error_p95"], rel=0.03)
    assert rep["abs_error_p99"] == pytest.approx(stats["abs_error_p99"], rel=0.01)


def test_error_sample_percentiles_are_exact_when_whole_and_close_when_sampled():
    from surfopt.tiles.errors import SAMPLE_SIZE, ErrorSample, merge

    rng = np.random.default_rng(0)
    parts = [rng.exponential(size=k) * rng.uniform(0.5, 2) for k in (5, SAMPLE_SIZE, 40)]
    whole = np.concatenate(parts)
    got = merge([ErrorSample.of(p.copy()) for p in parts])
    assert got["abs_error_p95"] == np.percentile(whole, 95)
    assert got["abs_error_p99"] == np.percentile(whole, 99)
    assert got["mean_abs_error"] == pytest.approx(whole.mean(), rel=1e-12)
    parts = [rng.exponential(size=20_000) * rng.uniform(0.5, 2) for _ in range(20)]
    whole = np.concatenate(parts)
    got = merge([ErrorSample.of(p.copy()) for p in parts])
    assert got["abs_error_p95"] == pytest.approx(np.percentile(whole, 95), rel=0.03)
    assert got["abs_error_p99"] == pytest.approx(np.percentile(whole, 99), rel=0.01)
    assert merge([])["abs_error_p99"] == 0.0


@pytest.mark.parametrize("max_nodata", [0.0, 0.1, 0.5])
def test_max_nodata_cuts_the_tiled_mesh_as_the_untiled_rule_does(dem, tmp_path, max_nodata):
    """The rule applied to the stitched triangulation on the whole grid is what the tiled
    export kept (``--max-nodata`` was once ignored by tiles: the same faces for 0 and 0.1)."""
    from surfopt import read_surface
    from surfopt.mesh import faces_to_keep

    out = tmp_path / "t.ply"
    rep = convert(dem, out, "--max-nodata", max_nodata)
    keep = faces_to_keep(
        read_surface(dem),
        np.array(rep["vertices_rc"]),
        np.array(rep["triangles"]),
        max_nodata=max_nodata,
    )
    assert rep["faces_exported"] == keep.sum()
    m = trimesh.load(out, process=False)
    kept = np.sort(np.array(rep["triangles"])[keep], axis=1)
    assert np.array_equal(np.unique(np.sort(m.faces, axis=1), axis=0), np.unique(kept, axis=0))


def test_max_nodata_changes_the_tiled_mesh(dem, tmp_path):
    counts = [convert(dem, tmp_path / f"t{v}.ply", "--max-nodata", v)["faces_exported"]
              for v in (0, 0.5, 1)]  # fmt: skip
    assert counts[0] < counts[1] < counts[2]


def test_export_options_have_the_same_effect_tiled_and_untiled(dem, tmp_path):
    """Each option (export and importer) changes the tiled file as it changes the untiled one
    (for the same mesh: the untiled encoding of the tiled selection is the reference)."""
    from surfopt import read_surface
    from surfopt.export import ExportOptions, bundle
    from surfopt.optimize.problem import Result

    plain = read_surface(dem)
    scaled = read_surface(dem, z_scale=2.0, spacing="3,2")
    for extra, export, s in [
        ((), ExportOptions(), plain),
        (("--origin", "auto"), ExportOptions(origin="auto"), plain),
        (("--up", "y"), ExportOptions(up="y"), plain),
        (("--ascii",), ExportOptions(ascii=True), plain),
        (("--max-depth-jump", "0.05"), ExportOptions(max_depth_jump=0.05), plain),
        (("--z-scale", "2", "--spacing", "3,2"), ExportOptions(), scaled),
    ]:
        for ext in (".ply", ".obj", ".stl"):
            out = tmp_path / f"t{ext}"
            rep = convert(dem, out, *extra)
            sel = Result(np.array(rep["vertices_rc"]), np.array(rep["triangles"]), rep["sse"])
            want = bundle(s, sel, [tmp_path / f"w{ext}"], export)
            assert out.read_bytes() == want.files[tmp_path / f"w{ext}"], (extra, ext)
            assert rep["world_offset"] == want.report["world_offset"]
            assert rep["faces_exported"] == want.report["faces_exported"]


#: A non-default value for every option field that declares itself untiled.
UNTILED_VALUES = {
    "baselines": True,
    "triangulation": "ddt",
    "heights": "lsq",
    "in_loop": 1.0,
    "positions": "free",
    "target_rmse": 0.1,
    "target_max_error": 0.1,
    "solid": 5.0,
    "color": "rgb.png",
    "error_map": "e.npy",
    "print_size": 100.0,
    "print_base": 2.0,
    "kind": "range",
}


def test_every_untiled_option_is_refused_by_its_declaration():
    from surfopt.export import ExportOptions
    from surfopt.workflows.options import ConvertOptions, ModelOptions, SourceOptions
    from surfopt.workflows.tiled import untiled_only

    assert untiled_only(ConvertOptions(n=10)) == []
    declared = []
    for cls in (ConvertOptions, ModelOptions, SourceOptions, ExportOptions):
        for f in dataclasses.fields(cls):
            if f.metadata.get("tiles", True) is not True:
                declared.append(f.name)
                value = UNTILED_VALUES[f.name]  # a new untiled field needs its value here
                if cls is ExportOptions:
                    kw = {f.name: value}
                    if f.name == "print_size":
                        kw["solid"] = 1.0
                    if f.name == "print_base":
                        kw.update(print_size=10.0)
                    opts = ConvertOptions(n=10, export=ExportOptions(**kw))
                else:
                    opts = ConvertOptions(n=10, **{f.name: value})
                assert untiled_only(opts), f.name
    assert set(declared) == set(UNTILED_VALUES)
    assert untiled_only(ConvertOptions(n=10), picture_path="p.png") == ["--picture"]
    assert untiled_only(ConvertOptions(n=10), mesh_paths=["a.terrain"]) == [".terrain output"]
    assert untiled_only(ConvertOptions(n=10, kind="range")) == ["--kind range"]
