"""Ruin-and-recreate kicks of the default search (``surfopt.engine._tin.ils_ruin``)."""

from __future__ import annotations

import numpy as np
import pytest

import surfopt
from naive_ties import assert_fits
from surfopt import evaluate
from surfopt.engine import Tin
from surfopt.engine import _tin as compiled
from surfopt.grid import GridSurface
from surfopt.optimize.ega.individual import RUIN_MAX, Individual
from surfopt.optimize.problem import hull_points

DR = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
DC = np.array([-1, 0, 1, -1, 1, -1, 0, 1])


def paper_surface():
    x = np.linspace(-2.5, 2.5, 30)
    X, Y = np.meshgrid(x, x)
    return GridSurface.from_array(-0.5 * X * np.exp(-(X**2 + Y**2)))


def setup(seed, n=60):
    """A canonical TIN of n vertices (hull corners, then random cells) and spare slots for
    the extra points of rule 2, as an Individual."""
    s = paper_surface()
    rng = np.random.default_rng(seed)
    tin = Tin(s, hull_points(s.valid), capacity=n + RUIN_MAX, canonical=True)
    while tin.n_vertices < n:
        r, c = rng.integers(0, 30, 2)
        if tin.vertex_at(r, c) < 0:
            tin.insert(int(r), int(c))
    return rng, Individual(tin, "test")


def ruin(ind, seeds, sizes, slack=0.0, max_trials=1 << 40, rule=0):
    q, w = ind.queue, ind.ruin
    kstat = np.zeros(3)
    out = compiled.ils_ruin(
        ind.tin.state, np.asarray(seeds, np.int64), np.asarray(sizes, np.int64), rule, DR, DC,
        1e-12, slack, max_trials, q.queue, q.inq, q.qh, q.nb, q.log, q.logn, w.rv, w.old, w.tl,
        w.mark, kstat,
    )  # fmt: skip
    return out, kstat


def tri_set(tin):
    v = tin.vertices_rc()
    return {frozenset(map(tuple, v[t])) for t in tin.triangles()}


@pytest.mark.parametrize("seed,rule", [(0, 0), (1, 0), (0, 2), (1, 2), (2, 2)])
def test_each_iteration_keeps_n_and_a_consistent_tin_and_undoes_exactly(seed, rule):
    rng, ind = setup(seed)
    tin = ind.tin
    kept = undone = 0
    for _ in range(25):
        before, tris, rc = tin.sse(), tri_set(tin), tin.vertices_rc().copy()
        k = int(rng.integers(1, 12))
        (it, imp, tr, d), kstat = ruin(ind, rng.choice(ind.movable, 1), [k], rule=rule)
        tin.check()
        assert it == 1 and tin.n_vertices == 60 and not ind.queue.inq.any()
        assert (tin.state.v_edge[:60] >= 0).all()  # ids 0 .. n-1, none detached
        assert kstat[0] == 1 and kstat[1] == tr and tr >= 1
        ref = evaluate(tin.surface, tin.vertices_rc()).sse  # an independent evaluation
        assert tin.sse() == pytest.approx(ref, rel=1e-9)
        if imp:
            kept += 1
            assert tin.sse() < before and tin.sse() == pytest.approx(before + d, rel=1e-9)
            assert kstat[2] == pytest.approx(-d)
        else:  # the same vertex ids on the same cells, the same triangles, the same SSE
            undone += 1
            assert (tin.vertices_rc() == rc).all() and tri_set(tin) == tris
            assert tin.sse() == pytest.approx(before, rel=1e-12) and kstat[2] == 0
    assert kept > 0 and undone > 0
    assert_fits(tin.surface, tin.vertices_rc(), tin.triangles())  # Delaunay, cells cut to least SSE


