"""Model search with local updates and free vertex positions: exact Eq. (1) on real-valued
vertices against a naive twin, and the search's invariants (never worse, fold-free, exactly n,
same hull, fixed points kept)."""

import numpy as np
import pytest

from conftest import random_selection, random_surface
from naive import naive_free_sse
from surfopt import GridSurface
from surfopt.evaluation.eq1 import delaunay, evaluate
from surfopt.evaluation.meshscore import score_mesh
from surfopt.exceptions import ParameterError
from surfopt.optimize import optimize
from surfopt.optimize.free_positions import evaluate_free
from surfopt.optimize.model_search import ModelMesh, model_search
from surfopt.optimize.refine import fit_model
from surfopt.optimize.spec import parse_spec


def free_vertices(rng, H, W, k, quantum=None):
    """Grid corners and boundary points, plus k interior points at real positions (multiples
    of ``quantum`` when given: exact ties with grid points and edges)."""
    border = [[0, 0], [0, W - 1], [H - 1, 0], [H - 1, W - 1], [0, W // 2], [H // 2, 0],
              [H - 1, W // 3], [H // 3, W - 1]]  # fmt: skip
    p = rng.uniform([0.6, 0.6], [H - 1.6, W - 1.6], size=(k, 2))
    if quantum:
        p = np.round(p / quantum) * quantum
    v = np.unique(np.r_[np.array(border, float), p], axis=0)
    return v


def mesh_of(v):
    from scipy.spatial import Delaunay

    return Delaunay(v[:, ::-1]).simplices.astype(np.int64)


@pytest.mark.parametrize("quantum", [0.25, 0.5, None])
@pytest.mark.parametrize("seed", [0, 1])
def test_free_sse_matches_naive_twin(seed, quantum):
    rng = np.random.default_rng(seed)
    H, W = 11, 13
    z = random_surface(rng, H, W, holes=seed == 1)
    s = GridSurface.from_array(z)
    v = free_vertices(rng, H, W, 9, quantum)
    t = mesh_of(v)
    h = rng.normal(size=len(v))
    want, owners = naive_free_sse(s.z, s.valid, v, t, h)
    assert (owners[s.valid] == 1).all()  # every valid point counted once
    assert evaluate_free(s, v, t, h) == pytest.approx(want, rel=1e-12, abs=1e-12)
    mm = ModelMesh(s, v, t, h)
    assert mm.remeasure() + int(mm.vterm.sum()) == int(s.valid.sum())
    # the general evaluator (its own fill rule, its own rasteriser) agrees
    sc = score_mesh(s, np.c_[v[:, 1], v[:, 0], h], t)
    assert sc.sse == pytest.approx(want, rel=1e-9)
    assert sc.gaps == 0 and sc.folds == 0


def test_grid_vertices_give_eq1():
    rng = np.random.default_rng(3)
    s = GridSurface.from_array(random_surface(rng, 20, 24, holes=True))
    v = random_selection(rng, s.valid, 30)
    t = delaunay(v)
    assert ModelMesh(s, v, t).sse() == pytest.approx(evaluate(s, v, t).sse, rel=1e-12)
    h = rng.normal(size=len(v))
    assert ModelMesh(s, v, t, h).sse() == pytest.approx(
        evaluate(s, v, t, vertices_z=h).sse, rel=1e-12
    )


def test_heights_gauss_seidel_reaches_least_squares():
    """Local 1-D height steps converge to the global least-squares solve (same optimum)."""
    rng = np.random.default_rng(4)
    s = GridSurface.from_array(random_surface(rng, 18, 18))
    v = random_selection(rng, s.valid, 25)
    t = delaunay(v)
    _, h_lsq, e_lsq, _ = fit_model(s, v, t, triangulation="delaunay", heights="lsq")
    mm = ModelMesh(s, v, t)
    start = mm.sse()
    prev = start
    for _ in range(300):
        gained = mm.sweep_heights()
        assert mm.sse() <= prev + 1e-9 * start  # every sweep lowers the SSE
        prev = mm.sse()
        if gained < 1e-13 * start:
            break
    assert mm.sse() == pytest.approx(e_lsq, rel=1e-6)
    assert mm.solve_heights()
    assert mm.sse() == pytest.approx(e_lsq, rel=1e-10)


def _check_mesh(s, v, t, n):
    v = np.asarray(v, float)
    assert len(v) == n and len(np.unique(v, axis=0)) == n
    x, y = v[:, 1], v[:, 0]
    ar = (x[t[:, 1]] - x[t[:, 0]]) * (y[t[:, 2]] - y[t[:, 0]]) - (x[t[:, 2]] - x[t[:, 0]]) * (
        y[t[:, 1]] - y[t[:, 0]]
    )
    assert (ar > 0).all()  # counter-clockwise, positive area: no fold
    assert set(np.unique(t)) == set(range(n))


@pytest.mark.parametrize("positions", ["grid", "free"])
def test_model_search_never_worse_and_valid(positions):
    rng = np.random.default_rng(5)
    s = GridSurface.from_array(random_surface(rng, 40, 44, holes=True))
    v = random_selection(rng, s.valid, 60)
    tris, h, e0, _ = fit_model(s, v, None)
    fixed = np.zeros(len(v), bool)
    fixed[:3] = True
    v2, t2, h2, e2, st = model_search(
        s, v, tris, h, positions=positions, fixed=fixed, seconds=None, max_trials=20_000
    )
    assert st["trials"] > 0 and st["kept"] > 0
    assert e2 < e0
    _check_mesh(s, v2, t2, len(v))
    assert np.array_equal(np.asarray(v2, float)[:3], v[:3].astype(float))  # fixed stayed
    # boundary vertices stayed on their grid points: the hull is the same
    mm0 = ModelMesh(s, v, tris, h)
    assert np.array_equal(np.asarray(v2, float)[mm0.boundary], v[mm0.boundary].astype(float))
    sc = score_mesh(s, np.c_[np.asarray(v2, float)[:, ::-1], h2], t2)
    assert sc.gaps == 0 and sc.folds == 0 and sc.overlaps == 0
    assert sc.sse == pytest.approx(e2, rel=1e-9)
    if positions == "grid":
        assert v2.dtype == np.int64
        assert evaluate(s, v2, t2, vertices_z=h2).sse == pytest.approx(e2, rel=1e-9)
        assert s.valid[v2[:, 0], v2[:, 1]].all()
    else:
        assert (np.asarray(v2) != np.round(v2)).any()  # some vertices left the grid


def test_model_search_grid_heights():
    """DDT flips with the grid's heights: the search keeps grid heights (vertices_z None)."""
    rng = np.random.default_rng(6)
    s = GridSurface.from_array(random_surface(rng, 30, 30))
    v = random_selection(rng, s.valid, 40)
    tris, h, e0, _ = fit_model(s, v, None, heights="grid")
    v2, t2, h2, e2, _ = model_search(
        s, v, tris, None, heights="grid", seconds=None, max_trials=5000
    )
    assert h2 is None and e2 <= e0
    assert evaluate(s, v2, t2).sse == pytest.approx(e2, rel=1e-9)


def test_optimize_free_positions_end_to_end():
    rng = np.random.default_rng(7)
    s = GridSurface.from_array(random_surface(rng, 36, 40))
    base = optimize(s, 40, "greedy", triangulation="ddt", heights="lsq")
    r = optimize(s, 40, "greedy", positions="free", in_loop=0.5)
    assert r.vertices_rc.dtype == np.float64 and r.vertices_z is not None
    assert r.info["refine"]["positions"] == "free"
    assert r.sse <= base.sse
    _check_mesh(s, r.vertices_rc, r.triangles, 40)
    sc = score_mesh(s, np.c_[r.vertices_rc[:, ::-1], r.vertices_z], r.triangles)
    assert sc.sse == pytest.approx(r.sse, rel=1e-9) and sc.gaps == 0 and sc.folds == 0
    # in_loop under DDT uses the local-update search, on grid points
    g = optimize(s, 40, "greedy", triangulation="ddt", heights="lsq", in_loop=0.3)
    assert g.vertices_rc.dtype == np.int64 and g.sse <= base.sse
    assert g.info["refine"]["in_loop"]["iterations"] > 100


def test_options_checked():
    s = GridSurface.from_array(np.random.default_rng(0).normal(size=(10, 10)))
    with pytest.raises(ParameterError, match="positions"):
        optimize(s, 8, "greedy", positions="anywhere")
    with pytest.raises(ParameterError, match="heights=lsq"):
        model_search(s, [[0, 0], [0, 9], [9, 0], [9, 9]], [[0, 1, 2], [1, 3, 2]], positions="free",
                     heights="grid")  # fmt: skip
    assert parse_spec("ega+free") == ("ega", {"positions": "free"})


def test_cli_positions_free_report_and_mesh(tmp_path):
    """--positions free: the report's vertices_rc are fractional with their vertices_z, its SSE
    is that mesh's Eq. (1), and the exported OBJ's vertices are exactly those positions."""
    import json

    from conftest import run_cli

    z = np.random.default_rng(8).normal(size=(30, 34)).cumsum(0).cumsum(1)
    np.save(tmp_path / "z.npy", z)
    out, rep = tmp_path / "m.obj", tmp_path / "r.json"
    res = run_cli("convert", tmp_path / "z.npy", "-o", out, "-n", 30, "--positions", "free",
                  "--max-evaluations", 3000, "--report", rep)  # fmt: skip
    assert res.exit_code == 0, res.output
    r = json.loads(rep.read_text())
    v = np.array(r["vertices_rc"], float)
    h = np.array(r["vertices_z"], float)
    t = np.array(r["triangles"], np.int64)
    assert len(v) == 30 and r["info"]["refine"]["positions"] == "free"
    assert (v != np.round(v)).any()
    s = GridSurface.from_array(z)
    assert r["sse"] == pytest.approx(naive_free_sse(s.z, s.valid, v, t, h)[0], rel=1e-9)
    obj = [ln.split()[1:] for ln in out.read_text().splitlines() if ln.startswith("v ")]
    xyz = np.array(obj, float)
    # a plain .npy grid: x = col, y = row in grid units (unit spacing, origin 0)
    assert np.allclose(np.sort(xyz[:, 0]), np.sort(v[:, 1]), atol=1e-6)
    assert np.allclose(np.sort(xyz[:, 2]), np.sort(h), atol=1e-6)


def test_cli_quality_best_is_free_positions(tmp_path):
    import json

    from conftest import run_cli

    np.save(tmp_path / "z.npy", np.random.default_rng(9).normal(size=(24, 26)).cumsum(0))
    rep = tmp_path / "r.json"
    res = run_cli("convert", tmp_path / "z.npy", "-o", tmp_path / "m.ply", "-n", 20,
                  "--quality", "best", "--max-evaluations", 1000, "--report", rep)  # fmt: skip
    assert res.exit_code == 0, res.output
    info = json.loads(rep.read_text())["info"]["refine"]
    assert info["positions"] == "free" and info["triangulation"] == "ddt"
    assert info["heights"] == "lsq" and info["sse_loop"] <= info["sse_polished"]


@pytest.mark.parametrize("free", [False, True])
def test_local_updates_match_a_full_remeasure(free):
    """After many kept moves, flips and height steps, the incrementally kept per-triangle SSE is
    what re-rasterising every triangle gives (no drift of the local bookkeeping)."""
    from surfopt.optimize.model_search import _D8, FREE_STEPS, GRID_STEPS

    rng = np.random.default_rng(10)
    s = GridSurface.from_array(random_surface(rng, 36, 36))
    v = random_selection(rng, s.valid, 50)
    tris, h, _, _ = fit_model(s, v, None)
    mm = ModelMesh(s, v, tris, h)
    start = mm.sse()
    kept = 0
    for _ in range(3):
        order = rng.permutation(np.flatnonzero(mm.movable))
        steps = FREE_STEPS if free else GRID_STEPS
        tr, k, fl, done = mm.relocate(order, steps, _D8, integer=not free, min_area=1e-3 * free)
        kept += k
        mm.sweep_heights()
    assert kept > 0
    incremental = mm.t_sse.copy()
    after = mm.sse()
    mm.remeasure()
    assert np.allclose(incremental, mm.t_sse, rtol=1e-9, atol=1e-9 * start)
    assert after < start
