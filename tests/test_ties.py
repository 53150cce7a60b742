"""Cocircular ties broken by the data: each Delaunay cell of four or more cocircular vertices
is triangulated to fit the surface (least SSE, or least max error then SSE), in every path of
the engine, and the error-bound mode that relies on it.

References: brute force over every Delaunay triangulation of small point sets
(:func:`naive.naive_all_delaunay`, Eq. (1) point by point), the per-cell check
:func:`naive.assert_fits`, fresh builds of the same vertex set, and pydelatin itself.
"""

from __future__ import annotations

import numpy as np
import pytest
from surfopt.engine._tin import TIE_MAX_ERROR

import surfopt
from naive import assert_delaunay, naive_sse
from naive_ties import (
    _better,
    assert_fits,
    naive_all_delaunay,
    naive_criterion,
    naive_delaunay_cells,
    naive_polygon_triangulations,
)
from surfopt.engine import Tin
from surfopt.engine import _tin as compiled
from surfopt.engine.hull import hull_points
from surfopt.evaluation.eq1 import delaunay, evaluate
from surfopt.grid import GridSurface

CRITERIA = ("sse", "max_error")


def lattice_points(rng, H, W, step, k, extra=0):
    """The grid's corners, k points of a lattice of spacing ``step`` (rectangles of grid points
    are cocircular) and ``extra`` random points."""
    lat = [(r, c) for r in range(0, H, step) for c in range(0, W, step)]
    pts = {(0, 0), (0, W - 1), (H - 1, 0), (H - 1, W - 1)}
    for i in rng.permutation(len(lat))[:k]:
        pts.add(lat[i])
    for p in rng.integers(0, [H, W], size=(extra, 2)):
        pts.add(tuple(int(x) for x in p))
    return np.array(sorted(pts), dtype=np.int64)


def rough_surface(rng, H, W):
    return GridSurface.from_array(rng.normal(size=(H, W)).cumsum(0) + rng.normal(size=(H, W)))


def tri_set(v, tris):
    v = np.asarray(v)
    return {tuple(sorted(map(tuple, v[t].tolist()))) for t in np.asarray(tris)}


def test_naive_polygon_triangulations_are_catalan():
    assert [len(naive_polygon_triangulations(tuple(range(k)))) for k in range(3, 9)] == [
        1, 2, 5, 14, 42, 132,
    ]  # fmt: skip


def test_naive_cells_of_a_lattice_are_its_squares():
    v = np.array([(r, c) for r in (0, 3, 6) for c in (0, 3, 6)])
    cells = naive_delaunay_cells(v)
    assert len(cells) == 4 and all(len(c) == 4 for c in cells)


@pytest.mark.parametrize("seed", range(10))
def test_the_mesh_attains_the_least_error_of_all_delaunay_triangulations(seed):
    """Against brute force: every Delaunay triangulation of the points (each cell triangulated
    every way), measured point by point. SSE ties: the least SSE of all; max-error ties: the
    least max error of all, and each cell at its least (max, SSE)."""
    rng = np.random.default_rng(seed)
    s = rough_surface(rng, 13, 13)
    while True:  # a point set with ties to break, and few enough triangulations to list
        v = lattice_points(rng, 13, 13, 3, int(rng.integers(8, 16)), extra=int(rng.integers(0, 3)))
        all_tris = naive_all_delaunay(v, limit=3000)
        if all_tris is not None and len(all_tris) > 1:
            break
    sse = [naive_criterion(s, v, t, "sse")[0] for t in all_tris]
    mx = [naive_criterion(s, v, t, "max_error")[0] for t in all_tris]
    for criterion in CRITERIA:
        tris = delaunay(v, s, ties=criterion)
        got_sse, got_max, unc = naive_sse(s.z, s.valid, v, tris)
        assert unc == 0
        if criterion == "sse":
            assert got_sse <= min(sse) * (1 + 1e-9) + 1e-12
        else:
            assert got_max <= min(mx) * (1 + 1e-9) + 1e-12
        assert_fits(s, v, tris, criterion)
        # the incremental TIN gives the same mesh
        tin = Tin(s, v, variant="sse", canonical=criterion)
        assert tri_set(tin.vertices_rc(), tin.triangles()) == tri_set(v, tris)
        tin.check()


def test_a_tie_is_decided_by_the_heights():
    """One square of grid points, two diagonals: each surface that is exactly linear on the
    triangles of one diagonal gets that diagonal (SSE 0), whichever it is."""
    v = np.array([[0, 0], [0, 4], [4, 0], [4, 4]])
    r, c = np.mgrid[0:5, 0:5]
    for z, ends in (
        (1 - abs(r - c) / 4, {(0, 0), (4, 4)}),
        (1 - abs(r + c - 4) / 4, {(0, 4), (4, 0)}),
    ):
        s = GridSurface.from_array(z)
        for criterion in CRITERIA:
            tris = delaunay(v, s, ties=criterion)
            corners = [set(map(tuple, v[t].tolist())) for t in tris]
            assert all(ends <= t for t in corners)  # both triangles hold the diagonal
            assert evaluate(s, v, tris).sse == pytest.approx(0.0, abs=1e-20)


