"""Greedy insertion against a slow, obvious greedy, against pydelatin, and its contract."""

from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.spatial import Delaunay

import surfopt
from conftest import random_surface
from naive import assert_delaunay, naive_owned, naive_residual, naive_sse
from naive_ties import assert_fits
from surfopt.engine import Tin
from surfopt.evaluation.eq1 import delaunay, same_triangles
from surfopt.exceptions import ParameterError
from surfopt.grid import GridSurface
from surfopt.optimize import registry
from surfopt.optimize.greedy import greedy_insert
from surfopt.optimize.problem import Problem, Termination, hull_points

# ----------------------------------------------------------------------------- naive greedy


def exact_incircle(a, b, c, d):
    """Python-int in-circle determinant of (x, y) points; sign-only use, any orientation."""
    rows = [(p[0] - d[0], p[1] - d[1]) for p in (a, b, c)]
    m = [(x, y, x * x + y * y) for x, y in rows]
    det = (
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    )
    return det


def naive_greedy_scipy(surface, n):
    """Insert the worst point, re-triangulate from scratch with Qhull, recompute every error.

    Returns the insertion order up to the first step whose Delaunay triangulation is not unique
    (four cocircular vertices), where "the" Delaunay mesh, and so the next pick, is a choice.
    """
    H, W = surface.shape
    pts = [tuple(int(x) for x in p) for p in hull_points(surface.valid)]
    order = []
    rr, cc = np.nonzero(surface.valid)
    while len(pts) < n:
        xy = np.array([(c, r) for r, c in pts], dtype=float)
        tri = Delaunay(xy)
        for i, simp in enumerate(tri.simplices):
            for j in tri.neighbors[i]:
                if j > i:
                    other = [v for v in tri.simplices[j] if v not in simp][0]
                    if (
                        exact_incircle(
                            *(xy[simp].astype(int).tolist()), xy[other].astype(int).tolist()
                        )
                        == 0
                    ):
                        return order
        vset = set(pts)
        cand = [(int(r), int(c)) for r, c in zip(rr, cc) if (r, c) not in vset]
        where = tri.find_simplex(np.array([(c, r) for r, c in cand], dtype=float))
        assert (where >= 0).all()
        res = [
            naive_residual(surface, np.array(pts), tri.simplices[w], r, c)
            for (r, c), w in zip(cand, where)
        ]
        pick = cand[int(np.argmax(np.abs(res)))]
        pts.append(pick)
        order.append(pick)
    return order


def naive_next(tin, variant):
    """The point greedy must insert next, from the TIN's current (Delaunay) mesh, point by point."""
    s = tin.surface
    v, tris = tin.vertices_rc(), tin.triangles()
    owned = naive_owned(s, v, tris)
    best_key, pick = -np.inf, None
    for t, pts in zip(tris, owned):
        pts = [p for p in pts if s.valid[p]]
        if not pts:
            continue
        res = np.array([naive_residual(s, v, t, r, c) for r, c in pts])
        key = np.abs(res).max() if variant == "max_error" else float((res**2).sum())
        if key > best_key:
            best_key, pick = key, pts[int(np.argmax(np.abs(res)))]
    return pick


def masked_surface(rng, H=14, W=16):
    z = random_surface(rng, H, W, holes=True)
    yy, xx = np.mgrid[0:H, 0:W]
    z[(yy - H / 2) ** 2 / (H / 2) ** 2 + (xx - W / 2) ** 2 / (W / 2) ** 2 > 1.0] = np.nan
    return GridSurface.from_array(z)


# ----------------------------------------------------------------------------- tests


def test_same_picks_as_scipy_greedy_while_the_mesh_is_unique():
    rng = np.random.default_rng(10)
    z = rng.random((12, 12))
    z[np.add.outer(np.arange(12), np.arange(12)) > 11] = np.nan  # a triangle: 3 hull corners
    s = GridSurface.from_array(z)
    n = 40
    expect = naive_greedy_scipy(s, n)
    assert len(expect) >= 8, "test set-up: too short a prefix to compare"
    v, _, _ = greedy_insert(s, n)
    assert [tuple(p) for p in v[3 : 3 + len(expect)]] == expect


@pytest.mark.parametrize("variant", ["max_error", "sse"])
@pytest.mark.parametrize("masked", [False, True])
def test_each_pick_is_the_naive_pick_on_the_current_mesh(variant, masked):
    rng = np.random.default_rng(11 + masked)
    s = masked_surface(rng) if masked else GridSurface.from_array(rng.random((12, 12)))
    n = 45
    tin = Tin(s, hull_points(s.valid), capacity=n, variant=variant)
    while tin.n_vertices < n:
        want = naive_next(tin, variant)
        tin.run(tin.n_vertices + 1)
        assert tuple(tin.vertices_rc()[-1]) == want
    assert_delaunay(tin.vertices_rc(), tin.triangles())
    ev = surfopt.evaluate(s, tin.vertices_rc(), tin.triangles())
    assert tin.sse() == pytest.approx(ev.sse, rel=1e-9)


