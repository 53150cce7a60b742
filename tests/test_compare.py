"""``surfopt compare`` and ``convert --baselines``: files reopened, figures re-measured."""

import csv
import json

import numpy as np
import pytest

import surfopt
from conftest import run_cli as run
from surfopt import GridSurface, ParameterError
from surfopt.baselines import decimators as external
from surfopt.evaluation.meshscore import score_mesh
from surfopt.workflows import compare as cmp

PNG = b"\x89PNG\r\n\x1a\n"


def smooth(H=30, W=36, holes=False, seed=0):
    rng = np.random.default_rng(seed)
    rr, cc = np.mgrid[0:H, 0:W].astype(float)
    z = 4 * np.sin(rr / 5.0) * np.cos(cc / 6.0) + 0.1 * rng.normal(size=(H, W))
    if holes:
        z[8:12, 10:20] = np.nan
    return z


def test_compare_scores_every_method_alike():
    s = GridSurface.from_array(smooth(holes=True))
    n = 70
    runs = cmp.compare(s, n, ["greedy", "uniform", "pydelatin", "open3d", "fast-simplification"])
    by = {r.method: r for r in runs}
    assert list(by) == ["greedy", "uniform", "pydelatin", "open3d", "fast-simplification"]
    for name in ("greedy", "uniform", "pydelatin"):
        r = by[name]
        assert r.ok and r.score.n_vertices == n
        # re-measured independently: the registry's own Eq. (1) on the same selection
        res = surfopt.optimize(s, n, method=name)
        assert r.score.sse == pytest.approx(res.sse, rel=1e-12)
        assert (r.score.gaps, r.score.folds, r.score.overlaps) == (0, 0, 0)
    for name in ("open3d", "fast-simplification"):
        r = by[name]
        if external.available(name):
            assert r.status == "skipped"
            continue
        assert r.ok, r.message
        assert abs(r.score.n_vertices - n) <= 0.01 * n
        again = score_mesh(s, r.vertices, r.triangles)
        assert again.sse == r.score.sse
        assert r.info["calibration_seconds"] >= r.seconds > 0
    rows = cmp.table_rows(runs)
    best = min(r["sse"] for r in rows)
    assert min(r["sse_vs_best"] for r in rows) == 1.0
    for r in rows:
        assert r["sse_vs_best"] == pytest.approx(r["sse"] / best)


def test_a_failing_method_is_a_row_not_the_end(monkeypatch):
    s = GridSurface.from_array(smooth(20, 24))

    def broken(vertices, triangles, target):
        raise RuntimeError("simulated crash")

    monkeypatch.setitem(external.DECIMATORS, "open3d", broken)
    runs = cmp.compare(s, 30, ["open3d", "uniform"])
    by = {r.method: r for r in runs}
    assert by["open3d"].status == "failed" and "simulated crash" in by["open3d"].message
    assert by["uniform"].ok
    md = cmp.markdown_report(s, runs, input_name="x")
    assert "simulated crash" in md


def test_unknown_method_and_bad_sweep_are_parameter_errors():
    with pytest.raises(ParameterError, match="--methods: unknown method 'hmm'"):
        cmp.parse_methods("greedy,hmm")
    with pytest.raises(ParameterError, match="--sweep"):
        cmp.parse_fractions("0.01,2")
    with pytest.raises(ParameterError, match="--sweep"):
        cmp.parse_fractions("0.01,x")
    assert cmp.parse_fractions("0.02, 0.005,0.02") == [0.005, 0.02]


def test_cli_compare_writes_tables_and_pictures(tmp_path):
    z = smooth(28, 34, holes=True, seed=3)
    np.save(tmp_path / "s.npy", z)
    out = tmp_path / "cmp"
    res = run(
        "compare", tmp_path / "s.npy", "-o", out, "-n", 60,
        "--methods", "greedy,uniform,random,open3d,fast-simplification",
        "--sweep", "0.03,0.08", "--seed", 3, "-q",
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    for name in ("compare.md", "compare.csv", "meshes.png", "errors.png", "sweep.png", "sweep.csv"):
        assert (out / name).is_file(), name
    for name in ("meshes.png", "errors.png", "sweep.png"):
        assert (out / name).read_bytes()[:8] == PNG
    rows = list(csv.DictReader((out / "compare.csv").open()))
    assert [r["method"] for r in rows] == [
        "greedy",
        "uniform",
        "random",
        "open3d",
        "fast-simplification",
    ]
    s = GridSurface.from_array(z)
    for r in rows[:3]:
        assert r["status"] == "ok" and int(r["vertices"]) == 60 and int(r["gaps"]) == 0
        res_m = surfopt.optimize(s, 60, method=r["method"], seed=3)
        assert float(r["sse"]) == pytest.approx(res_m.sse, rel=1e-9)
        assert float(r["rmse"]) == pytest.approx(np.sqrt(res_m.sse / s.n_valid), rel=1e-9)
    for r in rows[3:]:
        if r["status"] == "ok":
            assert abs(int(r["vertices"]) - 60) <= 0.6
    md = (out / "compare.md").read_text()
    assert "| method | SSE |" in md and "![errors](errors.png)" in md
    sweep = list(csv.DictReader((out / "sweep.csv").open()))
    n_valid = int(np.isfinite(z).sum())
    assert {int(r["n_requested"]) for r in sweep} == {round(0.03 * n_valid), round(0.08 * n_valid)}
    assert len(sweep) == 2 * 5


@pytest.mark.parametrize(
    "args, word",
    [
        (["-n", 10, "--fraction", 0.1], "exactly one"),
        (["--fraction", 2.0], "--fraction"),
        (["-n", 10, "--methods", "greedy,nope"], "unknown method"),
        (["-n", 10, "--sweep", "0,0.1"], "--sweep"),
        (["-n", 10, "--decimator-z-scale", "-1"], "z_scale"),
        (["-n", 100000], "exceeds"),
    ],
)
def test_cli_compare_bad_input_one_line_no_files(tmp_path, args, word):
    np.save(tmp_path / "s.npy", smooth(12, 12))
    out = tmp_path / "cmp"
    res = run("compare", tmp_path / "s.npy", "-o", out, "--methods", "uniform", *args)
    assert res.exit_code != 0
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0] and "Traceback" not in res.output
    assert not out.exists() or not any(out.iterdir())


