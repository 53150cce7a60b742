"""The options beyond the paper's model, end to end: optimize(), export, compare, CLI."""

import json

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import random_surface
from surfopt import GridSurface
from surfopt.evaluation.eq1 import evaluate
from surfopt.evaluation.meshscore import score_result
from surfopt.exceptions import ParameterError
from surfopt.optimize import optimize
from surfopt.optimize.refine import check_options
from surfopt.optimize.spec import parse_spec


@pytest.fixture(scope="module")
def surface():
    return GridSurface.from_array(random_surface(np.random.default_rng(7), 48, 56))


def test_parse_spec():
    assert parse_spec("greedy") == ("greedy", {})
    assert parse_spec("greedy+ddt+lsq") == ("greedy", {"triangulation": "ddt", "heights": "lsq"})
    assert parse_spec("greedy+lsq+loop=2.5") == ("greedy", {"heights": "lsq", "in_loop": 2.5})
    for bad in ("greedy+foo", "greedy+ddt=3", "+ddt", "greedy+loop=x"):
        with pytest.raises(ParameterError):
            parse_spec(bad)


def test_check_options():
    with pytest.raises(ParameterError):
        check_options("voronoi", "grid")
    with pytest.raises(ParameterError):
        check_options("delaunay", "median")
    with pytest.raises(ParameterError):  # nothing to optimise in the loop
        check_options("delaunay", "grid", 1.0)
    with pytest.raises(ParameterError):
        check_options("ddt", "lsq", -1)


def test_refine_and_finalize_return_new_results_and_leave_the_method_s_alone(surface):
    import copy

    from surfopt.optimize import finalize, registry
    from surfopt.optimize.budget import Termination
    from surfopt.optimize.problem import Problem
    from surfopt.optimize.refine import refine

    problem = Problem(surface, 50)
    solve = registry.get("greedy")
    raw = solve(problem, rng=None, termination=Termination())
    # finalize must sort a copy, not this (the triangles follow the reversed order)
    raw.vertices_rc = raw.vertices_rc[::-1].copy()
    raw.triangles = len(raw.vertices_rc) - 1 - raw.triangles
    before = copy.deepcopy(raw)
    fin = finalize(problem, raw)
    ref = refine(problem, fin, "ddt", "lsq", in_loop=0.2)
    np.testing.assert_array_equal(raw.vertices_rc, before.vertices_rc)
    np.testing.assert_array_equal(raw.triangles, before.triangles)
    assert raw.history == before.history and raw.info == before.info and raw.sse == before.sse
    assert fin is not raw and ref is not fin
    assert fin.vertices_z is None and "refine" not in fin.info
    assert ref.vertices_z is not None and ref.info["refine"]["in_loop"]["iterations"] > 0
    assert len(ref.history) == len(fin.history) + 1


def test_each_option_lowers_sse_and_is_measured_by_the_evaluator(surface):
    n = 60
    pure = optimize(surface, n, "greedy")
    runs = {
        "ddt": optimize(surface, n, "greedy", triangulation="ddt"),
        "lsq": optimize(surface, n, "greedy", heights="lsq"),
        "both": optimize(surface, n, "greedy", triangulation="ddt", heights="lsq"),
    }
    for name, r in runs.items():
        np.testing.assert_array_equal(r.vertices_rc, pure.vertices_rc)  # same selection
        ev = evaluate(surface, r.vertices_rc, r.triangles, vertices_z=r.vertices_z)
        assert r.sse == ev.sse
        assert r.sse < pure.sse, name
        assert r.info["refine"]["sse_method"] == pytest.approx(pure.sse)
    assert runs["ddt"].vertices_z is None and runs["lsq"].vertices_z is not None
    # with both, the alternation ends below flips alone (its first step is flips alone)
    assert runs["both"].sse <= runs["ddt"].sse


