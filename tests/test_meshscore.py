"""The general mesh evaluator: against Eq. (1), its naive twin, and hand-counted gaps and folds."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

from conftest import random_surface
from naive import naive_mesh_heights
from surfopt import GridSurface, ParameterError, evaluate
from surfopt.evaluation.eq1 import delaunay
from surfopt.evaluation.meshscore import mesh_heights, score_mesh, score_result
from surfopt.optimize.problem import hull_points


def xyz(surface, v_rc, vz=None):
    vz = surface.z[v_rc[:, 0], v_rc[:, 1]] if vz is None else vz
    return np.c_[v_rc[:, 1], v_rc[:, 0], vz].astype(float)


def selection(rng, surface, k):
    fixed = hull_points(surface.valid)
    flat = np.flatnonzero(surface.valid)
    pick = rng.choice(flat, size=k, replace=False)
    W = surface.shape[1]
    return np.unique(np.concatenate([fixed, np.c_[pick // W, pick % W]]), axis=0)


@pytest.mark.parametrize("holes", [False, True])
def test_on_grid_delaunay_reproduces_evaluate(holes):
    rng = np.random.default_rng(3)
    for _ in range(12):
        H, W = (int(x) for x in rng.integers(4, 30, 2))
        s = GridSurface.from_array(random_surface(rng, H, W, holes=holes))
        v = selection(rng, s, int(rng.integers(1, max(2, s.n_valid // 4))))
        tris = delaunay(v)
        ev = evaluate(s, v, tris)
        sc = score_mesh(s, xyz(s, v), tris)
        assert sc.sse == pytest.approx(ev.sse, rel=1e-12, abs=1e-12)
        assert sc.max_error == pytest.approx(ev.max_error, rel=1e-12, abs=1e-12)
        assert sc.gaps == ev.uncovered == 0
        assert (sc.folds, sc.overlaps, sc.degenerate, sc.gap_sse) == (0, 0, 0, 0.0)
        assert sc.n_vertices == len(v) and sc.n_triangles == len(tris)


def test_vertices_z_and_orientation_and_order_do_not_matter():
    rng = np.random.default_rng(5)
    s = GridSurface.from_array(random_surface(rng, 20, 25))
    v = selection(rng, s, 30)
    tris = delaunay(v)
    vz = rng.normal(size=len(v))
    ev = evaluate(s, v, tris, vertices_z=vz)
    sc = score_mesh(s, xyz(s, v, vz), tris)
    assert sc.sse == pytest.approx(ev.sse, rel=1e-12)
    # every triangle wound the other way, in another order: same figures, still no folds
    flipped = tris[rng.permutation(len(tris))][:, [0, 2, 1]]
    sc2 = score_mesh(s, xyz(s, v, vz), flipped)
    assert sc2.sse == pytest.approx(sc.sse, rel=1e-12)
    assert (sc2.folds, sc2.overlaps, sc2.gaps) == (0, 0, 0)
    # a constant added to the grid and to the mesh changes nothing
    s3 = s.with_z(s.z + 1000.0)
    sc3 = score_mesh(s3, xyz(s, v, vz + 1000.0), tris)
    assert sc3.sse == pytest.approx(sc.sse, rel=1e-8)


def test_integer_mesh_owns_each_point_once_like_the_naive_twin():
    """Shared edges and vertices through grid points: the fill rule gives each point one owner."""
    rng = np.random.default_rng(7)
    for _ in range(4):
        H, W = (int(x) for x in rng.integers(5, 14, 2))
        s = GridSurface.from_array(random_surface(rng, H, W))
        v = selection(rng, s, int(rng.integers(2, 12)))
        tris = delaunay(v)
        height, count, covered, _ = mesh_heights(s, xyz(s, v), tris)
        n_height, n_count, n_covered = naive_mesh_heights(s.z, s.valid, xyz(s, v), tris)
        assert covered.all() and n_covered.all()
        np.testing.assert_array_equal(count, n_count)
        assert count.max() == 1
        # the grid's last row and column lie on the border: the nudge leaves the mesh there
        assert (count[:-1, :-1] == 1).all()
        np.testing.assert_allclose(height, n_height, rtol=1e-12, atol=1e-12)


def test_float_meshes_match_the_naive_twin():
    """Off-grid vertices, a jittered lattice and a soup of overlapping triangles."""
    rng = np.random.default_rng(11)
    H, W = 13, 17
    s = GridSurface.from_array(random_surface(rng, H, W, holes=True))
    # a jittered lattice, slightly inside the grid (so its border leaves gaps)
    gy, gx = np.mgrid[0.3 : H - 1.2 : 5j, 0.4 : W - 1.1 : 6j]
    pts = np.c_[gx.ravel(), gy.ravel()] + rng.uniform(-0.4, 0.4, (gx.size, 2))
    lattice = (np.c_[pts, rng.normal(size=len(pts))], Delaunay(pts).simplices)
    soup_v = np.c_[rng.uniform(-2, W + 1, 24), rng.uniform(-2, H + 1, 24), rng.normal(size=24)]
    soup = (soup_v, rng.integers(0, 24, (14, 3)))
    for verts, tris in (lattice, soup):
        height, count, covered, _ = mesh_heights(s, verts, tris)
        n_height, n_count, n_covered = naive_mesh_heights(s.z, s.valid, verts, tris)
        np.testing.assert_array_equal(covered, n_covered)
        np.testing.assert_array_equal(count, n_count)
        np.testing.assert_allclose(height, n_height, rtol=1e-9, atol=1e-9)
    assert n_count.max() >= 2  # the soup does overlap


def test_hole_in_the_mesh_counts_one_gap_and_penalises_it():
    """5x5 grid, all triangles touching (2, 2) removed: that point alone is uncovered."""
    z = np.zeros((5, 5))
    z[2, 2] = 10.0
    s = GridSurface.from_array(z)
    rr, cc = np.mgrid[0:5, 0:5]
    verts = np.c_[cc.ravel(), rr.ravel(), z.ravel()].astype(float)
    idx = np.arange(25).reshape(5, 5)
    tris = []
    for r in range(4):
        for c in range(4):
            a, b, d, e = idx[r, c], idx[r, c + 1], idx[r + 1, c], idx[r + 1, c + 1]
            tris += [[a, e, b], [a, d, e]]
    tris = np.array(tris)
    whole = score_mesh(s, verts, tris)
    assert (whole.sse, whole.gaps) == (0.0, 0)
    holed = tris[~(tris == idx[2, 2]).any(axis=1)]
    sc = score_mesh(s, verts, holed, error_map=True)
    assert sc.gaps == 1 and sc.gap_mask[2, 2] and sc.gap_mask.sum() == 1
    # the nearest covered points (distance 1) all have mesh height 0: error 10
    assert sc.sse == sc.gap_sse == 100.0
    assert sc.max_error == 10.0 and sc.error_map[2, 2] == 10.0
    assert (sc.folds, sc.overlaps) == (0, 0)
    assert sc.n_vertices == 24


def test_shrunken_border_is_penalised_by_the_nearest_covered_height():
    H, W = 6, 8
    rr, cc = np.mgrid[0:H, 0:W].astype(float)
    z = 3.0 * cc + rr  # a plane: the mesh is exact where it covers
    s = GridSurface.from_array(z)
    # the mesh stops at column W - 2
    v = np.array([[0, 0], [0, W - 2], [H - 1, 0], [H - 1, W - 2]])
    sc = score_mesh(s, xyz(s, v), delaunay(v), error_map=True)
    assert sc.gaps == H and sc.gap_mask[:, -1].all()
    # each gap's nearest covered point is one column left: error = 3 there
    np.testing.assert_allclose(sc.error_map[:, -1], 3.0)
    assert sc.sse == pytest.approx(9.0 * H) and sc.gap_sse == pytest.approx(9.0 * H)
    assert sc.rmse == pytest.approx(np.sqrt(9.0 * H / (H * W)))


def test_folded_triangle_counted_and_scored_pessimistically():
    """T1 = A(0,0) B(4,0) C(0,4); T2 = B C D(1,1) lies inside it, wound the other way.

    Hand count on the 5x5 grid: T2 is 1 fold; (1,1), (2,1), (1,2) are owned by both (3
    overlaps); the 10 points with x + y > 4 are gaps. T2's plane is 2.5 (4 - x - y), so the
    pessimistic heights are 5, 2.5, 2.5 against z = 0; gaps take the height 0 of the
    hypotenuse's points.
    """
    s = GridSurface.from_array(np.zeros((5, 5)))
    verts = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0], [1, 1, 5]], dtype=float)
    tris = np.array([[0, 1, 2], [1, 3, 2]])
    sc = score_mesh(s, verts, tris, error_map=True)
    assert sc.folds == 1
    assert sc.overlaps == 3
    assert sc.gaps == 10
    assert sc.sse == pytest.approx(25 + 6.25 + 6.25)
    assert sc.gap_sse == 0.0 and sc.max_error == pytest.approx(5.0)
    np.testing.assert_allclose(sc.error_map[[1, 1, 2], [1, 2, 1]], [-5.0, -2.5, -2.5])


def test_degenerate_triangles_cover_nothing():
    s = GridSurface.from_array(np.zeros((4, 4)))
    verts = np.array([[0, 0, 0], [3, 3, 1], [1, 1, 2], [0, 3, 0]], dtype=float)
    sc = score_mesh(s, verts, [[0, 1, 2], [0, 0, 3]])
    assert sc.degenerate == 2 and sc.gaps == 16
    # nothing covered: the gap heights come from the nearest vertex
    assert np.isfinite(sc.sse)


def test_greedy_on_a_jacksboro_crop(jacksboro):
    import surfopt

    s = GridSurface.from_array(jacksboro[100:180, 150:260].astype(float))
    r = surfopt.optimize(s, 90, method="greedy")
    sc = score_result(s, r)
    assert sc.sse == pytest.approx(r.sse, rel=1e-12)
    assert (sc.gaps, sc.folds, sc.overlaps, sc.n_vertices) == (0, 0, 0, 90)


@pytest.mark.parametrize(
    "verts, tris, word",
    [
        ([[0, 0, 0], [1, 0, 0]], [[0, 1, 0]], "vertices"),
        ([[0, 0, np.nan], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]], "finite"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 3]], "do not exist"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], np.zeros((0, 3), int), "none"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0.0, 1.0, 2.0]], "integer"),
    ],
)
def test_bad_meshes_name_the_argument(verts, tris, word):
    s = GridSurface.from_array(np.zeros((3, 3)))
    with pytest.raises(ParameterError, match=word):
        score_mesh(s, verts, tris)
