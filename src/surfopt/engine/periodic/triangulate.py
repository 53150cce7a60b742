"""The Delaunay triangulation of grid points on a cylinder (columns periodic with period W).

Two ways, one answer up to cocircular ties. When the vertices hold the grid's four corners
(every periodic problem on a full grid does), the planar triangulation plus a strip across the
seam is flipped to Delaunay (:func:`zipped_delaunay`): the planar ties survive. Otherwise, the
vertex set is replicated into a ghost band of ``g`` columns on each side (copies
of the opposite columns), the extended set is triangulated in the plane with the one
triangulation of :func:`planar_delaunay` (the evaluator's), and each triangle of the cylinder is
kept once: the copy whose *Delaunay cell* (the triangles joined by exactly cocircular edges, so
a tie broken differently in two copies never mixes) has its leftmost vertex in the real columns.
The result is certified, not assumed: it must tile the cylinder's hull exactly once (no
repeated edge, area equal to the hull's) and be locally Delaunay across every edge, the seam's
included; otherwise the band is widened and the triangulation redone.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from ..hull import hull_points

#: Columns of the extended grid: each side gets at least this many ghost columns.
MIN_GHOST = 8
#: A periodic problem keeps a boundary vertex (top and bottom) every 1/BOUNDARY_PARTS turn: the
#: fewest that keep every triangle under half the turn (each a budget vertex taken from the
#: method, so few matter at small n).
BOUNDARY_PARTS = 3


class _Shape:
    """A stand-in surface for the engine's build (geometry needs no heights)."""

    def __init__(self, shape):
        self.shape = shape
        self.z = np.zeros(shape)
        self.valid = np.ones((1, 1), dtype=bool)


def planar_delaunay(vertices_rc) -> np.ndarray:
    """The planar Delaunay triangulation of grid points with the engine's canonical ties.

    The same build as :func:`surfopt.evaluation.eq1.delaunay` (which the evaluator uses), here
    so the engine layer needs nothing above it. (m, 3) int64 indices, counter-clockwise."""
    from ..tin import build, state_triangles

    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    shape = (int(v[:, 0].max()) + 1, int(v[:, 1].max()) + 1)
    st, order = build(_Shape(shape), v, name="vertices_rc")
    return order[state_triangles(st)]


class PeriodicTriangulationError(RuntimeError):
    """No certified periodic triangulation (too few vertices for the turn)."""


def unwrap_columns(cols: np.ndarray, W: int) -> np.ndarray:
    """Minimal unwrap of triangle vertex columns.

    Parameters
    ----------
    cols : ndarray of shape (m, 3), int
        Real columns in [0, W).
    W : int

    Returns
    -------
    ndarray of shape (m, 3), int64
        Column 0 unchanged, the others shifted by multiples of W to within W/2 of it.
    """
    c = np.asarray(cols, dtype=np.int64).reshape(-1, 3)
    d = np.mod(c - c[:, :1] + W // 2, W) - W // 2
    return c[:, :1] + d


def seam_mask(vertices_rc, triangles, W: int) -> np.ndarray:
    """(m,) bool: triangles that cross the seam (their minimal unwrap leaves [0, W))."""
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    u = unwrap_columns(v[t, 1], W)
    return (u.min(axis=1) < 0) | (u.max(axis=1) >= W)


def _incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """Exact in-circle determinant on int64 arrays (> 0: d inside ccw a, b, c)."""
    adx, ady, bdx, bdy, cdx, cdy = ax - dx, ay - dy, bx - dx, by - dy, cx - dx, cy - dy
    ad, bd, cd = adx * adx + ady * ady, bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy
    return (
        ad * (bdx * cdy - cdx * bdy) + bd * (cdx * ady - adx * cdy) + cd * (adx * bdy - bdx * ady)
    )


def _lower_chain(x, y):
    """Lower convex hull (monotone chain) of points sorted by x: indices."""
    out: list = []
    for i in range(len(x)):
        while len(out) >= 2:
            o, a = out[-2], out[-1]
            if (x[a] - x[o]) * (y[i] - y[o]) - (y[a] - y[o]) * (x[i] - x[o]) <= 0:
                out.pop()
            else:
                break
        out.append(i)
    return np.asarray(out, dtype=np.int64)


def _periodic_chain(cols, rows, W, top: bool):
    """The top (least rows) or bottom chain of the cylinder's hull of points over 3 periods.

    Returns (x, y) of the chain vertices over columns [-W, 2W), x ascending.
    """
    order = np.lexsort((rows if top else -rows, cols))
    c, r = cols[order], rows[order]
    first = np.r_[True, c[1:] != c[:-1]]  # one point per column: the extreme one
    c, r = c[first], r[first]
    x = np.concatenate([c - W, c, c + W]).astype(np.float64)
    y = np.concatenate([r, r, r]).astype(np.float64)
    sign = 1.0 if top else -1.0
    idx = _lower_chain(x, sign * y)
    return x[idx], y[idx]


def hull_area(vertices_rc, W: int) -> float:
    """Area, in (col, row) units, of the cylinder's convex hull of grid points (one turn)."""
    v = np.asarray(vertices_rc, dtype=np.int64)
    xt, yt = _periodic_chain(v[:, 1], v[:, 0], W, True)
    xb, yb = _periodic_chain(v[:, 1], v[:, 0], W, False)

    def integral(x, y):
        xs = np.r_[0.0, x[(x > 0) & (x < W)], float(W)]
        ys = np.interp(xs, x, y)
        return float(np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(xs)))

    return integral(xb, yb) - integral(xt, yt)


