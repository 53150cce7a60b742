"""The command line, end to end: files written, reopened and checked; bad input, one line."""

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from conftest import assert_fails_cleanly
from conftest import run_cli as run
from naive import matplotlib_sse


def test_convert_jacksboro_png_ply_obj_report(jacksboro_png, jacksboro, tmp_path):
    """The foundation's done-when: 1000 vertices, an independent evaluator reproduces the SSE."""
    rep = tmp_path / "r.json"
    # The default method (ega) with a short budget: the contract is about what gets written.
    budget = ("--max-evaluations", 20_000)
    res = run(
        "convert",
        jacksboro_png,
        "-o",
        tmp_path / "m.ply",
        "-n",
        1000,
        "--report",
        rep,
        "-q",
        *budget,
    )
    assert res.exit_code == 0, res.output
    res = run("convert", jacksboro_png, "-o", tmp_path / "m.obj", "-n", 1000, "-q", *budget)
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    for key in (
        "surfopt_version input kind grid_shape valid_points method seed n_vertices sse rmse "
        "max_error seconds evaluations vertices_rc triangles history"
    ).split():
        assert key in report, key
    v = np.array(report["vertices_rc"])
    tris = np.array(report["triangles"])
    assert report["n_vertices"] == len(v) == 1000 and report["grid_shape"] == [344, 403]
    ply = trimesh.load(tmp_path / "m.ply", process=False)
    assert len(ply.vertices) == 1000
    obj_vertices = [
        ln for ln in (tmp_path / "m.obj").read_text().splitlines() if ln.startswith("v ")
    ]
    assert len(obj_vertices) == 1000
    # Exported vertex k is vertices_rc[k] in world coordinates (x = col, y = -row, z = height).
    np.testing.assert_allclose(ply.vertices[:, 0], v[:, 1])
    np.testing.assert_allclose(ply.vertices[:, 1], -v[:, 0])
    np.testing.assert_allclose(ply.vertices[:, 2], jacksboro[v[:, 0], v[:, 1]])
    z = jacksboro.astype(float)
    sse, max_abs, uncovered = matplotlib_sse(z, np.ones(z.shape, bool), v, tris)
    assert uncovered == 0
    assert report["sse"] == pytest.approx(sse, rel=1e-6)
    assert report["max_error"] == pytest.approx(max_abs, rel=1e-6)
    assert report["rmse"] == pytest.approx(np.sqrt(sse / z.size), rel=1e-6)
    assert report["valid_points"] == z.size
    assert report["method"] == "ega" and report["evaluations"] <= 20_000
    # Same seed and budget, same mesh: the OBJ run chose the same vertices.
    obj_xyz = np.array([[float(t) for t in ln.split()[1:4]] for ln in obj_vertices])
    np.testing.assert_allclose(obj_xyz, ply.vertices, rtol=1e-6)