def test_no_worse_than_the_blind_tie_break_and_a_function_of_the_set():
    rng = np.random.default_rng(3)
    s = rough_surface(rng, 40, 40)
    v = lattice_points(rng, 40, 40, 4, 60, extra=20)
    blind = delaunay(v)  # no surface: the fixed perturbation
    fit = delaunay(v, s)
    assert evaluate(s, v, fit).sse <= evaluate(s, v, blind).sse
    assert evaluate(s, v, delaunay(v, s, "max_error")).max_error <= evaluate(s, v, blind).max_error
    assert evaluate(s, v, fit).sse < evaluate(s, v, blind).sse  # the ties mattered here
    perm = rng.permutation(len(v))
    assert tri_set(v[perm], delaunay(v[perm], s)) == tri_set(v, fit)
    assert surfopt.sse(s, v) == pytest.approx(evaluate(s, v, fit).sse, rel=1e-12)


@pytest.mark.parametrize("criterion", CRITERIA)
def test_random_operations_and_undo_equal_a_fresh_build(criterion):
    """Insert / remove / move / try_move / removal_cost sequences keep the mesh equal to a
    fresh build of the same vertex set (so an undone trial restores it exactly), and every
    cell fits."""
    rng = np.random.default_rng(11)
    H = W = 25
    s = rough_surface(rng, H, W)
    # no-data cells too: they are skipped by the cell criterion as by the error
    z = s.z.copy()
    z[rng.random((H, W)) < 0.05] = np.nan
    z[[0, 0, -1, -1], [0, -1, 0, -1]] = 1.0
    s = GridSurface.from_array(z)
    tin = Tin(s, hull_points(s.valid), capacity=90, variant="sse", canonical=criterion)
    lat = [(r, c) for r in range(0, H, 3) for c in range(0, W, 3) if s.valid[r, c]]
    for r, c in lat[:40]:
        if tin.vertex_at(r, c) < 0:
            tin.insert(r, c)
    st = tin.state
    for it in range(160):
        movable = np.flatnonzero(~tin.is_fixed())
        op = it % 5
        v = int(rng.choice(movable))
        r, c = (int(x) for x in rng.integers(0, [H, W]))
        free = s.valid[r, c] and tin.vertex_at(r, c) < 0
        if op == 0 and free and tin.n_vertices < 90:
            tin.insert(r, c)
        elif op == 1 and len(movable) > 20:
            tin.remove(v)
        elif op == 2 and free:
            tin.move(v, r, c)
        elif op == 3:
            before = tri_set(tin.vertices_rc(), tin.triangles())
            rc = (int(tin.vertices_rc()[v][0]) + int(rng.integers(-2, 3)),
                  int(tin.vertices_rc()[v][1]) + int(rng.integers(-2, 3)))  # fmt: skip
            if 0 <= rc[0] < H and 0 <= rc[1] < W and s.valid[rc] and tin.vertex_at(*rc) < 0:
                status, _ = compiled.try_move(st, v, rc[0], rc[1], np.inf)  # always undone
                assert status <= 0
                assert tri_set(tin.vertices_rc(), tin.triangles()) == before
        else:
            before = tri_set(tin.vertices_rc(), tin.triangles())
            compiled.removal_cost(st, v)
            assert tri_set(tin.vertices_rc(), tin.triangles()) == before
        if it % 20 == 0:
            fresh = Tin(s, tin.vertices_rc(), variant="sse", canonical=criterion)
            assert tri_set(tin.vertices_rc(), tin.triangles()) == tri_set(
                fresh.vertices_rc(), fresh.triangles()
            )
            assert tin.sse() == pytest.approx(fresh.sse(), rel=1e-9)
            tin.check()
    assert_fits(s, tin.vertices_rc(), tin.triangles(), criterion)
    ev = evaluate(s, tin.vertices_rc(), tin.triangles())
    assert tin.sse() == pytest.approx(ev.sse, rel=1e-9)
    if criterion == "max_error":
        assert tin.max_error() == pytest.approx(ev.max_error, rel=1e-12)


