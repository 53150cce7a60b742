"""The engine (surfopt.engine) against slow, obvious twins: ownership, SSE, candidates,
Delaunay, removal, moves, local search, the canonical triangulation."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_surface
from naive import (
    assert_delaunay,
    hull_edges,
    naive_covered,
    naive_hilbert,
    naive_owned,
    naive_residual,
    naive_weight,
)
from naive_ties import assert_fits
from surfopt import engine as _tin
from surfopt import evaluate
from surfopt.engine import Tin
from surfopt.engine import _tin as compiled
from surfopt.exceptions import ParameterError
from surfopt.grid import GridSurface
from surfopt.optimize.problem import hull_points

# ----------------------------------------------------------------------------- naive twins


def check_invariants(tin, *, naive=True):
    """Everything a TIN promises, each against an independent reference."""
    s = tin.surface
    v, tris = tin.vertices_rc(), tin.triangles()
    assert len(np.unique(v, axis=0)) == len(v)
    assert_delaunay(v, tris)
    # Each grid point of the hull is owned once: by a vertex or by exactly one triangle.
    counts = tin.owner_counts()
    vmask = np.zeros(s.shape, dtype=np.int64)
    vmask[v[:, 0], v[:, 1]] = 1
    np.testing.assert_array_equal(counts + vmask, naive_covered(s.shape, v, tris))
    ev = evaluate(s, v, tris)
    assert ev.uncovered == 0
    assert tin.owned_points().sum() + len(v) == np.count_nonzero(s.valid & (counts + vmask > 0))
    assert tin.sse() == pytest.approx(ev.sse, rel=1e-9, abs=1e-12)
    assert tin.state.total == pytest.approx(ev.sse, rel=1e-6, abs=1e-9)
    tin.check()  # twins, vertex map, heaps, queues
    if not naive:
        return
    owned = naive_owned(s, v, tris)
    st = tin.state
    npts, sse, err = st.per_triangle("t_npts"), st.per_triangle("t_sse"), st.per_triangle("t_err")
    cand_r, cand_c, hpos = (
        st.per_triangle("cand_r"),
        st.per_triangle("cand_c"),
        st.per_triangle("hpos"),
    )
    for k, pts in enumerate(owned):
        pts = [p for p in pts if s.valid[p]]
        res = np.array([naive_residual(s, v, tris[k], r, c) for r, c in pts])
        assert npts[k] == len(pts)
        assert sse[k] == pytest.approx(float((res**2).sum()), rel=1e-9, abs=1e-12)
        if pts:
            # The candidate is a point of largest abs residual (an exact tie may go either
            # way by the rounding of the plane's evaluation).
            cand = (int(cand_r[k]), int(cand_c[k]))
            assert cand in pts
            e = np.abs(res[pts.index(cand)])
            assert e == pytest.approx(np.abs(res).max(), rel=1e-9, abs=1e-15)
            assert err[k] == pytest.approx(np.abs(res).max(), rel=1e-9)
        else:
            assert hpos[k] == -1


def random_short_move(rng, tin, radius=1):
    """A random movable vertex v at (r0, c0) and a cell (r, c) at most ``radius`` rows and
    columns away: (v, r0, c0, r, c), or None when that cell is off the grid, invalid or
    taken."""
    s = tin.surface
    v = int(rng.choice(np.flatnonzero(~tin.is_fixed())))
    r0, c0 = (int(q) for q in tin.vertices_rc()[v])
    r = r0 + int(rng.integers(-radius, radius + 1))
    c = c0 + int(rng.integers(-radius, radius + 1))
    H, W = s.shape
    if not (0 <= r < H and 0 <= c < W) or not s.valid[r, c] or tin.vertex_at(r, c) >= 0:
        return None
    return v, r0, c0, r, c


# ----------------------------------------------------------------------------- tests


def test_orient_and_incircle_against_float_geometry():
    rng = np.random.default_rng(0)
    for _ in range(300):
        p = rng.integers(-50, 50, size=(4, 2))
        o = compiled.orient(p[0, 0], p[0, 1], p[1, 0], p[1, 1], p[2, 0], p[2, 1])
        assert o == (p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[1, 1] - p[0, 1]) * (
            p[2, 0] - p[0, 0]
        )
        if o <= 0:
            continue
        # Circumcentre by solving the perpendicular-bisector equations in floats.
        A = 2.0 * np.array([p[1] - p[0], p[2] - p[0]], dtype=float)
        b = np.array([p[1] @ p[1] - p[0] @ p[0], p[2] @ p[2] - p[0] @ p[0]], dtype=float)
        centre = np.linalg.solve(A, b)
        rad2 = ((p[0] - centre) ** 2).sum()
        d2 = ((p[3] - centre) ** 2).sum()
        ic = compiled.incircle(*p[0], *p[1], *p[2], *p[3])
        if abs(d2 - rad2) > 1e-6 * rad2:
            assert (ic > 0) == (d2 < rad2)
    assert compiled.incircle(0, 0, 2, 0, 2, 2, 0, 2) == 0  # a square's corners are cocircular


def test_build_from_corners_and_sse_matches_evaluator():
    rng = np.random.default_rng(1)
    s = GridSurface.from_array(random_surface(rng, 9, 11))
    tin = Tin(s, hull_points(s.valid), capacity=40)
    assert (tin.n_vertices, tin.n_triangles) == (4, 2)
    check_invariants(tin)


def interior_edge_points(tin):
    """Grid points strictly inside interior edges of the TIN."""
    v, d = tin.vertices_rc(), tin.triangles()
    hull = hull_edges(d)
    out = []
    for t in d:
        for k in range(3):
            u, w = int(t[k]), int(t[(k + 1) % 3])
            if (u, w) in hull or u > w:
                continue
            step = (v[w] - v[u]) // np.gcd(*(v[w] - v[u]))
            p = v[u] + step
            while (p != v[w]).any():
                out.append(tuple(int(x) for x in p))
                p = p + step
    return out


def test_insert_on_interior_edge_hull_edge_and_inside():
    rng = np.random.default_rng(2)
    s = GridSurface.from_array(rng.random((7, 7)))
    tin = Tin(s, [[0, 0], [0, 6], [6, 0], [6, 6]], capacity=20)
    assert (3, 3) in interior_edge_points(tin)  # either diagonal holds the centre
    tin.insert(3, 3)
    assert tin.n_triangles == 4
    check_invariants(tin)
    tin.insert(0, 3)  # on the top hull edge
    check_invariants(tin)
    tin.insert(6, 2)  # bottom hull edge
    tin.insert(3, 0)  # left hull edge
    check_invariants(tin)
    on_edges = [p for p in interior_edge_points(tin) if p not in {(3, 3), (0, 3), (6, 2), (3, 0)}]
    assert on_edges
    tin.insert(*on_edges[0])
    check_invariants(tin)
    tin.insert(2, 4)
    check_invariants(tin)
    with pytest.raises(ParameterError, match="already a vertex"):
        tin.insert(2, 4)


def test_random_insertions_keep_every_invariant():
    rng = np.random.default_rng(3)
    s = GridSurface.from_array(random_surface(rng, 13, 10))
    tin = Tin(s, hull_points(s.valid), capacity=60)
    order = rng.permutation(13 * 10)
    for k, flat in enumerate(order[:50]):
        r, c = divmod(int(flat), 10)
        if any((tin.vertices_rc() == (r, c)).all(1)):
            continue
        tin.insert(r, c)
        if k % 7 == 0:
            check_invariants(tin)
    check_invariants(tin)


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_masked_grids_with_many_hull_vertices(seed):
    rng = np.random.default_rng(seed)
    H, W = 15, 17
    z = random_surface(rng, H, W, holes=True)
    yy, xx = np.mgrid[0:H, 0:W]
    z[(yy - 7) ** 2 + (xx - 8) ** 2 > 60] = np.nan  # a disc: invalid corners, a many-sided hull
    s = GridSurface.from_array(z)
    fixed = hull_points(s.valid)
    assert len(fixed) > 6
    tin = Tin(s, fixed, capacity=80)
    check_invariants(tin)
    free = np.flatnonzero(s.valid.ravel())
    for flat in rng.permutation(free)[:40]:
        r, c = divmod(int(flat), W)
        if not any((tin.vertices_rc() == (r, c)).all(1)):
            tin.insert(r, c)
    check_invariants(tin)
    # Candidates are never no-data cells, and never vertices.
    st = tin.state
    owns = st.per_triangle("t_npts") > 0
    assert s.valid[st.per_triangle("cand_r")[owns], st.per_triangle("cand_c")[owns]].all()


def test_build_with_interior_and_collinear_fixed_points():
    rng = np.random.default_rng(7)
    s = GridSurface.from_array(rng.random((10, 12)))
    pts = [[0, 0], [0, 11], [9, 0], [9, 11], [0, 5], [0, 7], [4, 0], [5, 5], [3, 8], [9, 6]]
    tin = Tin(s, pts, capacity=30)
    assert tin.n_vertices == 10
    check_invariants(tin)
    assert {tuple(p) for p in tin.vertices_rc()} == {tuple(p) for p in pts}


def test_bad_points_are_rejected():
    s = GridSurface.from_array(np.zeros((5, 5)))
    with pytest.raises(ParameterError, match="one line"):
        Tin(s, [[0, 0], [2, 2], [4, 4]])
    with pytest.raises(ParameterError, match="repeated"):
        Tin(s, [[0, 0], [0, 4], [0, 4], [4, 0]])
    tin = Tin(s, [[0, 0], [0, 4], [4, 0]], capacity=5)
    with pytest.raises(ParameterError, match="outside the hull"):
        tin.insert(4, 4)


def test_plane_has_zero_error_and_valid_candidates():
    z = np.add.outer(np.arange(8.0) * 0.5, np.arange(9.0) * 2.0)
    s = GridSurface.from_array(z)
    tin = Tin(s, hull_points(s.valid), capacity=20)
    assert tin.sse() == pytest.approx(0.0, abs=1e-20)
    tin.run(20)  # even with all errors ~0 it never picks a vertex again
    v = tin.vertices_rc()
    assert len(np.unique(v, axis=0)) == 20
    check_invariants(tin, naive=False)


# ----------------------------------------------------------------------------- helpers


def tri_set(tin):
    """Triangles as a set of frozensets of (row, col) points (vertex ids do not matter)."""
    v = tin.vertices_rc()
    return {frozenset(map(tuple, v[t])) for t in tin.triangles()}


def plane_free_surface(rng, H, W, holes=False):
    return GridSurface.from_array(random_surface(rng, H, W, holes=holes))


def disc_surface(rng, H=15, W=17):
    z = random_surface(rng, H, W, holes=True)
    yy, xx = np.mgrid[0:H, 0:W]
    z[(yy - 7) ** 2 + (xx - 8) ** 2 > 60] = np.nan
    return GridSurface.from_array(z)


def random_free_cell(rng, tin):
    s = tin.surface
    while True:
        r, c = int(rng.integers(s.shape[0])), int(rng.integers(s.shape[1]))
        if s.valid[r, c] and tin.vertex_at(r, c) < 0:
            return r, c


# ----------------------------------------------------------------------------- tests


def test_cell_weight_matches_its_twin():
    for r, c in [(0, 0), (1, 0), (0, 1), (123, 4567), (2047, 2047), (29999, 1)]:
        assert compiled.cell_weight(r, c) == naive_weight(r, c)


@pytest.mark.parametrize("canonical", [False, True])
@pytest.mark.parametrize("masked", [False, True])
def test_random_inserts_removes_moves_keep_every_invariant(canonical, masked):
    rng = np.random.default_rng(20 + 2 * masked + canonical)
    s = disc_surface(rng) if masked else plane_free_surface(rng, 14, 12)
    fixed = hull_points(s.valid)
    tin = Tin(s, fixed, capacity=70, canonical=canonical)
    for _ in range(35):
        tin.insert(*random_free_cell(rng, tin))
    check_invariants(tin)
    ops = {"insert": 0, "remove": 0, "move": 0}
    for it in range(240):
        op = rng.choice(["insert", "remove", "move"], p=[0.25, 0.25, 0.5])
        movable = np.flatnonzero(~tin.is_fixed())
        before = tin.sse()
        if op == "insert" and tin.n_vertices < 70:
            tin.insert(*random_free_cell(rng, tin))
        elif op == "remove" and len(movable) > 3:
            v = int(rng.choice(movable))
            gone = tuple(tin.vertices_rc()[v])
            d = tin.remove(v)
            assert tin.vertex_at(*gone) == -1
            assert before + d == pytest.approx(tin.sse(), rel=1e-9, abs=1e-12)
        elif op == "move" and len(movable):
            v = int(rng.choice(movable))
            r, c = random_free_cell(rng, tin)
            if rng.random() < 0.5:  # mostly short moves, as the optimizer makes
                r0, c0 = tin.vertices_rc()[v]
                r, c = (
                    int(np.clip(r0 + rng.integers(-2, 3), 0, s.shape[0] - 1)),
                    int(np.clip(c0 + rng.integers(-2, 3), 0, s.shape[1] - 1)),
                )
                if not s.valid[r, c] or tin.vertex_at(r, c) >= 0:
                    continue
            d = tin.move(v, r, c)
            assert tin.vertex_at(r, c) == v
            assert before + d == pytest.approx(tin.sse(), rel=1e-9, abs=1e-12)
        else:
            continue
        ops[op] += 1
        # The fixed points never go anywhere.
        assert {tuple(p) for p in fixed} <= {tuple(p) for p in tin.vertices_rc()}
        if it % 15 == 0:
            check_invariants(tin, naive=it % 45 == 0)
            if canonical:
                assert_fits(tin.surface, tin.vertices_rc(), tin.triangles())
    check_invariants(tin)
    assert min(ops.values()) > 20


def test_hull_corners_and_fixed_points_are_refused():
    rng = np.random.default_rng(30)
    s = plane_free_surface(rng, 10, 10)
    tin = Tin(s, [[0, 0], [0, 9], [9, 0], [9, 9], [4, 4], [2, 7]], fixed=[[4, 4]], capacity=12)
    before = (tin.vertices_rc().copy(), tri_set(tin), tin.sse())
    for corner in ([0, 0], [0, 9], [9, 0], [9, 9]):
        v = tin.vertex_at(*corner)
        with pytest.raises(ParameterError, match="corner|fixed"):
            tin.remove(v)
        with pytest.raises(ParameterError, match="corner|fixed"):
            tin.move(v, 5, 5)
        # Even unmarked, a strict corner is refused by the geometry itself.
        tin.state.vfix[v] = 0
        assert _tin.remove_vertex(tin.state, v) == -1
        assert _tin.move_vertex(tin.state, v, 5, 5) == -3
        with pytest.raises(ParameterError, match="corner"):
            tin.remove(v)
        tin.state.vfix[v] = 1
    with pytest.raises(ParameterError, match="fixed"):
        tin.remove(tin.vertex_at(4, 4))
    with pytest.raises(ParameterError, match="fixed"):
        tin.move(tin.vertex_at(4, 4), 5, 5)
    with pytest.raises(ParameterError, match="already a vertex"):
        tin.move(tin.vertex_at(2, 7), 4, 4)
    with pytest.raises(ParameterError, match="does not exist"):
        tin.remove(17)
    # Nothing changed.
    np.testing.assert_array_equal(tin.vertices_rc(), before[0])
    assert tri_set(tin) == before[1] and tin.sse() == pytest.approx(before[2], rel=1e-12)
    check_invariants(tin)


def test_vertices_on_a_straight_hull_edge_can_be_removed_and_slide_along_it():
    rng = np.random.default_rng(31)
    s = plane_free_surface(rng, 9, 12)
    tin = Tin(s, [[0, 0], [0, 11], [8, 0], [8, 11], [0, 5], [4, 0], [8, 6], [3, 6]], capacity=12)
    check_invariants(tin)
    tin.move(tin.vertex_at(0, 5), 0, 3)  # along the top edge
    check_invariants(tin)
    tin.move(tin.vertex_at(4, 0), 5, 5)  # off the left edge into the interior
    check_invariants(tin)
    tin.remove(tin.vertex_at(8, 6))  # two bottom hull edges merge
    check_invariants(tin)
    assert tin.n_vertices == 7
    hull = {tuple(p) for p in tin.vertices_rc()} & {(0, 0), (0, 11), (8, 0), (8, 11)}
    assert len(hull) == 4
    assert evaluate(s, tin.vertices_rc(), tin.triangles()).uncovered == 0


def test_canonical_mesh_depends_only_on_the_vertex_set():
    # A smooth function on a grid: plenty of cocircular quadruples.
    x = np.linspace(-2, 2, 21)
    s = GridSurface.from_array(np.exp(-np.add.outer(x**2, x**2)))
    rng = np.random.default_rng(32)
    cells = rng.choice(21 * 21, size=60, replace=False)
    pts = np.unique(np.concatenate([hull_points(s.valid), np.c_[cells // 21, cells % 21]]), axis=0)
    a = Tin(s, pts, canonical=True)
    b = Tin(s, pts[rng.permutation(len(pts))], canonical=True)
    assert tri_set(a) == tri_set(b)
    assert_fits(a.surface, a.vertices_rc(), a.triangles())
    # Removal gives the mesh of the remaining points built from scratch; so does a move.
    keep = [p for p in pts.tolist() if p != pts[30].tolist()]
    a.remove(a.vertex_at(*pts[30]))
    assert tri_set(a) == tri_set(Tin(s, keep, canonical=True))
    free = next((r, c) for r in range(21) for c in range(21) if a.vertex_at(r, c) < 0)
    a.move(a.vertex_at(*pts[40]), *free)
    moved = [p for p in keep if p != pts[40].tolist()] + [list(free)]
    ref = Tin(s, moved, canonical=True)
    assert tri_set(a) == tri_set(ref)
    assert a.sse() == pytest.approx(ref.sse(), rel=1e-12)


def test_move_and_move_back_restores_the_canonical_mesh_exactly():
    x = np.linspace(-2.5, 2.5, 30)
    X, Y = np.meshgrid(x, x)
    s = GridSurface.from_array(-0.5 * X * np.exp(-(X**2 + Y**2)))
    rng = np.random.default_rng(33)
    tin = Tin(s, hull_points(s.valid), capacity=80, canonical=True)
    for _ in range(76):
        tin.insert(*random_free_cell(rng, tin))
    for _ in range(150):
        move = random_short_move(rng, tin)
        if move is None:
            continue
        v, r0, c0, r, c = move
        t0, e0 = tri_set(tin), tin.sse()
        d = tin.move(v, r, c)
        d2 = tin.move(v, r0, c0)
        assert tri_set(tin) == t0
        assert d + d2 == pytest.approx(0.0, abs=1e-12 * max(e0, 1e-300) + 1e-18)
        assert tin.sse() == pytest.approx(e0, rel=1e-12)


def test_a_tin_without_the_error_heap_makes_the_same_moves():
    """``error_heap=False`` (the optimizers' TINs) drops only MODE_SSE's second heap: the same
    moves give the same meshes, SSEs, candidates and SSE heap; a max-error stop is refused."""
    rng = np.random.default_rng(35)
    s = GridSurface.from_array(random_surface(rng, 24, 28))
    pts = np.unique(np.c_[rng.integers(0, 24, 60), rng.integers(0, 28, 60)], axis=0)
    pts = np.unique(np.r_[hull_points(s.valid), pts], axis=0)
    a = Tin(s, pts, variant="sse", canonical=True)
    b = Tin(s, pts, variant="sse", canonical=True, error_heap=False)
    assert a.state.has_error_heap and not b.state.has_error_heap
    for _ in range(200):
        v = int(rng.choice(np.flatnonzero(~a.is_fixed())))
        r, c = int(rng.integers(0, 24)), int(rng.integers(0, 28))
        if a.vertex_at(r, c) >= 0:
            continue
        assert a.move(v, r, c) == b.move(v, r, c)
    assert tri_set(a) == tri_set(b) and a.sse() == b.sse()
    for name in ("t_sse", "cand_r", "cand_c", "t_err", "heap", "hpos"):
        np.testing.assert_array_equal(getattr(a.state, name), getattr(b.state, name))
    assert b.sse() == pytest.approx(evaluate(s, b.vertices_rc()).sse, rel=1e-9)
    with pytest.raises(ParameterError, match="error_heap"):
        b.run(b.n_vertices + 5, max_error=0.1)
    check_invariants(b)


def _measurements(tin):
    """{corner cells: (npts, cand_r, cand_c, t_sse, t_err, t_key)} of every live triangle."""
    st, v = tin.state, tin.vertices_rc()
    names = ("t_npts", "cand_r", "cand_c", "t_sse", "t_err", "t_key")
    cols = [st.per_triangle(name) for name in names]
    return {
        frozenset(map(tuple, v[t])): tuple(c[k] for c in cols) for k, t in enumerate(st.triangles())
    }


def test_in_place_moves_give_the_mesh_of_removal_and_reinsertion():
    """A move inside the vertex's star (moved, then flipped to Delaunay, ``in_place``)
    gives the same canonical mesh and measurements as removal plus re-insertion, and most
    one-cell moves take it."""
    rng = np.random.default_rng(41)
    s = plane_free_surface(rng, 26, 24)
    pts = np.unique(np.c_[rng.integers(0, 26, 90), rng.integers(0, 24, 90)], axis=0)
    pts = np.unique(np.r_[hull_points(s.valid), pts], axis=0)
    a = Tin(s, pts, variant="sse", canonical=True)
    b = Tin(s, pts, variant="sse", canonical=True)
    b.state.in_place = False  # always the long way
    in_place = tried = 0
    for it in range(400):
        move = random_short_move(rng, a)
        if move is None:
            continue
        v, _, _, r, c = move
        probe = a.copy()
        tried += 1
        in_place += bool(compiled.move_in_place(probe.state, v, r, c))
        assert a.move(v, r, c) == pytest.approx(b.move(v, r, c), rel=1e-9, abs=1e-12)
        assert tri_set(a) == tri_set(b)
        if it % 50 == 0:
            check_invariants(a)
            assert_fits(a.surface, a.vertices_rc(), a.triangles())
    assert a.sse() == pytest.approx(b.sse(), rel=1e-9)
    ma, mb = _measurements(a), _measurements(b)
    assert ma.keys() == mb.keys()
    for k in ma:
        assert ma[k][:3] == mb[k][:3] and ma[k][3:] == pytest.approx(mb[k][3:], rel=1e-9, abs=1e-12)
    assert 0.3 * tried < in_place < tried  # both ways are exercised


def test_a_rejected_trial_gets_its_measurements_back_from_the_journal():
    """An undone ``try_move`` or a ``removal_cost`` leaves every triangle's measurements as
    they were, bit for bit (the journal restores them), and the same as measuring anew."""
    rng = np.random.default_rng(42)
    s = plane_free_surface(rng, 22, 22)
    tin = Tin(s, hull_points(s.valid), capacity=60, variant="sse", canonical=True)
    for _ in range(50):
        tin.insert(*random_free_cell(rng, tin))
    st = tin.state
    # A twin without a journal (no rows to note in) measures every undone triangle anew.
    twin = tin.copy()
    twin.state.set_journal_capacity(0)
    undone = restored = 0
    for it in range(300):
        before, tris = _measurements(tin), tri_set(tin)
        st.clear_journal()  # a restored entry is marked -1
        if it % 3 == 0:
            v = int(rng.choice(np.flatnonzero(~tin.is_fixed())))
            d = _tin.removal_cost(st, v)
            assert d == pytest.approx(_tin.removal_cost(twin.state, v), rel=1e-9, abs=1e-12)
            status = 0
        else:
            move = random_short_move(rng, tin, radius=2)
            if move is None:
                continue
            v, _, _, r, c = move
            status, d = _tin.try_move(st, v, r, c, 0.0)
            assert (status, d) == pytest.approx(_tin.try_move(twin.state, v, r, c, 0.0), rel=1e-9)
        if status == 0:
            undone += 1
            assert tri_set(tin) == tris and _measurements(tin) == before
            restored += (st.jint[:, 0] == -1).sum()
        assert tri_set(twin) == tri_set(tin)
    assert undone > 100 and restored > 3 * undone
    mt, mi = _measurements(twin), _measurements(tin)
    for k in mi:
        assert mi[k][:3] == mt[k][:3] and mi[k][3:] == pytest.approx(mt[k][3:], rel=1e-9, abs=1e-12)
    assert not st.journal_on
    check_invariants(tin)


def test_a_tin_without_heaps_keeps_none_until_one_is_needed():
    """``heaps=False``: moves keep no heap; an exchange pass builds it for itself and leaves it
    off; ``heaps_on`` rebuilds a valid heap and a greedy run continues as from a heaped TIN."""
    rng = np.random.default_rng(43)
    s = plane_free_surface(rng, 24, 24)
    a = Tin(s, hull_points(s.valid), capacity=60, variant="sse", canonical=True)
    for _ in range(40):
        a.insert(*random_free_cell(rng, a))
    b = Tin(s, a.vertices_rc(), capacity=60, variant="sse", canonical=True, heaps=False)
    a = Tin(s, a.vertices_rc(), capacity=60, variant="sse", canonical=True)
    sb = b.state
    assert not sb.heaped and sb.heap_n == 0
    for _ in range(60):
        v = int(rng.choice(np.flatnonzero(~a.is_fixed())))
        r, c = random_free_cell(rng, a)
        a.move(v, r, c)
        b.move(v, r, c)
    assert sb.heap_n == 0 and (sb.hpos == -1).all()
    ids = np.flatnonzero(~a.is_fixed())
    ra = _tin.exchange_pass(a.state, ids, 4, 1e-12)
    rb = _tin.exchange_pass(sb, ids, 4, 1e-12)
    assert ra == pytest.approx(rb) and tri_set(a) == tri_set(b)
    assert not sb.heaped and sb.heap_n == 0
    assert not _tin.heaps_on(sb) and _tin.heaps_on(sb)
    live = np.flatnonzero(sb.alive() & (sb.t_npts[: sb.nt] > 0))
    n = sb.heap_n
    heap = sb.heap[:n]
    assert sorted(heap) == sorted(live) and (sb.hpos[heap] == np.arange(n)).all()
    kids = np.arange(1, n)
    assert (sb.t_key[heap[(kids - 1) // 2]] >= sb.t_key[heap[kids]]).all()  # a max-heap
    b.check()
    _tin.heaps_off(sb)
    a.run(55)
    b.run(55)  # turns the heaps on
    assert tri_set(a) == tri_set(b) and a.sse() == pytest.approx(b.sse(), rel=1e-9)
    check_invariants(b)


def test_removal_cost_and_try_move_against_rebuilt_meshes():
    rng = np.random.default_rng(34)
    s = plane_free_surface(rng, 16, 16)
    tin = Tin(s, hull_points(s.valid), capacity=40, canonical=True)
    for _ in range(30):
        tin.insert(*random_free_cell(rng, tin))
    pts = tin.vertices_rc().tolist()
    e0 = tin.sse()
    for v in np.flatnonzero(~tin.is_fixed())[:8]:
        cost = _tin.removal_cost(tin.state, int(v))
        ref = Tin(s, [p for i, p in enumerate(pts) if i != v], canonical=True)
        ev = evaluate(s, ref.vertices_rc(), ref.triangles()).sse
        assert cost == pytest.approx(ev - e0, rel=1e-9, abs=1e-12)
        assert tin.sse() == pytest.approx(e0, rel=1e-12)  # it was put back
    assert tin.vertices_rc().tolist() == pts
    assert _tin.removal_cost(tin.state, tin.vertex_at(0, 0)) == np.inf
    # try_move keeps a move exactly when the rebuilt mesh is better.
    kept = undone = 0
    for _ in range(40):
        v = int(rng.choice(np.flatnonzero(~tin.is_fixed())))
        r, c = random_free_cell(rng, tin)
        cur = tin.vertices_rc().tolist()
        moved = [p if i != v else [r, c] for i, p in enumerate(cur)]
        want = Tin(s, moved, canonical=True).sse()
        before = tin.sse()
        status, d = _tin.try_move(tin.state, v, r, c, 0.0)
        if want < before:
            assert status == 1 and d == pytest.approx(want - before, rel=1e-9, abs=1e-12)
            assert tin.vertices_rc()[v].tolist() == [r, c]
            kept += 1
        else:
            assert status == 0 and tin.vertices_rc().tolist() == cur
            undone += 1
    assert kept and undone
    check_invariants(tin)


def test_relocate_pass_reaches_a_local_optimum_of_its_neighbourhood():
    rng = np.random.default_rng(35)
    s = plane_free_surface(rng, 14, 14)
    tin = Tin(s, hull_points(s.valid), capacity=25, canonical=True)
    for _ in range(21):
        tin.insert(*random_free_cell(rng, tin))
    e0 = tin.sse()
    dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    ids = np.flatnonzero(~tin.is_fixed())
    total = 0.0
    for _ in range(100):
        tr, acc, d = _tin.relocate_pass(tin.state, ids, dr, dc, 1e-12, 64, 1 << 40)
        total += d
        if acc == 0:
            break
    assert acc == 0 and tin.sse() < e0
    assert total == pytest.approx(tin.sse() - e0, rel=1e-9)
    # Brute force: no single 8-neighbour move of any vertex lowers the rebuilt mesh's SSE.
    pts = tin.vertices_rc().tolist()
    occupied = {tuple(p) for p in pts}
    best = tin.sse()
    for v in ids:
        for a, b in zip(dr, dc):
            r, c = pts[v][0] + a, pts[v][1] + b
            if 0 <= r < 14 and 0 <= c < 14 and (r, c) not in occupied:
                moved = [p if i != v else [r, c] for i, p in enumerate(pts)]
                assert Tin(s, moved, canonical=True).sse() >= best * (1 - 1e-12)
    check_invariants(tin)


def test_exchange_pass_and_apply_moves_and_set_mode():
    rng = np.random.default_rng(36)
    s = plane_free_surface(rng, 20, 20)
    tin = Tin(s, hull_points(s.valid), capacity=30, variant="sse", canonical=True)
    for _ in range(26):
        tin.insert(*random_free_cell(rng, tin))
    ids = np.flatnonzero(~tin.is_fixed())
    costs = np.empty(len(ids))
    _tin.removal_costs(tin.state, ids, costs)
    e0 = tin.sse()
    tr, acc, d = _tin.exchange_pass(tin.state, ids[np.argsort(costs)], 4, 1e-12)
    assert tin.sse() == pytest.approx(e0 + d, rel=1e-9) and tin.sse() <= e0
    check_invariants(tin)
    # apply_moves == moving one by one; the result is the rebuilt mesh of the moved set.
    v = ids[:3].astype(np.int64)
    cells = []
    while len(cells) < 3:
        rc = random_free_cell(rng, tin)
        if rc not in cells:
            cells.append(rc)
    rs, cs = np.array(cells).T.copy()
    want = tin.vertices_rc().tolist()
    for i, k in enumerate(v):
        want[k] = [int(rs[i]), int(cs[i])]
    assert _tin.apply_moves(tin.state, v, rs, cs) == 0
    assert tin.vertices_rc().tolist() == want
    assert tri_set(tin) == tri_set(Tin(s, want, canonical=True))
    # set_mode re-keys the heap: its root is the triangle of largest SSE, then of largest error.
    st = tin.state
    alive = np.flatnonzero(st.alive())
    _tin.set_mode(st, _tin.MODE_SSE)
    assert st.t_sse[st.heap[0]] == st.t_sse[alive].max()
    _tin.set_mode(st, _tin.MODE_MAX_ERROR)
    assert st.t_err[st.heap[0]] == st.t_err[alive].max()
    assert st.heap_n == np.count_nonzero(st.t_npts[alive] > 0)
    tin.check()


def test_removal_down_to_the_hull_and_back():
    rng = np.random.default_rng(37)
    s = disc_surface(rng)
    fixed = hull_points(s.valid)
    tin = Tin(s, fixed, capacity=60)
    for _ in range(40):
        tin.insert(*random_free_cell(rng, tin))
    while True:
        movable = np.flatnonzero(~tin.is_fixed())
        if not len(movable):
            break
        tin.remove(int(movable[0]))
        if len(movable) % 9 == 0:
            check_invariants(tin)
    assert tin.n_vertices == len(fixed)
    check_invariants(tin)
    for _ in range(20):  # the freed slots are reused
        tin.insert(*random_free_cell(rng, tin))
    check_invariants(tin)


def _ils_setup(seed):
    """A canonical TIN of 60 vertices on a smooth bump, the ILS kernels' scratch arrays, the 8
    neighbour offsets and the movable vertices."""
    x = np.linspace(-2.5, 2.5, 30)
    X, Y = np.meshgrid(x, x)
    s = GridSurface.from_array(-0.5 * X * np.exp(-(X**2 + Y**2)))
    rng = np.random.default_rng(seed)
    tin = Tin(s, hull_points(s.valid), capacity=60, canonical=True)
    for _ in range(56):
        tin.insert(*random_free_cell(rng, tin))
    st = tin.state
    cap = len(st.vr)
    scratch = (
        np.zeros(cap, np.int64), np.zeros(cap, np.uint8), np.zeros(2, np.int64),
        np.zeros(cap, np.int64), np.zeros(8, np.int64), np.zeros((512, 3), np.int64),
        np.zeros(1, np.int64),
    )  # fmt: skip
    dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    return rng, tin, st, scratch, dr, dc, np.flatnonzero(~tin.is_fixed())


def test_ils_batch_never_worsens_and_undoes_exactly():
    rng, tin, st, (queue, inq, qh, nb, kv, log, logn), dr, dc, movable = _ils_setup(38)
    improved_any = False
    for _ in range(6):
        before, tris = tin.sse(), tri_set(tin)
        B = 1  # one iteration at a time, to check each outcome
        kick_v = rng.choice(movable, size=B)
        kdr, kdc = rng.integers(-3, 4, size=(B, 3)), rng.integers(-3, 4, size=(B, 3))
        it, imp, tr, d = _tin.ils_batch(
            st, kick_v, kdr, kdc, dr, dc, 1e-12, 1 << 40, queue, inq, qh, nb, kv, log, logn
        )
        assert it == 1 and qh[1] == 0 and not inq.any()
        if imp:
            improved_any = True
            assert tin.sse() < before and tin.sse() == pytest.approx(before + d, rel=1e-9)
        else:  # undone exactly: the same triangles and total
            assert tri_set(tin) == tris and tin.sse() == pytest.approx(before, rel=1e-12)
    # Many iterations at once: monotone, still a canonical Delaunay mesh measured right.
    before = tin.sse()
    B = 200
    _tin.ils_batch(
        st, rng.choice(movable, size=B), rng.integers(-3, 4, size=(B, 3)),
        rng.integers(-3, 4, size=(B, 3)), dr, dc, 1e-12, 1 << 40, queue, inq, qh, nb, kv, log, logn,
    )  # fmt: skip
    assert tin.sse() <= before
    check_invariants(tin)
    assert_fits(tin.surface, tin.vertices_rc(), tin.triangles())
    assert improved_any or tin.sse() < before


def test_relocate_queue_converges_to_a_local_optimum_and_logs_its_moves():
    rng = np.random.default_rng(39)
    s = plane_free_surface(rng, 14, 14)
    tin = Tin(s, hull_points(s.valid), capacity=25, canonical=True)
    for _ in range(21):
        tin.insert(*random_free_cell(rng, tin))
    start = tin.vertices_rc().copy()
    e0 = tin.sse()
    st = tin.state
    cap = len(st.vr)
    ids = np.flatnonzero(~tin.is_fixed())
    queue, inq, qh = np.zeros(cap, np.int64), np.zeros(cap, np.uint8), np.zeros(2, np.int64)
    queue[: len(ids)], inq[ids], qh[1] = ids, 1, len(ids)
    log, logn = np.zeros((4096, 3), np.int64), np.zeros(1, np.int64)
    dr = np.array([-1, -1, -1, 0, 0, 1, 1, 1])
    dc = np.array([-1, 0, 1, -1, 1, -1, 0, 1])
    tr, acc, d = _tin.relocate_queue(
        st, dr, dc, 1e-12, 1 << 40, queue, inq, qh, np.zeros(cap, np.int64), log, logn
    )
    assert qh[1] == 0 and acc == logn[0] > 0
    assert tin.sse() == pytest.approx(e0 + d, rel=1e-9) and tin.sse() < e0
    # The "don't look" bits re-queue a moved vertex's neighbours, but a move can also change
    # what a farther vertex would gain (a vertex near its target, a cocircular cell beside
    # it): passes with every vertex queued until none keeps a move reach a true local optimum.
    for _ in range(20):
        queue[: len(ids)], inq[ids], qh[:] = ids, 1, (0, len(ids))
        tr, more, dd = _tin.relocate_queue(
            st, dr, dc, 1e-12, 1 << 40, queue, inq, qh, np.zeros(cap, np.int64), log, logn
        )
        d += dd
        if more == 0:
            break
    assert more == 0 and tin.sse() == pytest.approx(e0 + d, rel=1e-9)
    pts = tin.vertices_rc().tolist()
    occupied = {tuple(p) for p in pts}
    for v in ids:
        for a, b in zip(dr, dc):
            r, c = pts[v][0] + a, pts[v][1] + b
            if 0 <= r < 14 and 0 <= c < 14 and (r, c) not in occupied:
                moved = [p if i != v else [r, c] for i, p in enumerate(pts)]
                assert Tin(s, moved, canonical=True).sse() >= tin.sse() * (1 - 1e-12)
    # Undoing the logged moves in reverse order gives back the start exactly.
    for v, r, c in log[: logn[0]][::-1]:
        tin.move(int(v), int(r), int(c))
    np.testing.assert_array_equal(tin.vertices_rc(), start)
    assert tin.sse() == pytest.approx(e0, rel=1e-12)


def test_hilbert_keys_match_the_reference_and_walk_unit_steps():
    rng = np.random.default_rng(40)
    rows = rng.integers(0, 3000, 200)
    cols = rng.integers(0, 3000, 200)
    out = np.empty(200, np.int64)
    _tin.hilbert_keys(rows, cols, out)
    assert out.tolist() == [naive_hilbert(int(c), int(r)) for r, c in zip(rows, cols)]
    # On a 16x16 block at the origin the curve visits every cell once, in unit steps.
    r, c = np.divmod(np.arange(256), 16)
    keys = np.empty(256, np.int64)
    _tin.hilbert_keys(r, c, keys)
    order = np.argsort(keys)
    assert sorted(keys.tolist()) == list(range(256))
    steps = np.abs(np.diff(r[order])) + np.abs(np.diff(c[order]))
    assert (steps == 1).all()


# ----------------------------------------------------------------------------- evaluation only


def engine_evaluation(s, v, return_triangles=False):
    """The evaluator on the engine's triangulation (what surfopt.sse runs)."""
    ev = evaluate(s, v)
    return (ev.sse, ev.triangles) if return_triangles else ev.sse


def hull_area2(verts):
    """Twice the area of the convex hull of (row, col) points (scipy's Qhull)."""
    from scipy.spatial import ConvexHull

    return 2.0 * ConvexHull(np.asarray(verts, float)).volume


@pytest.mark.parametrize(
    "seed, H, W, n, holes, lattice",
    [(0, 30, 40, 60, False, False), (1, 25, 25, 80, True, False), (2, 33, 21, 40, False, True),
     (3, 40, 40, 200, True, True), (4, 12, 9, 4, False, False)],
)  # fmt: skip
def test_the_evaluator_builds_a_delaunay_mesh_and_owns_each_point_once(
    seed, H, W, n, holes, lattice
):
    rng = np.random.default_rng(seed)
    s = plane_free_surface(rng, H, W, holes=holes)
    valid = s.valid.copy()
    if lattice:  # points on a coarse lattice: many cocircular quadruples, collinear hull runs
        keep = np.zeros_like(valid)
        keep[::4, ::3] = True
        valid &= keep
    flat = np.flatnonzero(valid)
    pick = rng.choice(flat, size=min(n, len(flat)), replace=False)
    v = np.c_[pick // W, pick % W]
    sse, tris = engine_evaluation(s, v, return_triangles=True)
    assert tris.shape[1] == 3 and len(np.unique(tris)) == len(v)  # every vertex is used
    assert_delaunay(v, tris)
    p = v[tris][:, :, ::-1].astype(float)  # (x, y)
    area2 = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    assert np.all(area2 > 0)
    assert area2.sum() == pytest.approx(hull_area2(v), rel=1e-12)  # a tiling of the hull
    ref = evaluate(s, v, tris)
    assert sse == pytest.approx(ref.sse, rel=1e-9, abs=1e-12)
    assert sse == pytest.approx(engine_evaluation(s, v[::-1]), rel=1e-9, abs=1e-12)
    # Vertex ownership: with vertex heights 1 above the grid, the evaluator counts each
    # vertex's point once (error 1); the kernel leaves them to the vertices (error 0 there).
    st, order = _tin.build(s, v)
    st.vz[:] += 1.0
    lifted = evaluate(s, v[order], _tin.state_triangles(st), vertices_z=st.vz)
    assert _tin.sse_all(st) + len(v) == pytest.approx(lifted.sse, rel=1e-9)
    if H * W <= 1200:  # the ownership rule point by point (naive twin of the kernel)
        owned = naive_owned(s, v, tris)
        naive = sum(
            naive_residual(s, v, t, r, c) ** 2
            for t, pts in zip(tris, owned)
            for r, c in pts
            if s.valid[r, c]
        )
        assert sse == pytest.approx(naive, rel=1e-9, abs=1e-12)
        counts = np.zeros((H, W), int)
        for pts in owned:
            for r, c in pts:
                counts[r, c] += 1
        counts[v[:, 0], v[:, 1]] += 1
        assert counts.max() == 1


def test_the_evaluator_on_the_full_grid_hull_and_bad_input():
    rng = np.random.default_rng(9)
    s = plane_free_surface(rng, 20, 24)
    v = hull_points(s.valid)
    v = np.unique(np.concatenate([v, [[5, 5], [10, 0], [0, 7], [19, 12], [7, 23]]]), axis=0)
    sse, tris = engine_evaluation(s, v, return_triangles=True)
    assert sse == pytest.approx(evaluate(s, v, tris).sse, rel=1e-9)
    on_border = (v[:, 0] % 19 == 0) | (v[:, 1] % 23 == 0)
    assert len(tris) == 2 * len(v) - 2 - on_border.sum()  # Euler, points on the hull count
    plane = GridSurface.from_array(np.add.outer(0.5 * np.arange(6.0), np.arange(7.0)))
    assert engine_evaluation(plane, [[0, 0], [0, 6], [5, 0], [5, 6], [2, 3]]) < 1e-24
    with pytest.raises(ParameterError, match="repeated"):
        engine_evaluation(s, [[0, 0], [0, 4], [0, 4], [4, 0]])
    with pytest.raises(ParameterError, match="one line"):
        engine_evaluation(s, [[0, 0], [2, 2], [4, 4]])
    with pytest.raises(ParameterError, match="outside"):
        engine_evaluation(s, [[0, 0], [0, 4], [20, 0]])
    holes = GridSurface.from_array(np.where(np.eye(6, dtype=bool), np.nan, 1.0))
    with pytest.raises(ParameterError, match="no-data"):
        engine_evaluation(holes, [[0, 0], [0, 4], [4, 1]])


def test_ils_mixed_exchange_kicks_never_worsen_undo_exactly_and_count_per_kind():
    from surfopt.engine import ils_mixed, removal_cost

    rng, tin, st, (queue, inq, qh, nb, kv, log, logn), dr, dc, movable = _ils_setup(41)
    kinds = set()
    for step in range(12):
        before, tris, rc = tin.sse(), tri_set(tin), tin.vertices_rc()
        exchange = step % 3 != 2
        xv = rng.choice(movable, size=(1, 4)) if exchange else np.full((1, 4), -1)
        xu = rng.random((1, 2))
        # The kick's vertex must be the cheapest removal among the candidates (checked on a
        # copy: removal_cost puts the vertex back, the mesh stays the same).
        probe = tin.copy()
        costs = [removal_cost(probe.state, v) for v in xv[0]] if exchange else []
        assert tri_set(probe) == tris
        kstat = np.zeros((2, 3))
        it, imp, tr, d = ils_mixed(
            st, rng.choice(movable, size=1), rng.integers(-3, 4, size=(1, 3)),
            rng.integers(-3, 4, size=(1, 3)), xv, xu, dr, dc, 1e-12, 1 << 40, queue, inq, qh,
            nb, kv, log, logn, kstat,
        )  # fmt: skip
        assert it == 1 and qh[1] == 0 and not inq.any()
        row = 1 if exchange else 0
        assert kstat[row, 0] == 1 and kstat[1 - row].sum() == 0 and kstat[row, 1] == tr
        if exchange:
            assert tr >= len(costs)  # every candidate's removal was measured
            kinds.add("exchange")
        if imp:
            assert tin.sse() < before and tin.sse() == pytest.approx(before + d, rel=1e-9)
            assert kstat[row, 2] == pytest.approx(-d)
        else:  # undone exactly: the same triangles, points and total
            assert tri_set(tin) == tris and tin.sse() == pytest.approx(before, rel=1e-12)
            assert (tin.vertices_rc() == rc).all() and kstat[row, 2] == 0
    assert "exchange" in kinds
    check_invariants(tin)
    assert_fits(tin.surface, tin.vertices_rc(), tin.triangles())
    assert tin.sse() == pytest.approx(evaluate(tin.surface, tin.vertices_rc()).sse, rel=1e-9)
