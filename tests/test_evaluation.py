"""The evaluator (Eq. 1) against its naive twin, scipy, hand examples and properties."""

import numpy as np
import pytest
from scipy.spatial import Delaunay

import surfopt
from conftest import random_selection, random_surface
from naive import assert_delaunay, naive_sse, scipy_sse
from surfopt.evaluation.eq1 import delaunay, evaluate
from surfopt.exceptions import ParameterError
from surfopt.optimize.problem import hull_points


def rel(a, b):
    return abs(a - b) / max(abs(b), 1e-300)


@pytest.mark.parametrize("seed", range(6))
def test_matches_naive_and_scipy_on_random_meshes(seed):
    rng = np.random.default_rng(seed)
    H, W = rng.integers(8, 40, size=2)
    z = random_surface(rng, H, W)
    s = surfopt.GridSurface.from_array(z)
    v = random_selection(rng, s.valid, int(rng.integers(3, H * W // 4)))
    ev = evaluate(s, v)
    want, want_max, uncovered = naive_sse(s.z, s.valid, v, delaunay(v, s))
    assert uncovered == 0 and ev.uncovered == 0
    assert rel(ev.sse, want) < 1e-9
    assert rel(ev.max_error, want_max) < 1e-9
    assert_delaunay(v, ev.triangles)
    # Qhull breaks cocircular ties its own way: the evaluator on Qhull's triangles is scipy.
    sp, sp_uncovered = scipy_sse(s.z, s.valid, v)
    assert sp_uncovered == 0
    vs = v[np.lexsort((v[:, 1], v[:, 0]))]
    qhull = Delaunay(vs[:, ::-1].astype(float)).simplices
    assert rel(evaluate(s, vs, qhull).sse, sp) < 1e-9
    assert rel(surfopt.sse(s, v), want) < 1e-9
    assert ev.per_triangle.sum() == pytest.approx(ev.sse, rel=1e-12)
    assert (ev.per_triangle >= 0).all()


def test_hand_example_two_triangles():
    # z = 0 except a bump of 3 at the centre of a 3x3 grid; the 4 corners as vertices.
    z = np.zeros((3, 3))
    z[1, 1] = 3.0
    s = surfopt.GridSurface.from_array(z)
    ev = evaluate(s, [[0, 0], [0, 2], [2, 0], [2, 2]])
    assert ev.sse == 9.0 and ev.max_error == 3.0 and ev.rmse == pytest.approx(1.0)
    assert ev.per_triangle.sum() == 9.0 and len(ev.per_triangle) == 2
    # Adding the centre removes all error.
    assert evaluate(s, [[0, 0], [0, 2], [2, 0], [2, 2], [1, 1]]).sse == 0.0


def test_hand_example_tilted_diagonal():
    # On a 2x3 grid with corners only, z(r, c) = r*c is bilinear: the single interior edge point
    # values are interpolated along the diagonal, computed by hand.
    z = np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 2.0]])
    s = surfopt.GridSurface.from_array(z)
    v = np.array([[0, 0], [0, 2], [1, 0], [1, 2]])
    tris = delaunay(v, s)
    ev = evaluate(s, v, tris)
    # Points (0,1) and (1,1) are the only non-vertices; each lies on a triangle edge along the
    # top or bottom row, where interpolation is linear along that row: 0 and 1 -> zero error.
    assert ev.sse == pytest.approx(0.0, abs=1e-15)
    z2 = z.copy()
    z2[0, 1] = 0.5
    ev2 = evaluate(surfopt.GridSurface.from_array(z2), v, tris)
    assert ev2.sse == pytest.approx(0.25)


def test_plane_has_zero_error_whatever_the_points():
    rng = np.random.default_rng(3)
    rr, cc = np.mgrid[0:30, 0:25]
    s = surfopt.GridSurface.from_array(0.3 * rr - 1.7 * cc + 4.0)
    for _ in range(5):
        v = random_selection(rng, s.valid, 20)
        ev = evaluate(s, v)
        assert ev.sse < 1e-18 * s.n_points and ev.max_error < 1e-10


def test_constant_offset_and_point_order_change_nothing():
    rng = np.random.default_rng(4)
    z = random_surface(rng, 25, 31)
    s = surfopt.GridSurface.from_array(z)
    v = random_selection(rng, s.valid, 60)
    base = evaluate(s, v).sse
    assert rel(evaluate(surfopt.GridSurface.from_array(z + 1234.5), v).sse, base) < 1e-7
    for _ in range(3):
        assert evaluate(s, v[rng.permutation(len(v))]).sse == base


def test_cocircular_lattice_points():
    # Every 2x2 cell of a lattice is cocircular: the Delaunay triangulation is not unique.
    rng = np.random.default_rng(5)
    z = random_surface(rng, 21, 21)
    s = surfopt.GridSurface.from_array(z)
    rr, cc = np.mgrid[0:21:5, 0:21:5]
    v = np.c_[rr.ravel(), cc.ravel()]
    ev = evaluate(s, v)
    want, _, unc = naive_sse(s.z, s.valid, v, delaunay(v, s))
    assert unc == 0 and ev.uncovered == 0
    assert rel(ev.sse, want) < 1e-9
    assert len(delaunay(v, s)) == 2 * 4 * 4  # a full lattice: two triangles per cell


