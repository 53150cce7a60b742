"""The README's "What surfopt guarantees" promises, one test per way they were found broken.

Each refusal is checked as a user meets it: a non-zero exit, one stderr line naming the file or
option and the problem, no traceback, no output (not even a temporary), and no optimizer run
(``no_work`` fails the test if one starts).
"""

import json

import numpy as np
import pytest

from conftest import assert_fails_cleanly
from conftest import run_cli as run


@pytest.fixture
def no_work(monkeypatch):
    """Fail if a conversion reaches its optimizer: the refusals must come before any work."""
    import surfopt.workflows.convert as wc

    def started(*args, **kwargs):
        raise AssertionError("the optimizer was started")

    monkeypatch.setattr(wc, "run_method", started)


@pytest.fixture
def dem(tmp_path):
    """A 30 x 40 height grid with a few no-data holes."""
    rng = np.random.default_rng(0)
    z = rng.normal(size=(30, 40)).cumsum(0).cumsum(1) / 10
    z[5, 7] = z[20, 30] = np.nan
    path = tmp_path / "dem.npy"
    np.save(path, z)
    return path


def test_promise_picture_does_not_overwrite_texture(tmp_path, dem, no_work):
    import imageio.v3 as iio

    rgb = tmp_path / "rgb.png"
    iio.imwrite(rgb, np.zeros((30, 40, 3), np.uint8))
    out = tmp_path / "o.obj"
    res = run("convert", dem, "-o", out, "-n", 20, "--color", rgb, "--picture", tmp_path / "o.png")
    never = [out, tmp_path / "o.mtl", tmp_path / "o.png"]
    msg = f"o.png: --picture would overwrite the texture of {out} ({tmp_path / 'o.png'})"
    assert_fails_cleanly(res, msg, tmp_path, *never)


def test_promise_solid_base_that_does_not_fit_is_refused_before_work(tmp_path, dem, no_work):
    for ext in ("ply", "stl"):
        out = tmp_path / f"o.{ext}"
        res = run("convert", dem, "-o", out, "-n", 20, "--solid", "1e39")
        assert_fails_cleanly(res, "dem.npy: --solid 1e+39 puts the base at z = ", tmp_path, out)
        assert "does not fit the float32" in res.stderr and "Warning" not in res.output


def test_promise_unrepresentable_spacing_is_refused(tmp_path, dem, no_work):
    out = tmp_path / "o.ply"
    res = run("convert", dem, "-o", out, "-n", 20, "--spacing", "1e-320")
    assert_fails_cleanly(res, "dem.npy: a grid spacing of 1e-320 rounds to 0", tmp_path, out)
    res = run("convert", dem, "-o", out, "-n", 20, "--spacing", "1e-320,1")
    assert_fails_cleanly(res, "rounds to 0", tmp_path, out)


def test_promise_fortran_order_input_is_read_c_contiguous(tmp_path):
    """A Fortran-ordered array is made row-major at import: the kernels read rows, and a
    column-major grid made a 2-s time limit take 15-38 s (and 250 x fewer evaluations)."""
    from surfopt import read_surface
    from surfopt.grid import GridSurface

    z = np.asfortranarray(np.random.default_rng(1).normal(size=(40, 30)))
    np.save(tmp_path / "f.npy", z)
    s = read_surface(tmp_path / "f.npy")
    assert s.z.flags.c_contiguous and s.valid.flags.c_contiguous
    assert np.array_equal(s.z, z)
    direct = GridSurface(np.asfortranarray(z), np.asfortranarray(np.ones(z.shape, bool)))
    assert direct.z.flags.c_contiguous and direct.valid.flags.c_contiguous
    assert GridSurface.from_array(z[:, ::2]).z.flags.c_contiguous


