"""Least-squares vertex heights: the minimiser of Eq. (1) on a fixed triangulation."""

import numpy as np
import pytest

from conftest import random_selection, random_surface
from naive import naive_design
from surfopt import GridSurface
from surfopt.engine.ddt import ddt
from surfopt.evaluation.eq1 import delaunay, evaluate
from surfopt.optimize.lsq import lsq_heights, normal_equations


@pytest.mark.parametrize("seed,holes", [(0, False), (1, True), (2, False)])
def test_matches_dense_lstsq(seed, holes):
    rng = np.random.default_rng(seed)
    s = GridSurface.from_array(random_surface(rng, 13, 16, holes=holes))
    v = random_selection(rng, s.valid, 10)
    v = v[s.valid[v[:, 0], v[:, 1]]]
    tris = delaunay(v) if seed != 2 else ddt(s, v, delaunay(v))[0]
    A, rhs = naive_design(s.z, s.valid, v, tris)
    want = np.linalg.lstsq(A, rhs, rcond=None)[0]
    got = lsq_heights(s, v, tris)
    np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-8)
    G, b, zz = normal_equations(s, v, tris)
    np.testing.assert_allclose(G.toarray(), A.T @ A, atol=1e-9)
    np.testing.assert_allclose(b, A.T @ rhs, atol=1e-9)
    # the SSE identity zz - 2 b.h + h.G h is Eq. (1) measured by the evaluator
    e = evaluate(s, v, tris, vertices_z=got).sse
    assert zz - 2 * b @ got + got @ (G @ got) == pytest.approx(e, rel=1e-8)


@pytest.mark.parametrize("seed", range(4))
def test_never_above_grid_heights(seed):
    rng = np.random.default_rng(10 + seed)
    s = GridSurface.from_array(random_surface(rng, 40, 37, holes=seed % 2 == 1))
    v = random_selection(rng, s.valid, 50, corners=False)
    from surfopt.optimize.problem import hull_points

    v = np.unique(np.r_[v, hull_points(s.valid)], axis=0)
    for tris in (delaunay(v), ddt(s, v, delaunay(v))[0]):
        h = lsq_heights(s, v, tris)
        e_grid = evaluate(s, v, tris).sse
        e_lsq = evaluate(s, v, tris, vertices_z=h).sse
        assert e_lsq <= e_grid * (1 + 1e-12)
        # a minimiser: nudging any height raises the error
        for k in rng.choice(len(v), 3, replace=False):
            h2 = h.copy()
            h2[k] += 0.01
            assert evaluate(s, v, tris, vertices_z=h2).sse > e_lsq


def test_plane_is_exact():
    yy, xx = np.mgrid[0:20, 0:25]
    s = GridSurface.from_array(3.0 * xx - 2.0 * yy + 7.0)
    v = np.array([[0, 0], [0, 24], [19, 0], [19, 24], [9, 11]])
    h = lsq_heights(s, v, delaunay(v))
    np.testing.assert_allclose(h, s.z[v[:, 0], v[:, 1]], atol=1e-9)
