"""Data-dependent triangulation: the order-free ownership rule, exact flip deltas, validity."""

import numpy as np
import pytest

from conftest import random_selection, random_surface
from naive import naive_owned_sse
from surfopt import GridSurface
from surfopt.engine import _fixed, _raster
from surfopt.engine.ddt import Ddt, adjacency, ddt
from surfopt.evaluation.eq1 import delaunay, evaluate
from surfopt.evaluation.meshscore import score_mesh
from surfopt.exceptions import ParameterError


def _vmap(shape, v):
    m = np.full(shape, -1, dtype=np.int64)
    m[v[:, 0], v[:, 1]] = np.arange(len(v))
    return m


def _scrambled(rng, s, v, flips=200):
    """A valid but far from Delaunay triangulation: random convex flips."""
    d = Ddt(s, v, delaunay(v))
    from surfopt.engine.ddt import do_flip

    for _ in range(flips):
        t = int(rng.integers(len(d.tv)))
        e = int(rng.integers(3))
        u = d.tn[t, e]
        if u < 0:
            continue
        a, b, c = d.tv[t, e], d.tv[t, (e + 1) % 3], d.tv[t, (e + 2) % 3]
        dd = [w for w in d.tv[u] if w not in (a, b, c)][0]

        def o(p, q, r):
            return (v[q, 1] - v[p, 1]) * (v[r, 0] - v[p, 0]) - (v[r, 1] - v[p, 1]) * (
                v[q, 0] - v[p, 0]
            )

        if o(a, b, dd) > 0 and o(a, dd, c) > 0:
            do_flip(d.tv, d.tn, d.t_sse, t, e, 0.0, 0.0)
    return d.triangles()


@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_matches_naive_twin(seed):
    rng = np.random.default_rng(seed)
    z = random_surface(rng, 14, 17, holes=seed == 1)
    s = GridSurface.from_array(z)
    v = random_selection(rng, s.valid, 12)
    v = v[s.valid[v[:, 0], v[:, 1]]]
    v = np.unique(np.r_[v, [[0, 0], [0, 16], [13, 0], [13, 16]]], axis=0)
    tris = _scrambled(rng, GridSurface.from_array(np.nan_to_num(z)), v)
    hull = adjacency(tris) < 0
    vz = np.nan_to_num(z)[v[:, 0], v[:, 1]] + rng.normal(size=len(v))
    got, _ = _fixed.all_tri_sse(
        s.z, s.valid, _vmap(s.shape, v), v[:, 0].copy(), v[:, 1].copy(), vz, tris, hull
    )
    want = naive_owned_sse(s.z, s.valid, v, tris, hull, vz)
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-9)


def test_every_point_owned_once_on_any_triangulation():
    rng = np.random.default_rng(3)
    s = GridSurface.from_array(random_surface(rng, 40, 33))
    for v in (
        random_selection(rng, s.valid, 60),
        np.array([[0, 0], [0, 32], [39, 0], [39, 32], [0, 10], [20, 32]]),
    ):
        for tris in (delaunay(v), _scrambled(rng, s, v)):
            counts = np.zeros(s.shape, dtype=np.int64)
            tris = np.ascontiguousarray(tris)
            # owner_counts indexes edge k (corner k -> k + 1): adjacency's entry k + 2.
            hull = np.ascontiguousarray((adjacency(tris) < 0)[:, [2, 0, 1]])
            _raster.owner_counts(v[:, 0].copy(), v[:, 1].copy(), tris, hull, counts)
            expect = np.ones(s.shape, dtype=np.int64)
            expect[v[:, 0], v[:, 1]] = 0
            np.testing.assert_array_equal(counts, expect)


def _check_valid(s, v, tris, hull_area):
    p = v[tris][:, :, ::-1].astype(float)  # (x, y)
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    assert (area2 > 0).all()  # all counter-clockwise, none degenerate
    assert area2.sum() / 2 == pytest.approx(hull_area)
    np.testing.assert_array_equal(np.unique(tris), np.arange(len(v)))  # exactly the vertex set
    sc = score_mesh(s, np.c_[v[:, 1], v[:, 0], s.z[v[:, 0], v[:, 1]]], tris)
    assert sc.folds == 0 and sc.gaps == 0 and sc.overlaps == 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ddt_lowers_sse_and_stays_valid(seed):
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(seed)
    s = GridSurface.from_array(random_surface(rng, 48, 41))
    v = random_selection(rng, s.valid, 80)
    start = delaunay(v)
    e0 = evaluate(s, v, start).sse
    d = Ddt(s, v, start)
    assert d.sse() == pytest.approx(e0, rel=1e-12)
    flips = d.optimize()
    tris = d.triangles()
    ev = evaluate(s, v, tris)
    assert flips > 0
    assert ev.sse < e0
    # The order-free per-triangle sums add up to the one evaluator's Eq. (1).
    assert d.t_sse.sum() == pytest.approx(ev.sse, rel=1e-10)
    assert ev.uncovered == 0
    _check_valid(s, v, tris, ConvexHull(v[:, ::-1].astype(float)).volume)
    # Adjacency stays consistent through the flips.
    np.testing.assert_array_equal(d.tn, adjacency(tris))
    # LOP's end: no single flip helps any more.
    d2 = Ddt(s, v, tris)
    assert d2.optimize() == 0


def test_ddt_with_heights_and_function():
    rng = np.random.default_rng(5)
    s = GridSurface.from_array(random_surface(rng, 30, 30))
    v = random_selection(rng, s.valid, 40)
    vz = s.z[v[:, 0], v[:, 1]] + rng.normal(size=len(v))
    t0 = delaunay(v)
    tris, flips = ddt(s, v, t0, vz)
    assert evaluate(s, v, tris, vertices_z=vz).sse <= evaluate(s, v, t0, vertices_z=vz).sse
    d = Ddt(s, v, tris, vz)
    assert d.sse() == pytest.approx(evaluate(s, v, tris, vertices_z=vz).sse, rel=1e-10)


def test_adjacency_rejects_non_manifold():
    tris = np.array([[0, 1, 2], [0, 1, 3], [1, 0, 4], [0, 1, 5]])
    with pytest.raises(ParameterError):
        adjacency(tris)
    with pytest.raises(ParameterError):
        adjacency(np.array([[0, 1, 2], [0, 1, 3]]))  # same direction twice: overlap