def test_cli_compare_output_is_a_file(tmp_path):
    np.save(tmp_path / "s.npy", smooth(12, 12))
    (tmp_path / "f").write_text("x")
    res = run("compare", tmp_path / "s.npy", "-o", tmp_path / "f", "-n", 10, "--methods", "uniform")
    assert res.exit_code != 0 and "not a folder" in res.stderr
    assert (tmp_path / "f").read_text() == "x"


def test_convert_baselines_report_section(tmp_path):
    z = smooth(26, 30, seed=5)
    np.save(tmp_path / "s.npy", z)
    rep = tmp_path / "r.json"
    res = run("convert", tmp_path / "s.npy", "-o", tmp_path / "m.ply", "-n", 50,
              "--method", "uniform", "--report", rep, "--baselines", "-q")  # fmt: skip
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    b = report["baselines"]
    assert b["n"] == 50 and b["ours"]["method"] == "uniform"
    assert b["ours"]["sse"] == pytest.approx(report["sse"], rel=1e-12)
    assert set(b["methods"]) == {"fast-simplification", "greedy", "pydelatin"}
    s = GridSurface.from_array(z)
    g = b["methods"]["greedy"]
    assert g["status"] == "ok" and g["vertices"] == 50
    assert g["sse"] == pytest.approx(surfopt.optimize(s, 50, method="greedy").sse, rel=1e-12)
    for m in b["methods"].values():
        if m["status"] == "ok":
            assert m["ours_over_theirs_sse"] == pytest.approx(report["sse"] / m["sse"], rel=1e-12)
    # our own method is not compared with itself
    res = run("convert", tmp_path / "s.npy", "-o", tmp_path / "m.ply", "-n", 50,
              "--method", "greedy", "--report", rep, "--baselines", "-q")  # fmt: skip
    assert res.exit_code == 0
    assert set(json.loads(rep.read_text())["baselines"]["methods"]) == {
        "fast-simplification",
        "pydelatin",
    }


def test_jacksboro_crop_smoke(jacksboro, tmp_path):
    """Real data: a 90 x 110 crop at 1 % of its points, every method accounted for."""
    s = GridSurface.from_array(jacksboro[120:210, 150:260].astype(float))
    n = round(0.01 * s.n_valid)
    runs = cmp.compare(s, n, ["greedy", "pydelatin", "fast-simplification", "open3d", "uniform"])
    for r in runs:
        assert r.status in ("ok", "skipped", "failed"), r
        if r.method in ("greedy", "pydelatin", "uniform"):
            assert r.ok and r.score.n_vertices == n and r.score.gaps == 0
        elif r.ok:
            assert abs(r.score.n_vertices - n) <= max(1, 0.01 * n)
    by = {r.method: r for r in runs}
    # greedy insertion beats a regular sub-grid on real terrain
    assert by["greedy"].score.sse < by["uniform"].score.sse
    paths = cmp.write_outputs(tmp_path / "j", s, runs, input_name="jacksboro crop")
    assert {p.name for p in paths} == {"compare.md", "compare.csv", "meshes.png", "errors.png"}


def test_help_and_behaviour_agree_on_unknown_methods(tmp_path):
    # issue 10: the help promised unknown methods were skipped while they aborted the run
    help_text = " ".join(run("compare", "--help").output.split())
    assert "An unknown method name is an error before any work" in help_text
    np.save(tmp_path / "s.npy", smooth(12, 12))
    out = tmp_path / "cmp"
    res = run("compare", tmp_path / "s.npy", "-o", out, "-n", 10, "--methods", "uniform,nosuch")
    assert res.exit_code != 0 and res.stderr.count("\n") == 1
    assert "unknown method 'nosuch'" in res.stderr and "compare: uniform" not in res.stderr
    assert not out.exists()


def test_compare_never_overwrites_its_input(tmp_path):
    import imageio.v3 as iio

    z = (smooth(16, 16) * 1000 + 30000).astype(np.uint16)
    iio.imwrite(tmp_path / "errors.png", z)  # the name of one of compare's pictures
    before = (tmp_path / "errors.png").read_bytes()
    res = run("compare", tmp_path / "errors.png", "-o", tmp_path, "-n", 10, "--methods", "uniform")
    assert res.exit_code != 0 and res.stderr.count("\n") == 1
    assert "would overwrite the input" in res.stderr
    assert (tmp_path / "errors.png").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["errors.png"]


def test_compare_budget_errors_name_the_file(tmp_path):
    np.save(tmp_path / "s.npy", smooth(12, 12))
    res = run(
        "compare", tmp_path / "s.npy", "-o", tmp_path / "c", "-n", 1000, "--methods", "uniform"
    )
    assert res.stderr.strip() == (
        f"surfopt: error: {tmp_path / 's.npy'}: n = 1000 exceeds the 144 valid grid points"
    )
