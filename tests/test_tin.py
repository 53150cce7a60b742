"""The TIN kernels against slow, obvious twins: ownership, SSE, candidates, Delaunay."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import random_surface
from surfopt import _kernels, evaluate
from surfopt._tin import NT, Tin, _incircle, _orient
from surfopt.exceptions import ParameterError
from surfopt.grid import GridSurface
from surfopt.optimize.problem import hull_points

# ----------------------------------------------------------------------------- naive twins


def naive_orient(a, b, p):
    """Twice the signed area, (x, y) = (col, row), in Python integers."""
    return (b[1] - a[1]) * (p[0] - a[0]) - (b[0] - a[0]) * (p[1] - a[1])


def hull_edges(tris):
    """Directed edges (u, v) that no other triangle has reversed."""
    edges = {(int(t[k]), int(t[(k + 1) % 3])) for t in tris for k in range(3)}
    return {e for e in edges if (e[1], e[0]) not in edges}


def naive_owned(surface, verts, tris):
    """Per triangle: the grid points it owns, by the documented rule, tested point by point."""
    H, W = surface.shape
    hull = hull_edges(tris)
    vset = {(int(r), int(c)) for r, c in verts}
    owned = []
    for t in tris:
        P = [tuple(int(x) for x in verts[i]) for i in t]
        rows = range(min(p[0] for p in P), max(p[0] for p in P) + 1)
        cols = range(min(p[1] for p in P), max(p[1] for p in P) + 1)
        mine = []
        for r in rows:
            for c in cols:
                if (r, c) in vset and (r, c) in P:
                    continue
                ok = True
                for k in range(3):
                    a, b = P[k], P[(k + 1) % 3]
                    e = naive_orient(a, b, (r, c))
                    dy, dx = b[0] - a[0], b[1] - a[1]
                    inc = (int(t[k]), int(t[(k + 1) % 3])) in hull or dy < 0 or (dy == 0 and dx > 0)
                    if e < 0 or (e == 0 and not inc):
                        ok = False
                if ok:
                    mine.append((r, c))
        owned.append(mine)
    return owned


def naive_residual(surface, verts, tri, r, c):
    """z - barycentric interpolation at (r, c) on triangle ``tri``."""
    P = [verts[i] for i in tri]
    zv = [surface.z[p[0], p[1]] for p in P]
    area = naive_orient(P[0], P[1], P[2])
    w0 = naive_orient(P[1], P[2], (r, c)) / area
    w1 = naive_orient(P[2], P[0], (r, c)) / area
    w2 = naive_orient(P[0], P[1], (r, c)) / area
    return surface.z[r, c] - (w0 * zv[0] + w1 * zv[1] + w2 * zv[2])


def assert_delaunay(verts, tris):
    """Empty circumcircle: no vertex strictly inside any triangle's circumcircle (exact ints)."""
    v = np.asarray(verts, dtype=object)  # Python ints: no overflow, no round-off
    x, y = v[:, 1], v[:, 0]
    for t in tris:
        a, b, c = (int(i) for i in t)
        ax, ay, bx, by, cx, cy = x[a], y[a], x[b], y[b], x[c], y[c]
        assert (bx - ax) * (cy - ay) - (by - ay) * (cx - ax) > 0, "triangle not counter-clockwise"
        adx, ady, bdx, bdy, cdx, cdy = ax - x, ay - y, bx - x, by - y, cx - x, cy - y
        det = (
            (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy)
            + (bdx * bdx + bdy * bdy) * (cdx * ady - adx * cdy)
            + (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady)
        )
        inside = np.flatnonzero(np.array([d > 0 for d in det]))
        assert len(inside) == 0, f"vertices {inside} inside the circumcircle of {t}"


def evaluator_covered(surface, verts, tris):
    """(H, W) bool: grid points the evaluator's kernel reaches (its own coverage bitmap)."""
    H, W = surface.shape
    covered = np.zeros((H, W), dtype=np.uint8)
    v = np.asarray(verts, dtype=np.int64)
    _kernels.rasterize_sse(
        surface.z, surface.valid, v[:, 0].copy(), v[:, 1].copy(),
        surface.z[v[:, 0], v[:, 1]], np.asarray(tris, np.int64), np.empty((0, 0)), covered,
    )  # fmt: skip
    return covered.astype(bool)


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
    np.testing.assert_array_equal(counts + vmask, evaluator_covered(s, v, tris).astype(np.int64))
    ev = evaluate(s, v, tris)
    assert ev.uncovered == 0
    assert tin.owned_points().sum() + len(v) == np.count_nonzero(s.valid & (counts + vmask > 0))
    assert tin.sse() == pytest.approx(ev.sse, rel=1e-9, abs=1e-12)
    assert float(tin.state.tot[0]) == pytest.approx(ev.sse, rel=1e-6, abs=1e-9)
    if not naive:
        return
    owned = naive_owned(s, v, tris)
    st = tin.state
    alive = np.flatnonzero(st.tv[: 3 * st.cnt[NT] : 3] >= 0)
    for k, (t, pts) in enumerate(zip(alive, owned)):
        pts = [p for p in pts if s.valid[p]]
        res = np.array([naive_residual(s, v, tris[k], r, c) for r, c in pts])
        assert st.t_npts[t] == len(pts)
        assert st.t_sse[t] == pytest.approx(float((res**2).sum()), rel=1e-9, abs=1e-12)
        if pts:
            worst = pts[int(np.argmax(np.abs(res)))]
            assert (st.cand_r[t], st.cand_c[t]) == worst
            assert st.t_err[t] == pytest.approx(np.abs(res).max(), rel=1e-9)
        else:
            assert st.hpos[t] == -1


# ----------------------------------------------------------------------------- tests


def test_orient_and_incircle_against_float_geometry():
    rng = np.random.default_rng(0)
    for _ in range(300):
        p = rng.integers(-50, 50, size=(4, 2))
        o = _orient(p[0, 0], p[0, 1], p[1, 0], p[1, 1], p[2, 0], p[2, 1])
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
        ic = _incircle(*p[0], *p[1], *p[2], *p[3])
        if abs(d2 - rad2) > 1e-6 * rad2:
            assert (ic > 0) == (d2 < rad2)
    assert _incircle(0, 0, 2, 0, 2, 2, 0, 2) == 0  # a square's corners are cocircular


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
    alive = np.flatnonzero((st.tv[: 3 * st.cnt[NT] : 3] >= 0) & (st.t_npts[: st.cnt[NT]] > 0))
    assert s.valid[st.cand_r[alive], st.cand_c[alive]].all()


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