def test_in_loop_never_worse_keeps_n_and_hull(surface):
    n = 60
    polished = optimize(surface, n, "greedy", triangulation="ddt", heights="lsq")
    looped = optimize(surface, n, "greedy", triangulation="ddt", heights="lsq", in_loop=1.0)
    assert looped.n_vertices == n
    assert looped.sse <= polished.sse
    st = looped.info["refine"]["in_loop"]
    assert st["iterations"] >= 1
    H, W = surface.shape
    corners = {(0, 0), (0, W - 1), (H - 1, 0), (H - 1, W - 1)}
    assert corners <= set(map(tuple, looped.vertices_rc.tolist()))
    assert (
        looped.sse
        == evaluate(surface, looped.vertices_rc, looped.triangles, vertices_z=looped.vertices_z).sse
    )
    # deterministic given the same budget? (time-bounded, so only check it ran and improved)
    if st["accepted"]:
        assert looped.sse < polished.sse


def test_export_watertight_fold_free(surface):
    from surfopt.mesh import to_mesh

    n = 70
    r = optimize(surface, n, "greedy", triangulation="ddt", heights="lsq")
    sc = score_result(surface, r)
    assert sc.folds == 0 and sc.gaps == 0 and sc.overlaps == 0
    assert sc.sse == pytest.approx(r.sse, rel=1e-9)
    mesh = to_mesh(surface, r)
    assert len(mesh.vertices) == n
    np.testing.assert_allclose(mesh.vertices[:, 2], r.vertices_z)  # LSQ heights exported
    # Boundary edges (used by one face) are exactly the hull's: on the grid's border here.
    e = np.sort(mesh.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    assert counts.max() == 2
    H, W = surface.shape
    rc = r.vertices_rc
    for a, b in uniq[counts == 1]:
        (ra, ca), (rb, cb) = rc[a], rc[b]
        assert (ra == rb and ra in (0, H - 1)) or (ca == cb and ca in (0, W - 1))
    border = np.count_nonzero(
        (rc[:, 0] == 0) | (rc[:, 0] == H - 1) | (rc[:, 1] == 0) | (rc[:, 1] == W - 1)
    )
    assert (counts == 1).sum() == border  # a closed loop through every border vertex


def test_compare_specs(surface):
    from surfopt.workflows.compare import compare, parse_methods

    assert parse_methods("greedy,greedy+ddt+lsq") == ["greedy", "greedy+ddt+lsq"]
    with pytest.raises(ParameterError):
        parse_methods("open3d+lsq")
    with pytest.raises(ParameterError):
        parse_methods("greedy+bogus")
    runs = compare(
        surface, 50, ["greedy", "greedy+ddt", "greedy+lsq", "greedy+ddt+lsq"], error_maps=False
    )
    sse = {r.method: r.score.sse for r in runs}
    assert all(r.ok and r.score.folds == 0 and r.score.gaps == 0 for r in runs)
    assert sse["greedy+ddt+lsq"] < sse["greedy"]
    assert sse["greedy+lsq"] < sse["greedy"] and sse["greedy+ddt"] < sse["greedy"]


def test_cli_convert_options(tmp_path, surface):
    from surfopt.cli import cli

    src = tmp_path / "s.npy"
    np.save(src, surface.z)
    out, rep = tmp_path / "m.ply", tmp_path / "r.json"
    res = CliRunner().invoke(
        cli,
        [
            "convert",
            str(src),
            "-o",
            str(out),
            "-n",
            "60",
            "--triangulation",
            "ddt",
            "--heights",
            "lsq",
            "--report",
            str(rep),
            "-q",
            "--max-evaluations",
            "5000",
        ],
    )
    assert res.exit_code == 0, res.output
    report = json.loads(rep.read_text())
    assert report["n_vertices"] == 60 and len(report["vertices_z"]) == 60
    ev = evaluate(
        surface,
        np.array(report["vertices_rc"]),
        np.array(report["triangles"]),
        vertices_z=report["vertices_z"],
    )
    assert ev.sse == pytest.approx(report["sse"])
    bad = CliRunner().invoke(
        cli, ["convert", str(src), "-o", str(tmp_path / "x.ply"), "-n", "60", "--in-loop", "2"]
    )
    assert bad.exit_code != 0 and not (tmp_path / "x.ply").exists()