@pytest.mark.parametrize("variant", ["max_error", "sse"])
def test_masked_grid_exact_n_valid_unique_and_sse_matches(variant):
    rng = np.random.default_rng(12)
    s = masked_surface(rng, 40, 50)
    n = 150
    v, tris, e = greedy_insert(s, n, variant)
    assert v.shape == (n, 2)
    assert len(np.unique(v, axis=0)) == n
    assert s.valid[v[:, 0], v[:, 1]].all()
    ev = surfopt.evaluate(s, v, tris)
    assert ev.uncovered == 0
    assert e == pytest.approx(ev.sse, rel=1e-9)
    assert_delaunay(v, tris)


def test_optimize_method_returns_exactly_n_with_its_own_triangles():
    rng = np.random.default_rng(13)
    s = GridSurface.from_array(random_surface(rng, 30, 35))
    v, tris, e = greedy_insert(s, 80)
    r = surfopt.optimize(s, 80, method="greedy")
    assert r.n_vertices == 80 and r.info["stopped_by"] == "completed"
    assert r.sse == pytest.approx(e, rel=1e-9)
    # finalize re-indexed the same triangles
    ours = {tuple(sorted(map(tuple, v[t]))) for t in tris}
    theirs = {tuple(sorted(map(tuple, r.vertices_rc[t]))) for t in r.triangles}
    assert ours == theirs
    h = np.array(r.history)
    assert 5 <= len(h) <= 30
    assert np.all(np.diff(h[:, 0]) >= 0) and h[0, 0] == 0 and h[-1, 0] == 80 - 4
    assert r.evaluations == 76
    # A budget that does not bind changes nothing.
    same = surfopt.optimize(s, 80, method="greedy", max_evaluations=76, time_limit=60)
    assert same.vertices_rc.tolist() == r.vertices_rc.tolist()
    assert same.info["stopped_by"] == "completed"


