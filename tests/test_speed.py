"""Issue 12: region stripes, worker threads, the CLI's --workers / --quality, the install-time
warm-up."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import random_surface, run_cli
from surfopt.optimize.ega.regions import stripes


@pytest.mark.parametrize("k, axis, phase", [(2, 0, 0.0), (3, 1, 0.4), (4, 0, 0.99)])
def test_stripes_are_equal_bands_along_the_axis(k, axis, phase):
    rng = np.random.default_rng(k)
    rc = rng.integers(0, 200, size=(301, 2))
    part = stripes(rc, k, axis, phase)
    counts = np.bincount(part, minlength=k)
    assert counts.max() - counts.min() <= 2 and counts.sum() == len(rc)
    # Bands: along the axis (ties by the other coordinate), the stripe index only steps up
    # by one at a time, cyclically, with k changes at most around the circle.
    order = np.lexsort((rc[:, 1 - axis], rc[:, axis]))
    seq = part[order]
    steps = np.flatnonzero(np.diff(seq))
    assert len(steps) <= k
    assert all((seq[i + 1] - seq[i]) % k == 1 for i in steps)


def test_weighted_stripes_hold_equal_weight():
    rng = np.random.default_rng(7)
    rc = rng.integers(0, 300, size=(2000, 2))
    weight = (rc[:, 0] < 100).astype(float)  # all the weight in the first third of the rows
    part = stripes(rc, 2, 0, 0.0, weight)
    sums = np.bincount(part, weights=weight, minlength=2)
    assert abs(sums[0] - sums[1]) <= 1
    # The cut falls inside the weighted rows, so one stripe holds nearly all the others.
    assert min(np.bincount(part, minlength=2)) < 0.25 * len(rc)
    np.testing.assert_array_equal(stripes(rc, 3, 1, 0.3), stripes(rc, 3, 1, 0.3, np.ones(len(rc))))


def test_convert_takes_workers_and_quality_best(tmp_path):
    z = random_surface(np.random.default_rng(3), 24, 26)
    np.save(tmp_path / "z.npy", z)
    reports = {}
    for name, extra in (("w1", ["--workers", "1"]), ("best", ["--quality", "best"])):
        rep = tmp_path / f"{name}.json"
        res = run_cli("convert", tmp_path / "z.npy", "-o", tmp_path / f"{name}.ply", "-n", 30,
                      "--max-evaluations", 4000, "--report", rep, *extra)  # fmt: skip
        assert res.exit_code == 0, res.output
        reports[name] = json.loads(rep.read_text())
    assert reports["w1"]["info"]["workers"] == 1
    best = reports["best"]
    assert "vertices_z" in best  # least-squares heights
    # --workers sizes the tiled path's pool too, so other methods take it; greedy itself is
    # single-threaded and gives the same mesh
    meshes = []
    for extra in ([], ["--workers", "2"]):
        rep = tmp_path / f"g{len(extra)}.json"
        res = run_cli("convert", tmp_path / "z.npy", "-o", tmp_path / "g.ply", "-n", 30,
                      "--method", "greedy", "--report", rep, *extra)  # fmt: skip
        assert res.exit_code == 0, res.output
        meshes.append(json.loads(rep.read_text())["vertices_rc"])
    assert meshes[0] == meshes[1]


def test_the_summary_line_says_when_no_search_ran():
    from surfopt.cli.convert import summary_line

    rep = {"output": "m.ply", "n_vertices": 9, "faces_exported": 8, "sse": 1.0, "rmse": 0.1,
           "max_error": 0.5, "kind": "height", "method": "ega", "seconds_total": 0.3,
           "info": {"note": "the time limit ended during seeding, before any search"}}  # fmt: skip
    assert summary_line(rep).endswith(
        "; note: the time limit ended during seeding, before any search"
    )
    del rep["info"]
    assert "note" not in summary_line(rep)
