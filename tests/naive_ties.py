"""Slow, obvious references for the engine's cocircular ties: the Delaunay subdivision of
grid points by brute force, every triangulation of a cell, and the check that a triangulation
cuts every cell best (:func:`assert_fits`)."""

from __future__ import annotations

import numpy as np

from naive import assert_delaunay, hull_edges, naive_owned, naive_residual, naive_sse


def naive_delaunay_cells(verts, tris=None):
    """The Delaunay subdivision of grid points (exact integers): every circle through three
    vertices with no vertex strictly inside; the vertices on it form a cell. All triples by
    brute force, or, given a Delaunay triangulation ``tris`` (whose triangles meet every
    cell), the circles of its triangles. Returns a sorted list of cells, each the tuple of
    its vertex ids counter-clockwise (in (col, row)) from the (row, col)-smallest."""
    v = np.asarray(verts, dtype=np.int64)
    n = len(v)
    y, x = v[:, 0], v[:, 1]
    if tris is None:
        triples = [(a, b, c) for a in range(n) for b in range(a + 1, n) for c in range(b + 1, n)]
    else:
        triples = [tuple(int(i) for i in t) for t in tris]
    cells = set()
    for a, b, c in triples:
        ax, ay, bx, by, cx, cy = (int(q) for q in (x[a], y[a], x[b], y[b], x[c], y[c]))
        o = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
        if o == 0:
            continue
        adx, ady, bdx, bdy, cdx, cdy = ax - x, ay - y, bx - x, by - y, cx - x, cy - y
        det = (
            (adx * adx + ady * ady) * (bdx * cdy - cdx * bdy)
            + (bdx * bdx + bdy * bdy) * (cdx * ady - adx * cdy)
            + (cdx * cdx + cdy * cdy) * (adx * bdy - bdx * ady)
        )  # int64: exact for coordinates below a few thousand
        det = det if o > 0 else -det
        if (det > 0).any():
            continue
        cells.add(tuple(np.flatnonzero(det == 0).tolist()))
    out = []
    for cell in cells:
        # counter-clockwise around the centroid, from the (row, col)-smallest vertex
        my = sum(int(y[i]) for i in cell) / len(cell)
        mx = sum(int(x[i]) for i in cell) / len(cell)
        ring = sorted(cell, key=lambda i: np.arctan2(y[i] - my, x[i] - mx))
        k = ring.index(min(cell, key=lambda i: (int(y[i]), int(x[i]))))
        out.append(tuple(ring[k:] + ring[:k]))
    return sorted(out)


def naive_polygon_triangulations(poly):
    """Every triangulation of the convex polygon ``poly`` (a tuple of vertex ids in order), as
    lists of triangles in the polygon's orientation."""
    poly = tuple(poly)
    if len(poly) < 3:
        return [[]]
    if len(poly) == 3:
        return [[poly]]
    out = []
    a, b = poly[0], poly[-1]
    for m in range(1, len(poly) - 1):  # the triangle on edge (b, a) has apex poly[m]
        for left in naive_polygon_triangulations(poly[: m + 1]):
            for right in naive_polygon_triangulations(poly[m:]):
                out.append(left + right + [(a, poly[m], b)])
    return out


def naive_all_delaunay(verts, limit=5000):
    """Every Delaunay triangulation of grid points (each cell of the subdivision triangulated
    every way), as (m, 3) int arrays; at most ``limit`` of them (None when there are more)."""
    import itertools

    per_cell = [naive_polygon_triangulations(c) for c in naive_delaunay_cells(verts)]
    total = 1
    for p in per_cell:
        total *= len(p)
    if total > limit:
        return None
    return [
        np.array([t for part in combo for t in part], dtype=np.int64).reshape(-1, 3)
        for combo in itertools.product(*per_cell)
    ]


def naive_criterion(surface, verts, tris, criterion="sse"):
    """A whole triangulation's (SSE,) or (max abs error, SSE), point by point."""
    sse, mx, _ = naive_sse(surface.z, surface.valid, np.asarray(verts), np.asarray(tris))
    return (sse,) if criterion == "sse" else (mx, sse)


def naive_cell_criterion(surface, verts, tris, cell, criterion="sse"):
    """The criterion of one cell in triangulation ``tris``: over the valid grid points its
    triangles own (the documented rule, :func:`naive_owned`, so a point on a diagonal or on
    the cell's border counts once), (SSE,) or (max abs error, SSE)."""
    cs = set(cell)
    mine = [t for t in tris if set(t) <= cs]
    errs = []
    for t, pts in zip(mine, naive_owned(surface, verts, mine, hull_edges(tris))):
        errs += [naive_residual(surface, verts, t, r, c) for r, c in pts if surface.valid[r, c]]
    d = np.array(errs)
    sse = float((d * d).sum())
    return (sse,) if criterion == "sse" else (float(np.abs(d).max(initial=-1.0)), sse)


def assert_fits(surface, verts, tris, criterion="sse", rel=1e-9):
    """``tris`` is a Delaunay triangulation of ``verts`` in which every cocircular cell of the
    subdivision is triangulated best in ``criterion`` over the grid points it owns: no other
    triangulation of the cell is lexicographically lower by more than ``rel``."""
    assert_delaunay(verts, tris)
    verts = np.asarray(verts)
    tris = [tuple(int(i) for i in t) for t in tris]
    for cell in naive_delaunay_cells(verts, tris):
        if len(cell) < 4:
            continue
        cs = set(cell)
        keep = [t for t in tris if not set(t) <= cs]
        assert len(tris) - len(keep) == len(cell) - 2, f"cell {cell} is not triangulated"
        ours = naive_cell_criterion(surface, verts, tris, cell, criterion)
        for alt in naive_polygon_triangulations(cell):
            theirs = naive_cell_criterion(surface, verts, keep + alt, cell, criterion)
            assert not _better(theirs, ours, rel), (
                f"cell {cell}: {alt} fits better, {theirs} < {ours}"
            )


def _better(a, b, rel):
    """Whether criterion tuple a is lexicographically below b by more than rel."""
    for x, y in zip(a, b):
        tol = rel * max(abs(x), abs(y), 1e-12)
        if x < y - tol:
            return True
        if x > y + tol:
            return False
    return False