def periodic_fixed_points(
    valid: np.ndarray, parts: int = BOUNDARY_PARTS, flat_hull: bool = False
) -> np.ndarray:
    """The points a periodic problem keeps: its hull on the cylinder, and a boundary vertex
    every third of a turn.

    The vertices of the cylinder's top and bottom chains (so the mesh covers every valid
    point), and the top and bottom valid point of the valid columns nearest 0, W/3 and 2W/3
    (so the boundary of a periodic mesh has a vertex at least every third of a turn, and no
    triangle spans half of it). The flat hull is not among them by default: a method that
    works on the cut-open grid needs it (:func:`surfopt.optimize.periodic.flat_problem`).

    Parameters
    ----------
    valid : ndarray of shape (H, W), bool
    parts : int
        A boundary vertex every 1/parts turn (at least 3).
    flat_hull : bool
        Add the hull of the valid points in the plane.

    Returns
    -------
    ndarray of shape (k, 2), int64
        Distinct valid (row, col) points, row-major sorted.
    """
    H, W = valid.shape
    cols = np.flatnonzero(valid.any(axis=0))
    top = valid[:, cols].argmax(axis=0)
    bot = H - 1 - valid[::-1, cols].argmax(axis=0)
    at = np.round(np.arange(parts) * W / parts).astype(np.int64)
    # The valid column nearest each target, round the turn (the lower one of a tie).
    d = np.abs(cols[None, :] - at[:, None])
    near = cols[np.argmin(np.minimum(d, W - d), axis=1)]
    pts = [hull_points(valid) if flat_hull else np.zeros((0, 2), dtype=np.int64)]
    for is_top, rows in ((True, top), (False, bot)):
        x, _ = _periodic_chain(cols, rows, W, is_top)
        xc = np.unique(x[(x >= 0) & (x < W)].astype(np.int64))
        k = np.searchsorted(cols, np.union1d(xc, near))
        pts.append(np.c_[rows[k], cols[k]])
    out = np.unique(np.concatenate(pts), axis=0).astype(np.int64)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def _attempt(v, W, g, triangulate):
    """One try with ghost band g: (triangles into v) or None when not certified."""
    n = len(v)
    k_max = -(-g // W)
    shifts = np.arange(-k_max, k_max + 1)
    ecol = (v[:, 1][None, :] + g + shifts[:, None] * W).ravel()
    src = np.tile(np.arange(n), len(shifts))
    erow = np.tile(v[:, 0], len(shifts))
    inside = (ecol >= 0) & (ecol < W + 2 * g)
    ecol, erow, src = ecol[inside], erow[inside], src[inside]
    tri = triangulate(np.c_[erow, ecol])
    m = len(tri)
    if m == 0:
        return None
    # Delaunay cells: triangles joined across exactly cocircular edges.
    a, b = tri.reshape(-1), tri[:, [1, 2, 0]].reshape(-1)
    N = len(ecol)
    key, twin = a * N + b, b * N + a
    order = np.argsort(key)
    pos = np.searchsorted(key[order], twin)
    pos = np.minimum(pos, len(key) - 1)
    has = key[order][pos] == twin
    h1 = np.flatnonzero(has)
    h2 = order[pos[has]]
    t1, t2 = h1 // 3, h2 // 3
    opp2 = tri.reshape(-1)[3 * t2 + (h2 % 3 + 2) % 3]
    x, y = ecol, erow
    p = tri[t1]
    det = _incircle(x[p[:, 0]], y[p[:, 0]], x[p[:, 1]], y[p[:, 1]], x[p[:, 2]], y[p[:, 2]],
                    x[opp2], y[opp2])  # fmt: skip
    zero = det == 0
    graph = coo_matrix((np.ones(zero.sum()), (t1[zero], t2[zero])), shape=(m, m))
    _, comp = connected_components(graph, directed=False)
    anchor = np.full(comp.max() + 1, np.iinfo(np.int64).max)
    np.minimum.at(anchor, comp, ecol[tri].min(axis=1))
    kept = tri[(anchor[comp] >= g) & (anchor[comp] < W + g)]
    ec = ecol[kept]
    if len(kept) == 0 or (ec.max(axis=1) - ec.min(axis=1)).max() * 2 >= W:
        return None
    out = src[kept]
    # Certificate 1: no directed edge twice (no overlap), and the area of the hull (no gap).
    ea, eb = out.reshape(-1), out[:, [1, 2, 0]].reshape(-1)
    dc = (ec[:, [1, 2, 0]] - ec).reshape(-1)
    ident = np.c_[ea, eb, dc]
    uniq, first = np.unique(ident, axis=0, return_index=True)
    if len(uniq) != len(ident):
        return None
    er = erow[kept]
    area2 = (ec[:, 1] - ec[:, 0]) * (er[:, 2] - er[:, 0]) - (ec[:, 2] - ec[:, 0]) * (
        er[:, 1] - er[:, 0]
    )
    if (area2 <= 0).any() or abs(0.5 * area2.sum() - hull_area(v, W)) > 1e-6 * max(1.0, W):
        return None
    # Certificate 2: locally Delaunay across every interior edge, the seam's included.
    rev = np.c_[eb, ea, -dc]
    lookup = {tuple(r): i for i, r in enumerate(ident.tolist())}
    pairs = [(i, lookup.get(tuple(r))) for i, r in enumerate(rev.tolist())]
    pairs = np.array([(i, j) for i, j in pairs if j is not None], dtype=np.int64).reshape(-1, 2)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        ti, tj = i // 3, j // 3
        # The twin's opposite corner, moved so that the shared edge coincides.
        shift = ec.reshape(-1)[i] - ec.reshape(-1)[3 * tj + (j % 3 + 1) % 3]
        oj = 3 * tj + (j % 3 + 2) % 3
        ox, oy = ec.reshape(-1)[oj] + shift, er.reshape(-1)[oj]
        d = _incircle(ec[ti, 0], er[ti, 0], ec[ti, 1], er[ti, 1], ec[ti, 2], er[ti, 2], ox, oy)
        if (d > 0).any():
            return None
    return out


def periodic_delaunay(vertices_rc, W: int, H: int | None = None, *, triangulate=None) -> np.ndarray:
    """The Delaunay triangulation of grid points on a cylinder of W columns.

    Parameters
    ----------
    vertices_rc : array_like of shape (n, 2), int
        Distinct (row, col) points, columns in [0, W).
    W : int
        Columns in one turn.
    H : int, optional
        Rows of the grid. With it, a vertex set holding the grid's four corners is triangulated
        by :func:`zipped_delaunay` (the planar mesh, flipped to Delaunay across the seam);
        otherwise, or when that fails, through the ghost band.
    triangulate : callable, optional
        Planar triangulation of (k, 2) (row, col) points into ccw triangles (default: the
        evaluator's, :func:`planar_delaunay`).

    Returns
    -------
    ndarray of shape (m, 3), int64
        Indices into ``vertices_rc``, counter-clockwise in (col, row) in their minimal unwrap
        (:func:`unwrap_columns`); each triangle of the cylinder once.

    Raises
    ------
    PeriodicTriangulationError
        When no band up to two turns wide certifies (only for very few vertices).
    """
    if triangulate is None:
        triangulate = planar_delaunay
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    if len(v) < 3 or v[:, 1].min() < 0 or v[:, 1].max() >= W:
        raise PeriodicTriangulationError("vertices_rc: at least 3 points with columns in [0, W)")
    if H is not None:
        tris = zipped_delaunay(v, W, H, triangulate=triangulate)
        if tris is not None:
            return tris
    g = max(MIN_GHOST, W // 4)
    while True:
        tris = _attempt(v, W, g, triangulate)
        if tris is not None:
            return tris
        if g >= 2 * W:
            raise PeriodicTriangulationError(
                f"{len(v)} vertices do not triangulate the cylinder (a triangle would span half "
                "the turn); use more vertices"
            )
        g = min(2 * g, 2 * W)


def zip_seam(vertices_rc, W: int) -> np.ndarray:
    """The strip joining column W-1's vertices to column 0's (placed at column W), by row.

    Each triangle takes the next vertex from the chain whose next row comes first (ties: the
    column W-1 chain). Indices into ``vertices_rc``, counter-clockwise in (col, row) once the
    column-0 vertices sit at column W.
    """
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    left = np.flatnonzero(v[:, 1] == W - 1)
    left = left[np.argsort(v[left, 0], kind="stable")]
    right = np.flatnonzero(v[:, 1] == 0)
    right = right[np.argsort(v[right, 0], kind="stable")]
    out = []
    i = j = 0
    while i < len(left) - 1 or j < len(right) - 1:
        step_left = j == len(right) - 1 or (
            i < len(left) - 1 and v[left[i + 1], 0] <= v[right[j + 1], 0]
        )
        if step_left:
            out.append((left[i], right[j], left[i + 1]))
            i += 1
        else:
            out.append((left[i], right[j], right[j + 1]))
            j += 1
    return np.asarray(out, dtype=np.int64).reshape(-1, 3)


def _flip_to_delaunay(v, tris, ucols, start=0):
    """Lawson flips of strictly illegal edges on a periodic triangulation (arrays, in place).

    ``tris[t]`` (m, 3) are vertex ids, ``ucols[t]`` their unwrapped columns (counter-clockwise).
    Triangles before ``start`` are Delaunay among themselves, so only the edges of the others
    start the flipping. Only edges whose in-circle test is strictly positive flip, so cocircular
    ties keep the diagonal they had (the planar triangulation's).
    """
    rows = v[:, 0].tolist()
    nxt = [1, 2, 0]
    keys = zip(
        tris.ravel().tolist(),
        tris[:, nxt].ravel().tolist(),
        (ucols[:, nxt] - ucols).ravel().tolist(),
        strict=True,
    )
    edge = dict(zip(keys, np.repeat(np.arange(len(tris)), 3).tolist(), strict=True))

    def put(t, corners, cols):
        tris[t] = corners
        ucols[t] = cols
        for k in range(3):
            j = (k + 1) % 3
            edge[(corners[k], corners[j], cols[j] - cols[k])] = t

    def drop(t):
        (a, b, c), (ca, cb, cc) = tris[t].tolist(), ucols[t].tolist()
        for k in ((a, b, cb - ca), (b, c, cc - cb), (c, a, ca - cc)):
            edge.pop(k, None)

    stack = [k for k, t in edge.items() if t >= start]
    while stack:
        key = stack.pop()
        t1 = edge.get(key)
        if t1 is None:
            continue
        a, b, dab = key
        t2 = edge.get((b, a, -dab))
        if t2 is None:
            continue
        p1, c1 = tris[t1].tolist(), ucols[t1].tolist()
        k1 = p1.index(a)
        c = p1[(k1 + 2) % 3]
        ca, cb, cc = c1[k1], c1[(k1 + 1) % 3], c1[(k1 + 2) % 3]
        p2, c2 = tris[t2].tolist(), ucols[t2].tolist()
        k2 = p2.index(b)
        if p2[(k2 + 1) % 3] != a:
            continue
        d = p2[(k2 + 2) % 3]
        cd = c2[(k2 + 2) % 3] + ca - c2[(k2 + 1) % 3]  # the twin moved onto t1's copy of a
        det = _incircle(ca, rows[a], cb, rows[b], cc, rows[c], cd, rows[d])  # Python ints: exact
        if det <= 0:
            continue
        drop(t1)
        drop(t2)
        put(t1, [c, a, d], [cc, ca, cd])
        put(t2, [d, b, c], [cd, cb, cc])
        stack += [(a, d, cd - ca), (d, b, cb - cd), (b, c, cc - cb), (c, a, ca - cc)]


def zipped_delaunay(vertices_rc, W: int, H: int, *, triangulate=None) -> np.ndarray | None:
    """The cylinder's Delaunay triangulation grown from the planar one, or None.

    When the vertices include the four corners of the (H, W) grid, the planar Delaunay
    triangulation (ties broken as the evaluator does) plus the strip across the seam
    (:func:`zip_seam`) triangulate the cylinder; Lawson flips of the strictly illegal edges
    then make it Delaunay there. Away from the seam nothing flips, so the mesh is the planar
    one, ties included: an optimizer's selection keeps the triangles it was optimized on.

    Returns
    -------
    ndarray of shape (m, 3), int64, or None
        None without the four corners, or when a triangle would span half the turn.
    """
    if triangulate is None:
        triangulate = planar_delaunay
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    cells = set((v[:, 0] * W + v[:, 1]).tolist())
    if not {0, W - 1, (H - 1) * W, (H - 1) * W + W - 1} <= cells or W < 4:
        return None
    flat = np.asarray(triangulate(v), dtype=np.int64).reshape(-1, 3)
    strip = zip_seam(v, W)
    t = np.concatenate([flat, strip])
    sc = v[strip, 1]
    u = np.concatenate([v[flat, 1], np.where(sc == 0, W, sc)])
    _flip_to_delaunay(v, t, u, start=len(flat))
    if len(t) and ((u.max(axis=1) - u.min(axis=1)) * 2 >= W).any():
        return None
    return t