def test_fraction_picture_ascii(tmp_path):
    rng = np.random.default_rng(0)
    np.save(tmp_path / "s.npy", rng.normal(size=(30, 40)).cumsum(0))
    res = run(
        "convert",
        tmp_path / "s.npy",
        "-o",
        tmp_path / "s.ply",
        "--fraction",
        0.05,
        "--picture",
        tmp_path / "s.png",
        "--ascii",
        "--method",
        "uniform",
        "--report",
        tmp_path / "s.json",
    )
    assert res.exit_code == 0, res.output
    assert (tmp_path / "s.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "s.ply").read_bytes().startswith(b"ply\nformat ascii")
    assert json.loads((tmp_path / "s.json").read_text())["n_vertices"] == 60
    assert "s.ply: 60 vertices" in res.stderr


def test_same_seed_same_mesh(tmp_path):
    rng = np.random.default_rng(1)
    np.save(tmp_path / "s.npy", rng.normal(size=(25, 25)))
    outs = []
    for i in range(2):
        res = run(
            "convert",
            tmp_path / "s.npy",
            "-o",
            tmp_path / f"{i}.ply",
            "-n",
            50,
            "--method",
            "random",
            "--seed",
            7,
            "-q",
        )
        assert res.exit_code == 0
        outs.append((tmp_path / f"{i}.ply").read_bytes())
    assert outs[0] == outs[1]


def bad_cases(tmp_path):
    good = tmp_path / "good.npy"
    np.save(good, np.random.default_rng(0).normal(size=(10, 10)))
    (tmp_path / "junk.png").write_bytes(b"not a png")
    (tmp_path / "empty.png").write_bytes(b"")
    np.save(tmp_path / "one.npy", np.zeros((1, 1)))
    np.save(tmp_path / "flat.npy", np.zeros(5))
    np.save(tmp_path / "nan.npy", np.full((5, 5), np.nan))
    np.save(tmp_path / "inf.npy", np.full((5, 5), np.inf))
    (tmp_path / "folder").mkdir()
    out = tmp_path / "out.ply"
    return out, [
        (["convert", tmp_path / "missing.png", "-o", out, "-n", 10], "no such file"),
        (["convert", tmp_path / "folder", "-o", out, "-n", 10], "is a folder"),
        (["convert", tmp_path / "junk.png", "-o", out, "-n", 10], "cannot be read"),
        (["convert", tmp_path / "empty.png", "-o", out, "-n", 10], "is empty"),
        (["convert", tmp_path / "one.npy", "-o", out, "-n", 10], "at least 2x2"),
        (["convert", tmp_path / "flat.npy", "-o", out, "-n", 10], "2-D grid"),
        (["convert", tmp_path / "nan.npy", "-o", out, "-n", 10], "no finite values"),
        (["convert", tmp_path / "inf.npy", "-o", out, "-n", 10], "no finite values"),
        (["convert", good, "-o", out, "-n", 101], "exceeds the 100 valid"),
        (["convert", good, "-o", out, "-n", 2], "at least 3"),
        (["convert", good, "-o", out, "-n", "many"], "not a valid integer"),
        (["convert", good, "-o", out], "exactly one of -n"),
        (["convert", good, "-o", tmp_path / "nowhere" / "out.ply", "-n", 10], "does not exist"),
        (["convert", good, "-o", tmp_path / "out.xyz", "-n", 10], "unsupported output type"),
        (["convert", good, "-o", out, "-n", 10, "--method", "magic"], "unknown method"),
        (["convert", good, "-o", out, "--fraction", 2.0], "--fraction"),
    ]


def test_bad_input_one_line_no_output(tmp_path):
    out, cases = bad_cases(tmp_path)
    for args, message in cases:
        assert_fails_cleanly(run(*args), message, tmp_path, out, tmp_path / "out.xyz")


def test_unwritable_folder(tmp_path, monkeypatch):
    # Sessions and CI run as root, for whom permission bits do not bite; a read-only folder is
    # what os.access reports for a read-only mount, so that is what is simulated.
    import os

    np.save(tmp_path / "good.npy", np.zeros((5, 5)))
    ro = tmp_path / "ro"
    ro.mkdir()
    real = os.access
    monkeypatch.setattr(
        os, "access", lambda p, m: False if str(p) == str(ro) and m == os.W_OK else real(p, m)
    )
    res = run("convert", tmp_path / "good.npy", "-o", ro / "o.ply", "-n", 5, "--method", "uniform")
    assert res.exit_code == 1
    assert (
        res.stderr.strip()
        == f"surfopt: error: {ro / 'o.ply'}: cannot be written: folder {ro} is not writable"
    )
    assert not list(ro.iterdir())


def test_console_script_exit_code_and_debug(tmp_path):
    exe = [sys.executable, "-m", "surfopt"]
    bad = subprocess.run(
        [*exe, "convert", str(tmp_path / "nope.png"), "-o", str(tmp_path / "o.ply"), "-n", "5"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 1
    assert bad.stderr.strip() == f"surfopt: error: {tmp_path / 'nope.png'}: no such file"
    dbg = subprocess.run(
        [
            *exe,
            "convert",
            str(tmp_path / "nope.png"),
            "-o",
            str(tmp_path / "o.ply"),
            "-n",
            "5",
            "--debug",
        ],
        capture_output=True,
        text=True,
    )
    assert dbg.returncode != 0 and "Traceback" in dbg.stderr


def test_methods_lists_the_registry():
    res = run("methods")
    assert res.exit_code == 0
    assert "uniform" in res.output and "random" in res.output and "(default)" in res.output


def test_tiles_out_alone_writes_only_the_tiles(tmp_path):
    """``--tiles-out`` without ``-o``: the tiles are the conversion's only output."""
    z = np.add.outer(np.sin(np.arange(120) / 9.0), np.cos(np.arange(130) / 7.0))
    np.save(tmp_path / "d.npy", z)
    res = run("convert", tmp_path / "d.npy", "--tiles-out", tmp_path / "t", "-n", 200,
              "--method", "greedy", "--tiles", "on", "--tile-size", 64, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    plys = sorted((tmp_path / "t").glob("*.ply"))
    assert len(plys) >= 2  # tiles share borders: more than the 2 × 2 a naive split gives
    assert all(len(trimesh.load(p, process=False).faces) > 0 for p in plys)


def test_a_png_that_is_not_an_image_says_why(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_text("not an image")
    res = run("convert", bad, "-o", tmp_path / "o.ply", "-n", 50)
    assert_fails_cleanly(res, "bad.png: cannot be read as a PNG file (cannot identify image file)",
                         tmp_path, tmp_path / "o.ply")  # fmt: skip


def test_workers_with_the_paper_preset_is_refused_by_name(tmp_path):
    np.save(tmp_path / "d.npy", np.add.outer(np.arange(30.0), np.arange(30.0) ** 1.5))
    res = run("convert", tmp_path / "d.npy", "-o", tmp_path / "o.ply", "-n", 40,
              "--preset", "paper", "--workers", 2, "--max-evaluations", 500)  # fmt: skip
    assert_fails_cleanly(res, "--workers applies to the default search", tmp_path,
                         tmp_path / "o.ply")  # fmt: skip
