"""``surfopt convert`` (``workflows/convert.py``): nothing lost, nothing silently wrong (issue 10)."""

import json
import os

import imageio.v3 as iio
import numpy as np
import pytest
import trimesh

from conftest import assert_fails_cleanly
from conftest import run_cli as run

GREEDY = ("--method", "greedy", "-q")


@pytest.fixture
def files(tmp_path):
    rng = np.random.default_rng(3)
    z = rng.normal(size=(30, 40)).cumsum(0).cumsum(1)
    np.save(tmp_path / "a.npy", z)
    iio.imwrite(tmp_path / "dem.png", (rng.random((30, 40)) * 60000 + 10).astype(np.uint16))
    trimesh.creation.icosphere(subdivisions=3).export(tmp_path / "face.ply")
    (tmp_path / "cam.json").write_text(json.dumps({"fx": 50, "fy": 50, "cx": 20, "cy": 15}))
    return tmp_path


def _bytes(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.mark.parametrize(
    "args",
    [
        ["face.ply", "-o", "face.ply", "-n", 60],
        ["face.ply", "-o", "./face.PLY", "-n", 60],
        ["face.ply", "-o", "hard.ply", "-n", 60],
        ["dem.png", "-o", "d.ply", "-n", 30, "--picture", "dem.png"],
        ["dem.png", "-o", "d.ply", "-n", 30, "--intrinsics", "cam.json", "--report", "cam.json"],
        ["dem.png", "-o", "m.ply", "-n", 30, "--report", "r.json", "--picture", "sub/../dem.png"],
    ],
)
def test_an_output_is_never_an_input(files, args, monkeypatch):
    # issue 10 item 1: each of these overwrote its input with exit 0
    monkeypatch.chdir(files)
    os.link("face.ply", "hard.ply")
    (files / "sub").mkdir()
    before = _bytes(files)
    res = run("convert", *args, *GREEDY)
    assert_fails_cleanly(res, "would overwrite the input", files)
    assert _bytes(files) == before  # nothing written, nothing changed


def test_a_report_that_cannot_be_written_leaves_no_mesh(files):
    # issue 10 item 4: a too-long report name used to fail after the mesh was written
    from surfopt.export.files import name_max

    long = files / ("r" * (name_max(files) - 7) + ".json")
    res = run(
        "convert", files / "a.npy", "-o", files / "m.ply", "-n", 30, "--report", long, *GREEDY
    )
    assert_fails_cleanly(res, "longer than this file system allows", files, files / "m.ply")


def test_a_failed_commit_leaves_nothing(files, monkeypatch):
    # the picture's rename fails (disk full) after the mesh and report were renamed
    real = os.replace

    def full(src, dst):
        if str(dst).endswith(".png"):
            raise OSError(28, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(os, "replace", full)
    outs = [files / "m.ply", files / "m.json", files / "m.png"]
    res = run(
        "convert", files / "a.npy", "-o", outs[0], "-n", 30, "--report", outs[1],
        "--picture", outs[2], *GREEDY,
    )  # fmt: skip
    assert_fails_cleanly(res, "m.png: cannot be written (No space left on device)", files, *outs)


@pytest.mark.parametrize(
    "make, extra, why",
    [
        (lambda r: np.sign(r.normal(size=(12, 12))) * 1e308, [], "do not fit the float32"),
        (lambda r: r.normal(size=(12, 12)) * 1e200, [], "do not fit the float32"),
        (lambda r: r.normal(size=(12, 12)) * 1e39, [], "do not fit the float32"),
        (lambda r: r.normal(size=(12, 12)), ["--z-scale", 1e304], "do not fit the float32"),
        (lambda r: r.normal(size=(12, 12)) + 5, ["--z-scale", 1e308], "overflow float64"),
        (lambda r: r.normal(size=(12, 12)), ["--spacing", 1e307], "world coordinates"),
        (lambda r: r.normal(size=(12, 12)), ["--spacing", 1e38], "world coordinates"),
        (
            lambda r: r.random((12, 12)) + 1,
            ["--kind", "range", "--fx", 1e-320, "--fy", 1, "--cx", 6, "--cy", 6],
            "world coordinates",
        ),
    ],
)
def test_values_that_overflow_are_refused(tmp_path, make, extra, why):
    # issue 10 item 8: these looped forever, ended in a traceback, or wrote ±inf with exit 0
    np.save(tmp_path / "z.npy", make(np.random.default_rng(0)))
    out = tmp_path / "o.ply"
    res = run(
        "convert", tmp_path / "z.npy", "-o", out, "-n", 20, *extra, "--time-limit", 5, *GREEDY
    )
    assert_fails_cleanly(res, why, tmp_path, out)
    assert res.stderr.startswith(f"surfopt: error: {tmp_path / 'z.npy'}: ")


def test_the_python_api_refuses_infinite_squared_errors_up_front():
    import surfopt

    s = surfopt.GridSurface.from_array(
        np.sign(np.random.default_rng(0).normal(size=(9, 9))) * 1e308
    )
    with pytest.raises(surfopt.ParameterError, match="float32"):
        surfopt.optimize(s, 10, method="greedy")


def test_largest_allowed_heights_still_convert(tmp_path):
    z = np.random.default_rng(1).normal(size=(12, 12)) * 1e30
    np.save(tmp_path / "z.npy", z)
    out = tmp_path / "o.ply"
    res = run("convert", tmp_path / "z.npy", "-o", out, "-n", 20, *GREEDY)
    assert res.exit_code == 0, res.output
    v = trimesh.load(out, process=False).vertices
    assert np.isfinite(v).all() and np.abs(v[:, 2]).max() == pytest.approx(
        np.abs(z).max(), rel=1e-6
    )


@pytest.mark.parametrize("shape", [(3000, 2), (1376, 40)])
def test_picture_of_a_tall_narrow_grid_is_bounded(tmp_path, shape):
    # issue 10 item 10: 22,792 pixels tall at 3000 x 2; 624 MB at 1376 x 40
    np.save(tmp_path / "t.npy", np.random.default_rng(2).normal(size=shape).cumsum(0))
    pic = tmp_path / "t.png"
    res = run(
        "convert", tmp_path / "t.npy", "-o", tmp_path / "t.ply", "-n", 40, "--picture", pic, *GREEDY
    )
    assert res.exit_code == 0, res.output
    H, W = iio.imread(pic).shape[:2]
    assert H <= 2000 and W <= 2000
    assert pic.stat().st_size < 5_000_000


@pytest.mark.parametrize(
    "name, args, message",
    [
        ("line.npy", ["-n", 5], "line.npy: its 20 valid points all lie on one line"),
        (
            "a.npy",
            ["--fraction", 1e-9],
            "a.npy: --fraction 1e-09 of its 1200 valid points gives n = 0, below the 4 hull "
            "points needed to cover the valid region (its convex hull); use --fraction 0.003 or "
            "more, or -n 4",
        ),
        (
            "a.npy",
            ["--fraction", 0.002],
            "a.npy: --fraction 0.002 of its 1200 valid points gives n = 2, below the 4 hull",
        ),
        ("a.npy", ["-n", 5000], "a.npy: n = 5000 exceeds the 1200 valid grid points"),
        ("a.npy", ["-n", 30, "--kind", "cylinder"], "a.npy: kind cylinder reads"),
        ("face.ply", ["-n", 30, "--kind", "range"], "face.ply: kind range reads"),
        ("a.npy", ["-n", 30, "--key", "z"], "a.npy: --key 'z' names an array of an .npz archive"),
    ],
)
def test_clear_messages_name_the_file(files, name, args, message):
    np.save(files / "line.npy", np.where(np.eye(20) > 0, 1.0, np.nan))
    out = files / "o.ply"
    res = run("convert", files / name, "-o", out, *args, *GREEDY)
    assert_fails_cleanly(res, message, files, out)


def test_summary_line_and_report_name_the_kind_used(files):
    out, rep = files / "o.ply", files / "o.json"
    res = run(
        "convert", files / "dem.png", "-o", out, "-n", 30, "--report", rep, "--method", "greedy"
    )
    assert res.exit_code == 0, res.output
    assert "(height input, greedy," in res.stderr
    assert json.loads(rep.read_text())["kind"] == "height"


@pytest.mark.parametrize(
    "args, why",
    [
        (["--method", "greedy"], "completed"),
        (["--method", "ega", "--max-evaluations", 40], "max_evaluations"),
    ],
)
def test_summary_line_says_why_the_run_stopped(files, args, why):
    out, rep = files / "o.ply", files / "o.json"
    res = run("convert", files / "a.npy", "-o", out, "-n", 30, "--report", rep, *args)
    assert res.exit_code == 0, res.output
    assert json.loads(rep.read_text())["stopped_by"] == why
    (line,) = [ln for ln in res.stderr.splitlines() if ln.startswith(f"{out}:")]
    assert line.endswith(f" s, {why})"), line


def test_convert_evaluates_the_selection_once(files, monkeypatch):
    """The report's SSE and triangles are the Result's; one evaluation serves the report's
    max error and the picture's error map."""
    from surfopt.evaluation import eq1
    from surfopt.workflows.convert import ConvertOptions, convert

    calls = []
    real = eq1.evaluate

    def counting(*a, **k):
        calls.append(k.get("error_map", False))
        return real(*a, **k)

    monkeypatch.setattr(eq1, "evaluate", counting)
    rep = convert(
        files / "a.npy",
        files / "o.ply",
        ConvertOptions(n=30, method="greedy"),
        report_path=files / "o.json",
        picture_path=files / "o.png",
    )
    assert calls == [True]
    assert rep["sse"] == pytest.approx(eq1.sse(_surface(files / "a.npy"), rep["vertices_rc"]))


def _surface(path):
    from surfopt.io import read_surface

    return read_surface(path)