def test_promise_fortran_order_input_honours_the_time_limit(tmp_path):
    z = np.asfortranarray(np.random.default_rng(1).normal(size=(40, 30)).cumsum(0))
    np.save(tmp_path / "f.npy", z)
    rep = tmp_path / "r.json"
    res = run("convert", tmp_path / "f.npy", "-o", tmp_path / "o.ply", "-n", 100,
              "--time-limit", 1, "--report", rep, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    # The broken cap ran 8-19x over (15.7-37.7 s for 2 s); the slack is for a loaded machine.
    assert report["seconds_total"] < 4.0, report["seconds_total"]


@pytest.mark.parametrize(
    "args, message",
    [
        (["--fraction", "0"], "--fraction must be in (0, 1], got 0"),
        (["--fraction", "1.5"], "--fraction must be in (0, 1], got 1.5"),
        (["--fraction", "nan"], "--fraction must be in (0, 1], got nan"),
        (["--fraction", "-0.1"], "--fraction must be in (0, 1], got -0.1"),
        (["-n", "20", "--fraction", "0.1"], "give exactly one of -n N or --fraction F, not both"),
    ],
)
def test_promise_fraction_messages_are_clear(tmp_path, dem, no_work, args, message):
    out = tmp_path / "o.ply"
    res = run("convert", dem, "-o", out, *args)
    assert_fails_cleanly(res, message, tmp_path, out)
    assert "gives" not in res.stderr  # not dressed up as a budget the surface cannot meet


def test_promise_infinite_heights_are_refused(tmp_path, no_work):
    import tifffile

    from surfopt import read_surface

    z = np.arange(1200, dtype=float).reshape(30, 40)
    z[3, 4] = np.inf
    np.save(tmp_path / "inf.npy", z)
    out = tmp_path / "o.ply"
    res = run("convert", tmp_path / "inf.npy", "-o", out, "-n", 20)
    msg = "inf.npy: holds 1 infinite height (the first inf at row 3, column 4); heights must be"
    assert_fails_cleanly(res, msg, tmp_path, out)
    z[7, 8] = -np.inf
    np.save(tmp_path / "both.npy", z)
    tifffile.imwrite(tmp_path / "both.tif", z.astype(np.float32))
    for name in ("both.npy", "both.tif"):
        res = run("convert", tmp_path / name, "-o", out, "-n", 20)
        assert_fails_cleanly(res, f"{name}: holds 2 infinite heights", tmp_path, out)
    # Saying so makes inf no data; a range image's no-data rule names ±inf already.
    assert read_surface(tmp_path / "inf.npy", invalid_value=np.inf).n_valid == 1199
    # (the range image also drops z[0, 0] = 0: a depth at or below 0 is no surface)
    assert read_surface(tmp_path / "both.npy", kind="range").n_valid == 1197


def test_promise_geographic_target_crs_is_refused(tmp_path, no_work):
    import rasterio
    from rasterio.transform import from_origin

    z = np.random.default_rng(2).normal(size=(30, 40)).cumsum(0).astype(np.float32) + 100
    path = tmp_path / "utm.tif"
    with rasterio.open(path, "w", driver="GTiff", height=30, width=40, count=1,
                       dtype="float32", crs="EPSG:32633",
                       transform=from_origin(500000, 5000000, 30, 30)) as ds:  # fmt: skip
        ds.write(z, 1)
    out = tmp_path / "o.ply"
    res = run("convert", path, "--to-crs", "EPSG:4326", "-o", out, "-n", 20)
    assert_fails_cleanly(res, "utm.tif: --to-crs EPSG:4326 is a geographic CRS", tmp_path, out)
    assert "--allow-geographic" in res.stderr
    from surfopt import read_surface

    s = read_surface(path, to_crs="EPSG:4326", allow_geographic=True)
    assert s.crs.geographic and s.crs.epsg == 4326


def test_promise_sse_refuses_points_that_leave_valid_points_uncovered():
    import surfopt
    from surfopt.exceptions import ParameterError
    from surfopt.grid import GridSurface
    from surfopt.optimize.problem import hull_points

    rng = np.random.default_rng(3)
    z = rng.normal(size=(30, 40))
    z[rng.random(z.shape) < 0.01] = np.nan
    z[0, 0] = np.nan  # the hull is no longer the four corners
    s = GridSurface.from_array(z)
    with pytest.raises(ParameterError, match=r"leaves \d+ of the \d+ valid grid points uncovered"):
        surfopt.sse(s, [[1, 0], [1, 5], [6, 0]])
    corners = hull_points(s.valid)
    v = np.unique(np.concatenate([corners, [[10, 10], [20, 30]]]), axis=0)
    ev = surfopt.evaluate(s, v)
    assert ev.uncovered == 0 and surfopt.sse(s, v) == pytest.approx(ev.sse)
    # Missing one hull corner leaves at least that corner uncovered: refused too.
    with pytest.raises(ParameterError, match="uncovered"):
        surfopt.sse(s, v[1:])


def test_promise_compare_leaves_no_folder_on_failure(tmp_path, dem, monkeypatch):
    import importlib

    from surfopt.export.files import WriteError

    ex = importlib.import_module(
        "surfopt.export"
    )  # the package (surfopt.export is also a function)

    def full(files, inputs=()):
        raise WriteError(next(iter(files)), "cannot be written: No space left on device")

    monkeypatch.setattr(ex, "write_outputs", full)
    out = tmp_path / "cmp"
    res = run("compare", dem, "-o", out, "-n", 20, "--methods", "uniform", "--no-pictures", "-q")
    assert_fails_cleanly(res, "No space left on device", tmp_path, out)
    existing = tmp_path / "kept"
    existing.mkdir()
    res = run("compare", dem, "-o", existing, "-n", 20, "--methods", "uniform", "--no-pictures")
    assert res.exit_code != 0 and existing.is_dir()  # a folder the user made stays


@pytest.mark.parametrize("limit", ["0", "-1", "nan", "-inf"])
def test_promise_time_limit_zero_or_less_is_refused(tmp_path, dem, no_work, limit):
    out = tmp_path / "o.ply"
    msg = "--time-limit must be a positive number of seconds"
    res = run("convert", dem, "-o", out, "-n", 20, "--time-limit", limit)
    assert_fails_cleanly(res, msg, tmp_path, out)
    res = run("compare", dem, "-o", tmp_path / "cmp", "-n", 20, "--time-limit", limit)
    assert_fails_cleanly(res, msg, tmp_path, tmp_path / "cmp")
    res = run("convert", dem, "-o", out, "-n", 20, "--max-evaluations", 0)
    assert_fails_cleanly(res, "--max-evaluations must be at least 1", tmp_path, out)


def test_promise_empty_mesh_is_refused(tmp_path):
    z = np.where(np.add.outer(np.arange(8), np.arange(10)) % 2 == 0, 1.0, np.nan)
    np.save(tmp_path / "checker.npy", z)
    out = tmp_path / "o.ply"
    res = run("convert", tmp_path / "checker.npy", "-o", out, "-n", 20, "--method", "uniform")
    assert_fails_cleanly(res, "checker.npy: all ", tmp_path, out)
    assert "so the mesh file would have 0 faces; raise --max-nodata" in res.stderr
    res = run("convert", tmp_path / "checker.npy", "-o", out, "-n", 20, "--method", "uniform",
              "--solid", 1)  # fmt: skip
    assert_fails_cleanly(res, "would have 0 faces", tmp_path, out)
    res = run("convert", tmp_path / "checker.npy", "-o", out, "-n", 20, "--method", "uniform",
              "--max-nodata", 1, "-q")  # fmt: skip
    assert res.exit_code == 0, res.output


def test_promise_default_workers_do_not_depend_on_the_core_count(monkeypatch):
    import os

    from surfopt.optimize.ega import workers

    for cores in (1, 2, 16):
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid, n=cores: set(range(n)))
        monkeypatch.setattr(os, "cpu_count", lambda n=cores: n)
        assert workers.default_workers() == workers.DEFAULT_WORKERS == 2


def test_promise_same_command_same_mesh_whatever_the_cores(tmp_path, dem, monkeypatch):
    """The default run is the ``--workers 2`` run, on a machine of any size."""
    import os

    reports = []
    for cores, extra in ((16, ()), (1, ()), (1, ("--workers", 2))):
        monkeypatch.setattr(os, "sched_getaffinity", lambda pid, n=cores: set(range(n)))
        rep = tmp_path / f"r{len(reports)}.json"
        res = run("convert", dem, "-o", tmp_path / "o.ply", "-n", 60, "--max-evaluations",
                  20000, "--report", rep, "-q", *extra)  # fmt: skip
        assert res.exit_code == 0, res.output
        reports.append(json.loads(rep.read_text()))
    assert all(r["info"]["workers"] == 2 for r in reports)
    assert reports[0]["vertices_rc"] == reports[1]["vertices_rc"] == reports[2]["vertices_rc"]