def _top_up_naive(s, v, n):
    """The documented rule by brute force: the valid non-vertices of largest abs error on the
    Delaunay mesh of ``v`` (ties: row-major), appended until n points."""
    from scipy.interpolate import LinearNDInterpolator

    H, W = s.shape
    f = LinearNDInterpolator(v[:, ::-1].astype(float), s.z[v[:, 0], v[:, 1]])
    rr, cc = np.mgrid[0:H, 0:W]
    err = np.abs(f(cc.ravel().astype(float), rr.ravel().astype(float)) - s.z.ravel())
    err[~s.valid.ravel()] = -1
    err[v[:, 0] * W + v[:, 1]] = -np.inf
    order = sorted(range(H * W), key=lambda i: (-err[i], i))
    extra = np.array(order[: n - len(v)])
    return np.r_[v, np.c_[extra // W, extra % W]]


def test_an_evaluation_budget_cuts_greedy_short_and_tops_up_to_n():
    rng = np.random.default_rng(14)
    s = GridSurface.from_array(random_surface(rng, 30, 35))
    n, budget = 90, 30
    r = surfopt.optimize(s, n, method="greedy", max_evaluations=budget)
    assert r.info["stopped_by"] == "max_evaluations" and r.info["topped_up"] == n - 4 - budget
    assert r.n_vertices == n and len(np.unique(r.vertices_rc, axis=0)) == n
    assert r.evaluations == budget
    # The first 4 + budget points are greedy's prefix; the rest follow the top-up rule.
    prefix, _, _ = greedy_insert(s, 4 + budget)
    want = _top_up_naive(s, prefix, n)
    assert {tuple(p) for p in r.vertices_rc} == {tuple(p) for p in want}
    assert r.sse == pytest.approx(surfopt.sse(s, r.vertices_rc), rel=1e-12)


def test_a_time_limit_cuts_greedy_short_and_still_gives_n_valid_points():
    rng = np.random.default_rng(16)
    z = random_surface(rng, 60, 70, holes=True)
    s = GridSurface.from_array(z)
    r = surfopt.optimize(s, 600, method="greedy", time_limit=1e-9)
    assert r.info["stopped_by"] == "time_limit" and r.info["topped_up"] > 0
    assert r.n_vertices == 600 and len(np.unique(r.vertices_rc, axis=0)) == 600
    assert s.valid[r.vertices_rc[:, 0], r.vertices_rc[:, 1]].all()


def test_max_error_threshold_stops_at_the_first_mesh_below_it():
    rng = np.random.default_rng(15)
    s = GridSurface.from_array(random_surface(rng, 30, 30))
    for variant in ("max_error", "sse"):
        tin = Tin(s, hull_points(s.valid), capacity=120, variant=variant)
        errs = {}
        while True:
            errs[tin.n_vertices] = surfopt.evaluate(s, tin.vertices_rc(), tin.triangles()).max_error
            if tin.n_vertices == 120:
                break
            tin.run(tin.n_vertices + 1)
        ks = sorted(errs)
        k0 = max(k for k in ks if k > 30 and errs[k] < min(errs[j] for j in ks if j < k) - 1e-9)
        thr = 0.5 * (errs[k0] + min(errs[j] for j in ks if j < k0))
        v, tris, _ = greedy_insert(s, 400, variant, max_error=thr)
        # Insertion stops at the first of its meshes below the threshold (pydelatin's rule);
        # the mesh reported is the vertex set's Delaunay triangulation fitted to the least
        # max error (ties="max_error"), which the insertion mesh's own ties bound: the
        # threshold still holds on it, checked point by point.
        assert len(v) == k0
        np.testing.assert_array_equal(v, tin.vertices_rc()[:k0])
        assert errs[k0] <= thr
        assert same_triangles(tris, delaunay(v, s, ties="max_error"))
        assert_fits(s, v, tris, "max_error")
        assert naive_sse(s.z, s.valid, v, tris)[1] <= thr * (1 + 1e-12)
    solve = registry.get("greedy")
    r = solve(Problem(s, 400), rng=None, termination=Termination(), max_error=1e9)
    assert len(r.vertices_rc) == 4 and r.info["stopped_early"]


def test_bad_options():
    s = GridSurface.from_array(np.random.default_rng(0).random((10, 10)))
    with pytest.raises(ParameterError, match="variant"):
        surfopt.optimize(s, 10, method="greedy", variant="best")
    with pytest.raises(ParameterError, match="max_error"):
        surfopt.optimize(s, 10, method="greedy", max_error=-1)
    with pytest.raises(ParameterError, match="n"):
        greedy_insert(s)


def _delatin_points(z, n):
    from pydelatin import Delatin

    d = Delatin(z, max_points=n, max_error=0.0)
    p = d.vertices
    # pydelatin's y runs up from the last row
    return np.c_[z.shape[0] - 1 - p[:, 1], p[:, 0]].astype(np.int64), d.triangles.astype(np.int64)


def test_against_pydelatin_on_jacksboro(jacksboro):
    z = jacksboro.astype(np.float64)
    s = GridSurface.from_array(z)
    n = 1000
    greedy_insert(s, 50)  # a first run (imports, caches) is not timed
    _delatin_points(z, 50)
    ours_t, theirs_t = [], []
    for _ in range(3):
        t0 = time.perf_counter()
        v, tris, _ = greedy_insert(s, n)
        ours_t.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        pv, ptris = _delatin_points(z, n)
        theirs_t.append(time.perf_counter() - t0)
    assert len(pv) == n and len(v) == n
    ours = surfopt.evaluate(s, v, tris)
    theirs = surfopt.evaluate(s, pv, ptris)  # pydelatin's own mesh
    assert ours.max_error <= 1.10 * theirs.max_error
    assert ours.sse <= 1.10 * theirs.sse
    assert np.median(ours_t) <= 10 * np.median(theirs_t)


@pytest.mark.parametrize("threshold", [150.0, 60.0])
def test_golden_counts_against_pydelatin_error_threshold(jacksboro, threshold):
    """Stopping at a max error gives pydelatin's exact point and triangle counts (delatin-style
    golden test, with pydelatin as the independent source of the counts)."""
    from pydelatin import Delatin

    z = jacksboro.astype(np.float64)
    d = Delatin(z, max_error=threshold)
    v, tris, _ = greedy_insert(GridSurface.from_array(z), z.size, max_error=threshold)
    assert (len(v), len(tris)) == (len(d.vertices), len(d.triangles))
    r = surfopt.optimize(GridSurface.from_array(z), z.size, method="greedy", max_error=threshold)
    assert r.n_vertices == len(d.vertices) and r.info["stopped_early"]


@pytest.mark.parametrize("k", [0, 1, 7, 50, 199, 200])
def test_largest_first_is_the_sorted_prefix_with_ties_by_index(k):
    from surfopt.optimize.fill import largest_first

    rng = np.random.default_rng(k)
    values = rng.integers(0, 6, 200).astype(float)  # ties everywhere
    values[rng.integers(0, 200, 5)] = -np.inf
    want = sorted(range(200), key=lambda i: (-values[i], i))[:k]
    assert largest_first(values, k).tolist() == want
