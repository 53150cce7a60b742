"""``surfopt.convert`` is the ``convert`` command as a Python call: the same options give the
same files and report, and the shorthands (``--quality best``, ``--preset``, ``--workers``)
mean the same, decided by the library."""

import json

import numpy as np
import pytest

import surfopt
from conftest import run_cli as run

#: Report fields that measure time, not the conversion.
TIMES = {"seconds", "seconds_total", "history", "output", "tiles", "info"}


@pytest.fixture(scope="module")
def dem(tmp_path_factory):
    rng = np.random.default_rng(5)
    z = rng.normal(size=(90, 110)).cumsum(0).cumsum(1) / 20
    z[30:45, 20:50] = np.nan
    path = tmp_path_factory.mktemp("api") / "dem.npy"
    np.save(path, z)
    return path


CASES = [
    (["-n", 200, "--method", "greedy", "--z-scale", 2, "--origin", "auto", "--up", "y",
      "--max-nodata", 0, "--ascii"],
     dict(n=200, method="greedy", z_scale=2, origin="auto", up="y", max_nodata=0, ascii=True)),
    (["-n", 150, "--method", "ega", "--preset", "practical", "--max-evaluations", 300, "--workers",
      1, "--seed", 4],
     dict(n=150, method="ega", preset="practical", max_evaluations=300, workers=1, seed=4)),
    (["--fraction", 0.02, "--method", "greedy", "--tiles", "on", "--tile-size", 50,
      "--workers", 1],
     dict(fraction=0.02, method="greedy", tiles="on", tile_size=50, workers=1)),
]  # fmt: skip


@pytest.mark.parametrize("ext", [".ply", ".obj"])
@pytest.mark.parametrize(("flags", "keywords"), CASES)
def test_python_convert_writes_the_bytes_the_command_writes(dem, tmp_path, flags, keywords, ext):
    cli_out, py_out = tmp_path / f"cli{ext}", tmp_path / f"py{ext}"
    res = run("convert", dem, "-o", cli_out, "--report", tmp_path / "cli.json", "-q", *flags)
    assert res.exit_code == 0, res.output
    report = surfopt.convert(dem, py_out, report=tmp_path / "py.json", **keywords)
    assert py_out.read_bytes() == cli_out.read_bytes()
    cli_report = json.loads((tmp_path / "cli.json").read_text())
    assert set(report) == set(cli_report)
    for key in set(report) - TIMES:
        assert report[key] == cli_report[key], key
    assert json.loads((tmp_path / "py.json").read_text())["sse"] == report["sse"]


def test_shorthands_mean_the_same_from_the_command_and_from_python(dem, tmp_path, monkeypatch):
    import surfopt.workflows.convert as wc

    seen = []
    monkeypatch.setattr(wc, "convert", lambda *a, **k: seen.append((a[2], k["tiles"])) or {})
    monkeypatch.setattr("surfopt.cli.convert.summary_line", lambda report: "")
    flags = ["--quality", "best", "--preset", "practical", "--workers", 3, "-n", 50]
    assert run("convert", dem, "-o", tmp_path / "o.ply", *flags).exit_code == 0
    surfopt.convert(dem, tmp_path / "o.ply", quality="best", preset="practical", workers=3, n=50)
    (cli_opts, cli_tiles), (py_opts, py_tiles) = seen
    assert cli_opts == py_opts and cli_tiles == py_tiles
    assert py_opts.positions == "free" and py_opts.time_limit == 10.0
    assert py_opts.method_options == {"preset": "practical", "workers": 3}
    assert py_tiles.workers == 3


def test_the_library_refuses_a_preset_for_another_method():
    from surfopt.exceptions import ParameterError
    from surfopt.workflows.convert import ConvertOptions

    with pytest.raises(ParameterError, match="--preset applies to --method ega only"):
        ConvertOptions(n=10, method="greedy", preset="paper")
    assert ConvertOptions(n=10, method="greedy", workers=2).method_options == {}
    with pytest.raises(ParameterError, match="--preset paper runs the paper's EGA in one thread"):
        ConvertOptions(n=10, preset="paper", workers=2)
    best = ConvertOptions(n=10, quality="best", max_evaluations=5)
    assert best.positions == "free" and best.time_limit is None