@pytest.mark.parametrize("rule", [0, 2])
def test_many_iterations_never_worsen_and_leave_fixed_vertices_alone(rule):
    rng, ind = setup(5, n=80)
    tin = ind.tin
    fixed = ind.movable[::3]
    tin.fix(fixed)
    at = tin.vertices_rc()[fixed].copy()
    ind = Individual(tin, "test")
    before = tin.sse()
    B = 300
    (it, imp, tr, d), _ = ruin(
        ind, rng.choice(ind.movable, B), rng.integers(1, RUIN_MAX // 2, B), rule=rule
    )
    tin.check()
    assert it == B and imp > 0 and tin.sse() < before
    assert (tin.vertices_rc()[fixed] == at).all()
    assert tin.sse() == pytest.approx(evaluate(tin.surface, tin.vertices_rc()).sse, rel=1e-9)


def test_slack_accepts_a_rise_no_larger_than_it():
    rng, ind = setup(7)
    tin = ind.tin
    rose = 0
    for _ in range(40):
        before = tin.sse()
        slack = 0.05 * before
        (it, imp, tr, d), _ = ruin(ind, rng.choice(ind.movable, 1), [3], slack=slack)
        tin.check()
        assert tin.sse() < before + slack
        rose += tin.sse() > before
    assert rose > 0  # the slack was used


def test_trial_budget_is_never_overrun():
    rng, ind = setup(3)
    (it, imp, tr, d), _ = ruin(ind, rng.choice(ind.movable, 50), np.full(50, 6), max_trials=500)
    assert tr <= 500 and it >= 1
    ind.tin.check()


@pytest.mark.parametrize("workers", [1, 2])
def test_default_search_is_a_function_of_the_seed_with_ruin_kicks(workers):
    s = paper_surface()
    runs = [surfopt.optimize(s, 120, seed=4, max_evaluations=60_000, workers=workers)
            for _ in range(2)]  # fmt: skip
    a, b = runs
    assert a.info["ruin_iterations"] > 0
    assert a.sse == b.sse and (a.vertices_rc == b.vertices_rc).all()
    assert len(a.vertices_rc) == 120


def test_ruin_kicks_beat_the_plain_ils_at_equal_evaluations():
    # The paper's function, n = 160, a fixed evaluation budget (no clock): the median over
    # seeds of the default search with ruin-and-recreate slices against without them.
    s = paper_surface()
    on, off = [], []
    for seed in range(3):
        kw = dict(seed=seed, max_evaluations=400_000, workers=1)
        on.append(surfopt.optimize(s, 160, **kw).sse)
        off.append(surfopt.optimize(s, 160, ruin_kicks=False, **kw).sse)
    assert np.median(on) < np.median(off)


def naive_decimation(surface, points, n):
    """Remove the vertex whose removal raises the SSE least (measured on a copy, by Eq. (1)
    afresh), one at a time, until n are left."""
    tin = Tin(surface, points, canonical=True)
    while tin.n_vertices > n:
        base = evaluate(surface, tin.vertices_rc()).sse
        best, bv = np.inf, -1
        for v in np.flatnonzero(~tin.is_fixed()):
            c = tin.copy()
            try:
                c.remove(int(v))
            except Exception:  # a strict hull corner
                continue
            cost = evaluate(surface, c.vertices_rc()).sse - base
            if cost < best:
                best, bv = cost, int(v)
        tin.remove(bv)
    return {tuple(p) for p in tin.vertices_rc().tolist()}


def test_decimate_removes_the_cheapest_vertex_each_time_like_the_naive_loop():
    rng = np.random.default_rng(11)
    s = GridSurface.from_array(rng.normal(size=(14, 16)).cumsum(0).cumsum(1))
    pts = hull_points(s.valid).tolist()
    while len(pts) < 36:
        p = [int(rng.integers(0, 14)), int(rng.integers(0, 16))]
        if p not in pts:
            pts.append(p)
    tin = Tin(s, pts, canonical=True)
    out, evaluations = compiled.decimate(tin.state, 20)
    assert out.shape == (20, 2) and evaluations >= 36 - 4
    got = {tuple(p) for p in out.tolist()}
    assert {tuple(p) for p in hull_points(s.valid).tolist()} <= got
    assert got == naive_decimation(s, pts, 20)


def test_default_seed_is_the_decimated_one_and_beats_greedy():
    s = paper_surface()
    r = surfopt.optimize(s, 120, seed=0, max_evaluations=3000, workers=1)
    plain = surfopt.optimize(s, 120, seed=0, max_evaluations=3000, workers=1, decimate=1)
    assert "decimated" in r.info["origin"] and "decimated" not in plain.info["origin"]
    # The guarantee's seed is the same greedy run (its first n points); the search from the
    # decimated seed ends lower at the same evaluation budget.
    assert r.info["greedy_sse"] == pytest.approx(plain.info["greedy_sse"], rel=1e-12)
    assert r.sse < plain.sse < plain.info["greedy_sse"]
