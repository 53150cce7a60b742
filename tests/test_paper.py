"""The paper's experiments runner and ``surfopt paper``: data, files, shapes, determinism."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import surfopt
from conftest import load_data_gen
from surfopt.cli import cli
from surfopt.exceptions import ParameterError
from surfopt.workflows import paper

ROOT = Path(__file__).resolve().parents[1]


def strip_timing(results):
    return {
        m: [{k: v for k, v in r.items() if k != "seconds"} for r in runs]
        for m, runs in results.items()
    }


# ------------------------------------------------------------------------ data
def test_matching_target_is_the_seeded_one():
    opt = paper.matching_target()
    assert opt.shape == (16, 16) and opt.dtype == bool and opt.sum() == 34
    np.testing.assert_array_equal(opt, load_data_gen("paper_data").matching_target())


def test_function_surface():
    s = paper.function_surface()
    assert s.shape == (30, 30) and s.valid.all()
    t = np.linspace(-2.5, 2.5, 30)
    r, c = 7, 21  # row = y index, col = x index
    assert s.z[r, c] == pytest.approx(-0.5 * t[c] * np.exp(-(t[c] ** 2 + t[r] ** 2)))
    assert s.z.max() == pytest.approx(0.2109, abs=1e-4) and s.z.min() == pytest.approx(
        -0.2109, abs=1e-4
    )
    # ridge at negative x (left columns), valley at positive x
    assert (
        np.unravel_index(s.z.argmax(), s.shape)[1] < 15 < np.unravel_index(s.z.argmin(), s.shape)[1]
    )


def test_face_surface_data():
    s = paper.face_surface()
    assert s.shape == (40, 40) and s.valid.all() and np.isfinite(s.z).all()
    assert s.z.min() == 0 and 40 < s.z.max() < 120  # mm of relief of a face
    # Below the eyes (rows 16-32) the highest point of each row is the nose ridge, mid-window,
    # standing out from the cheeks on both sides.
    for r in range(16, 33):
        c = int(s.z[r].argmax())
        assert 12 <= c <= 24
        assert s.z[r, c] > s.z[r, c - 6] + 3 and s.z[r, c] > s.z[r, c + 6] + 3


@pytest.mark.slow
def test_face_grid_regenerates_from_the_scan():
    pytest.importorskip("pymeshlab")
    np.testing.assert_allclose(
        load_data_gen("paper_data").face_grid(), paper.face_surface().z, atol=1e-9
    )


def test_experiments():
    assert [paper.experiment(e).n for e in paper.EXPERIMENTS] == [34, 160, 200]
    with pytest.raises(ParameterError):
        paper.experiment("nope")


# ------------------------------------------------------------------------ runs
def check_results(results, seeds, budget):
    assert set(results) == {"ega", "fga"}
    for runs in results.values():
        assert [r["seed"] for r in runs] == list(range(seeds))
        for r in runs:
            h = np.asarray(r["history"])
            assert h.shape[1] == 2 and h[-1, 0] == budget
            assert (np.diff(h[:, 0]) >= 0).all() and (np.diff(h[:, 1]) <= 0).all()
            assert r["best_sse"] == h[-1, 1]
            # generation 0 (initial population + Step 2) may not finish on a tiny budget
            assert len(r["best_per_generation"]) in (r["generations"] + 1, 0)


def test_cli_matching_tiny(tmp_path):
    out = tmp_path / "m"
    res = CliRunner().invoke(
        cli, ["paper", "matching", "--seeds", "2", "--evaluations", "2000", "-o", str(out), "-q"]
    )
    assert res.exit_code == 0, res.output
    results = json.loads((out / "results.json").read_text())
    check_results(results, 2, 2000)
    opt = paper.matching_target()
    for r in results["ega"] + results["fga"]:
        v = np.asarray(r["vertices_rc"])
        mask = np.zeros_like(opt)
        mask[v[:, 0], v[:, 1]] = True
        assert mask.sum() == 34 and np.count_nonzero(mask != opt) == r["best_sse"]
    for name in ("convergence.png", "points.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "EGA" in (out / "summary.md").read_text()
    # the same seeds give the same runs
    again = paper.run("matching", tmp_path / "m2", seeds=2, evaluations=2000, figures=False)
    assert strip_timing(again) == strip_timing(results)


def test_function_and_face_tiny(tmp_path):
    opts = {"ega": {"npop": 16}, "fga": {"npop": 16}}
    for name in ("function", "face"):
        seeds = 2 if name == "function" else 1  # the figures are drawn once, for the face
        results = paper.run(
            name,
            tmp_path / name,
            seeds=seeds,
            evaluations=150,
            options=opts,
            figures=name == "face",
        )
        check_results(results, seeds, 150)
        exp = paper.experiment(name)
        for r in results["ega"] + results["fga"]:
            v = np.asarray(r["vertices_rc"])
            assert len(v) == exp.n
            assert r["best_sse"] == pytest.approx(surfopt.sse(exp.surface, v))
            assert {(0, 0), (0, exp.shape[1] - 1)} <= {tuple(p) for p in v}
        pictures = ("convergence.png", "points.png", "surface.png") if name == "face" else ()
        for f in ("results.json", "summary.md") + pictures:
            assert (tmp_path / name / f).stat().st_size > 0
    section = paper.write_readme_section(tmp_path)
    text = section.read_text()
    assert "(b)" in text and "(c)" in text and "function/convergence.png" in text


def test_workers_give_the_same_runs(tmp_path):
    one = paper.run("matching", tmp_path / "a", seeds=2, evaluations=300, figures=False)
    two = paper.run("matching", tmp_path / "b", seeds=2, evaluations=300, workers=2, figures=False)
    assert strip_timing(one) == strip_timing(two)


@pytest.mark.parametrize(
    "args",
    [["--seeds", "0"], ["--evaluations", "0"], ["--methods", "ega,xyz"], ["--workers", "0"]],
)
def test_cli_bad_input(tmp_path, args):
    out = tmp_path / "bad"
    res = CliRunner().invoke(cli, ["paper", "matching", *args, "-o", str(out), "-q"])
    assert res.exit_code != 0
    assert "Traceback" not in res.output
    assert not (out / "results.json").exists()