def test_large_cells_the_dp_and_the_fallback():
    """Lattice points on one circle with none inside: 8 points at squared radius 5 (the DP,
    checked against all 132 triangulations of the 8-gon), 16 at 65 (the DP's largest) and 24
    at 325 (more than the DP takes: the fixed perturbation). All are Delaunay and a function
    of the vertex set, the incremental TIN agrees."""
    for r2 in (5, 65, 325):
        c0 = 20
        ring = [
            (c0 + a, c0 + b) for a in range(-19, 20) for b in range(-19, 20) if a * a + b * b == r2
        ]
        v = np.array([(0, 0), (0, 40), (40, 0), (40, 40)] + ring)
        rng = np.random.default_rng(r2)
        s = rough_surface(rng, 41, 41)
        assert max(len(c) for c in naive_delaunay_cells(v)) == len(ring)
        a = delaunay(v, s)
        assert_delaunay(v, a)
        perm = rng.permutation(len(v))
        assert tri_set(v[perm], delaunay(v[perm], s)) == tri_set(v, a)
        if len(ring) <= 8:
            assert_fits(s, v, a)
        elif len(ring) <= compiled.CELL_MAX:  # the DP's cell SSE is at most the blind one's
            assert evaluate(s, v, a).sse <= evaluate(s, v, delaunay(v)).sse * (1 + 1e-12)
        else:  # the fallback: the ring's cell as the fixed perturbation cuts it
            ours = {t for t in tri_set(v, a) if set(t) <= set(ring)}
            blind = {t for t in tri_set(v, delaunay(v)) if set(t) <= set(ring)}
            assert len(ours) == len(ring) - 2 and ours == blind
        tin = Tin(s, v, variant="sse", canonical=True)
        assert tri_set(tin.vertices_rc(), tin.triangles()) == tri_set(v, a)


def test_greedy_max_error_mode_meets_its_bound_on_its_reported_mesh():
    rng = np.random.default_rng(5)
    s = GridSurface.from_array(np.round(rng.normal(size=(40, 40)).cumsum(0).cumsum(1) / 4))
    for bound in (4.0, 2.0, 1.0):
        res = surfopt.optimize(s, s.n_valid, method="greedy", max_error=bound)
        v, tris = res.vertices_rc, res.triangles
        assert naive_sse(s.z, s.valid, v, tris)[1] <= bound * (1 + 1e-12)
        assert_fits(s, v, tris, "max_error")


def pydelatin_mesh(s, bound):
    from pydelatin import Delatin

    from surfopt.baselines.pydelatin import _filled

    H = s.shape[0]
    d = Delatin(_filled(s), max_error=bound)
    xy = np.asarray(d.vertices)[:, :2]
    v = np.c_[(H - 1) - np.rint(xy[:, 1]).astype(np.int64), np.rint(xy[:, 0]).astype(np.int64)]
    return v, np.asarray(d.triangles, dtype=np.int64)


def jacksboro():
    from matplotlib import cbook

    with np.load(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False)) as d:
        return GridSurface.from_array(d["elevation"].astype(np.float64))


def test_pydelatins_points_on_our_triangulation_meet_its_bound():
    """On a real DEM: pydelatin's own points, triangulated by us with max-error ties, err no
    more than on pydelatin's own triangles (a Delaunay triangulation of them too), and the
    target search answers with no more points than pydelatin, meeting the bound."""
    pytest.importorskip("pydelatin")
    from surfopt.optimize.target import smallest_n

    s = jacksboro()
    sub = GridSurface.from_array(s.z[:160, :160].copy())
    for bound in (20.0, 5.0):
        v, t = pydelatin_mesh(sub, bound)
        theirs = evaluate(sub, v, t)
        assert theirs.max_error <= bound * (1 + 1e-9)
        ours = evaluate(sub, v, delaunay(v, sub, "max_error"))
        assert ours.max_error <= theirs.max_error * (1 + 1e-12)
        res = smallest_n(sub, target_max_error=bound, method="greedy")
        got = evaluate(sub, res.vertices_rc, res.triangles)
        assert got.max_error <= bound * (1 + 1e-12) and got.uncovered == 0  # to rounding
        assert len(res.vertices_rc) <= len(v)


def test_target_rmse_meets_its_bound_with_few_points():
    pytest.importorskip("pydelatin")
    from surfopt.optimize.target import smallest_n

    s = GridSurface.from_array(jacksboro().z[:120, :120].copy())
    res = smallest_n(s, target_rmse=3.0, method="greedy")
    ev = evaluate(s, res.vertices_rc, res.triangles)
    assert ev.rmse <= 3.0 and ev.uncovered == 0
    assert len(res.vertices_rc) <= res.info["target"]["greedy_n"]


def test_tie_rule_names_and_codes():
    from surfopt.engine import TIES, tie_code
    from surfopt.exceptions import ParameterError

    assert tie_code(True) == TIES["sse"] and tie_code(False) == TIES["keep"]
    assert tie_code("max_error") == TIE_MAX_ERROR
    with pytest.raises(ParameterError, match="ties"):
        tie_code("best")
    assert not _better((1.0, 2.0), (1.0, 2.0), 1e-9) and _better((0.5,), (1.0,), 1e-9)