def test_collinear_rows():
    # Points on a few full rows only: many collinear points per row, thin triangles between.
    rng = np.random.default_rng(6)
    z = random_surface(rng, 12, 40)
    s = surfopt.GridSurface.from_array(z)
    v = np.array([(r, c) for r in (0, 5, 11) for c in range(0, 40, 3)] + [(r, 38) for r in (0, 11)])
    ev = evaluate(s, v)
    want, _, unc = naive_sse(s.z, s.valid, v, delaunay(v, s))
    assert unc == 0 and ev.uncovered == 0
    assert rel(ev.sse, want) < 1e-9


def test_all_points_selected_gives_zero():
    rng = np.random.default_rng(7)
    s = surfopt.GridSurface.from_array(random_surface(rng, 9, 11))
    rr, cc = np.mgrid[0:9, 0:11]
    assert evaluate(s, np.c_[rr.ravel(), cc.ravel()]).sse == 0.0


def test_masked_grid_hull_covers_every_valid_point():
    rng = np.random.default_rng(8)
    z = random_surface(rng, 30, 40, holes=True)
    z[:4, :6] = np.nan  # a missing corner
    s = surfopt.GridSurface.from_array(z)
    hull = hull_points(s.valid)
    assert s.valid[hull[:, 0], hull[:, 1]].all()
    free = s.valid.copy()
    free[hull[:, 0], hull[:, 1]] = False
    extra = random_selection(rng, free, 40, corners=False)
    v = np.concatenate([hull, extra])
    ev = evaluate(s, v, error_map=True)
    want, want_max, unc = naive_sse(s.z, s.valid, v, delaunay(v, s))
    assert ev.uncovered == 0 and unc == 0
    assert rel(ev.sse, want) < 1e-9 and rel(ev.max_error, want_max) < 1e-9
    assert np.isnan(ev.error_map[~s.valid]).all()
    assert np.nansum(ev.error_map**2) == pytest.approx(ev.sse, rel=1e-12)


def test_given_vertex_heights():
    rng = np.random.default_rng(9)
    s = surfopt.GridSurface.from_array(random_surface(rng, 15, 15))
    v = random_selection(rng, s.valid, 20)
    vz = rng.normal(size=len(v))
    tris = delaunay(v, s)
    ev = evaluate(s, v, tris, vertices_z=vz)
    want, _, _ = naive_sse(s.z, s.valid, v, tris, vertices_z=vz)
    assert rel(ev.sse, want) < 1e-9


def test_bad_selections_are_named():
    s = surfopt.GridSurface.from_array(np.zeros((5, 5)))
    with pytest.raises(ParameterError, match="one line"):
        evaluate(s, [[0, 0], [1, 1], [2, 2], [4, 4]])
    with pytest.raises(ParameterError, match="outside"):
        evaluate(s, [[0, 0], [0, 4], [9, 0]])
    with pytest.raises(ParameterError, match="repeated"):
        evaluate(s, [[0, 0], [0, 4], [4, 0], [0, 0]])
    z = np.zeros((5, 5))
    z[2, 2] = np.nan
    with pytest.raises(ParameterError, match="no-data"):
        evaluate(surfopt.GridSurface.from_array(z), [[0, 0], [0, 4], [4, 0], [2, 2]])


# One triangulation of a vertex set: every method reports the SSE and triangles of the
# evaluator's canonical Delaunay triangulation, on the paper's 30 x 30 function, whose grid
# points are cocircular everywhere.
METHOD_RUNS = [
    ("greedy", {}),
    ("greedy", {"variant": "sse"}),
    ("ega", {"max_evaluations": 300}),
    ("ega", {"preset": "paper", "generations": 2}),
    ("fga", {"generations": 2}),
    ("uniform", {}),
    ("random", {}),
    ("pydelatin", {}),
]


def tri_set(vertices_rc, tris):
    """Triangles as a set of sorted (row, col) triples (vertex ids do not matter)."""
    v = np.asarray(vertices_rc)
    return {tuple(sorted(map(tuple, v[t].tolist()))) for t in np.asarray(tris)}


def test_every_registered_method_is_covered():
    from surfopt.optimize import registry

    assert {m for m, _ in METHOD_RUNS} == set(registry.names())


@pytest.mark.parametrize("method, options", METHOD_RUNS)
def test_a_vertex_set_has_one_sse_whatever_the_method(method, options):
    from surfopt.optimize import optimize
    from surfopt.workflows.paper import function_surface

    s = function_surface(30)
    res = optimize(s, 60, method=method, seed=1, **options)
    assert surfopt.sse(s, res.vertices_rc) == res.sse
    assert tri_set(res.vertices_rc, res.triangles) == tri_set(
        res.vertices_rc, delaunay(res.vertices_rc, s)
    )
    # ... and whatever the points' order.
    perm = np.random.default_rng(0).permutation(len(res.vertices_rc))
    assert surfopt.sse(s, res.vertices_rc[perm]) == res.sse


def test_refine_with_lsq_heights_keeps_the_one_triangulation():
    from surfopt.optimize import optimize
    from surfopt.workflows.paper import function_surface

    s = function_surface(30)
    res = optimize(s, 60, method="uniform", heights="lsq")
    assert res.vertices_z is not None
    assert tri_set(res.vertices_rc, res.triangles) == tri_set(
        res.vertices_rc, delaunay(res.vertices_rc, s)
    )
    ev = evaluate(s, res.vertices_rc, vertices_z=res.vertices_z)
    assert ev.sse == pytest.approx(res.sse, rel=1e-9)
    assert ev.sse <= surfopt.sse(s, res.vertices_rc)  # least-squares heights never worse
