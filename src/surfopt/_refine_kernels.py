"""Numba kernels of the models beyond the paper's: least-squares heights and data-dependent flips.

Both work on an arbitrary (not necessarily Delaunay) planar triangulation of grid points, and
both need every valid grid point of the hull counted exactly once *whatever the triangulation*,
so that a local change (an edge flip) can be judged by re-rasterising only the triangles it
touches. First-triangle-wins ownership (:func:`surfopt._kernels.rasterize_sse`) depends on the
triangle order, so these kernels use an order-free rule instead:

- a grid point that is a vertex (``vmap[y, x] >= 0``) is owned by no triangle: its error
  ``z - h_v`` does not depend on the triangulation, and is added once, apart;
- any other point is owned by the triangle containing it strictly, or, on an edge, by the
  triangle that contains the point nudged by ``(eps, eps**2)`` (a top-left fill rule, decided
  exactly from integer edge vectors: the two triangles sharing an edge traverse it in opposite
  directions, so exactly one claims it);
- on a hull edge (no triangle beyond), the one triangle there owns the whole edge.

Interpolation is continuous across edges, so the sum over triangles plus the vertex term is the
same Eq. (1) as :func:`surfopt.evaluation.eq1.evaluate` measures; only its split between triangles
differs. Every kernel has a naive twin in the tests.

Conventions: x = col, y = row; triangles are counter-clockwise in (x, y) (positive
``(x1-x0)(y2-y0) - (x2-x0)(y1-y0)``); edge e of a triangle is the one opposite its corner e, from
corner e+1 to corner e+2, and ``hull[e]`` says whether that edge is on the hull.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _floor_div(a, b):
    return a // b


@njit(cache=True, inline="always")
def _ceil_div(a, b):
    return -((-a) // b)


@njit(cache=True)
def _span(xa, ya, xb, yb, y, inclusive, lo, hi):
    """Narrow the column span [lo, hi] of row ``y`` to the inner side of edge a->b.

    Inside is ``E = (xb-xa)(y-ya) - (yb-ya)(x-xa) > 0``; ``E == 0`` counts when ``inclusive``
    or when the (eps, eps**2) nudge falls inside (``dy < 0``, or ``dy == 0`` and ``dx > 0``).
    Returns the new (lo, hi); an empty row gives lo > hi.
    """
    dx = xb - xa
    dy = yb - ya
    k = dx * (y - ya)
    inc = inclusive or dy < 0 or (dy == 0 and dx > 0)
    if dy > 0:
        # E >= 0  <=>  x <= xa + k/dy ; E > 0  <=>  x <= xa + (k-1)/dy (floors)
        bound = xa + (_floor_div(k, dy) if inc else _floor_div(k - 1, dy))
        if bound < hi:
            hi = bound
    elif dy < 0:
        # E >= 0  <=>  x >= xa + k/dy (ceil) ; E > 0  <=>  x >= xa + floor(k/dy) + 1
        bound = xa + (_ceil_div(k, dy) if inc else _floor_div(k, dy) + 1)
        if bound > lo:
            lo = bound
    else:
        if k < 0 or (k == 0 and not inc):
            lo = hi + 1
    return lo, hi


@njit(cache=True)
def tri_sse(z, valid, vmap, vr, vc, vz, a, b, c, h0, h1, h2):
    """SSE of the valid grid points triangle (a, b, c) owns (vertex points excluded).

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vmap : ndarray of shape (H, W), int64
        Vertex id at each grid point, -1 elsewhere.
    vr, vc : ndarray of shape (n,), int64
    vz : ndarray of shape (n,), float64
        Vertex heights.
    a, b, c : int
        Counter-clockwise vertex ids.
    h0, h1, h2 : bool
        Whether the edge opposite corner a, b, c is a hull edge.

    Returns
    -------
    sse : float
    npts : int
        Valid points owned.
    """
    H, W = z.shape
    x0, y0, x1, y1, x2, y2 = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c]
    area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    if area2 <= 0:
        return 0.0, 0
    z0, z1, z2 = vz[a], vz[b], vz[c]
    inv = 1.0 / area2
    gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
    gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
    ylo = max(min(y0, min(y1, y2)), 0)
    yhi = min(max(y0, max(y1, y2)), H - 1)
    s = 0.0
    cnt = 0
    for y in range(ylo, yhi + 1):
        lo, hi = 0, W - 1
        lo, hi = _span(x1, y1, x2, y2, y, h0, lo, hi)
        lo, hi = _span(x2, y2, x0, y0, y, h1, lo, hi)
        lo, hi = _span(x0, y0, x1, y1, y, h2, lo, hi)
        if lo > hi:
            continue
        base = z0 + gy * (y - y0)
        for x in range(lo, hi + 1):
            if not valid[y, x] or vmap[y, x] >= 0:
                continue
            d = z[y, x] - (base + gx * (x - x0))
            s += d * d
            cnt += 1
    return s, cnt


@njit(cache=True)
def tri_blocks(z, valid, vmap, vr, vc, tris, hull, G, bvec):
    """Per-triangle blocks of the least-squares normal equations.

    For each owned valid point p with barycentric weights ``w`` (corners a, b, c) this adds
    ``w w^T`` to ``G[t]`` and ``z_p w`` to ``bvec[t]``; the global system is the scatter of the
    blocks plus one unit row per vertex on a valid cell (its own point).

    Parameters
    ----------
    z, valid, vmap, vr, vc
        As :func:`tri_sse`.
    tris : ndarray of shape (m, 3), int64
        Counter-clockwise.
    hull : ndarray of shape (m, 3), bool
    G : ndarray of shape (m, 3, 3), float64
        Output (overwritten).
    bvec : ndarray of shape (m, 3), float64
        Output (overwritten).
    """
    H, W = z.shape
    for t in range(tris.shape[0]):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        for i in range(3):
            bvec[t, i] = 0.0
            for j in range(3):
                G[t, i, j] = 0.0
        x0, y0, x1, y1, x2, y2 = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area2 <= 0:
            continue
        inv = 1.0 / area2
        ylo = max(min(y0, min(y1, y2)), 0)
        yhi = min(max(y0, max(y1, y2)), H - 1)
        g00 = g01 = g02 = g11 = g12 = g22 = 0.0
        b0 = b1 = b2 = 0.0
        for y in range(ylo, yhi + 1):
            lo, hi = 0, W - 1
            lo, hi = _span(x1, y1, x2, y2, y, hull[t, 0], lo, hi)
            lo, hi = _span(x2, y2, x0, y0, y, hull[t, 1], lo, hi)
            lo, hi = _span(x0, y0, x1, y1, y, hull[t, 2], lo, hi)
            for x in range(lo, hi + 1):
                if not valid[y, x] or vmap[y, x] >= 0:
                    continue
                w1 = ((x - x0) * (y2 - y0) - (x2 - x0) * (y - y0)) * inv
                w2 = ((x1 - x0) * (y - y0) - (x - x0) * (y1 - y0)) * inv
                w0 = 1.0 - w1 - w2
                zp = z[y, x]
                g00 += w0 * w0
                g01 += w0 * w1
                g02 += w0 * w2
                g11 += w1 * w1
                g12 += w1 * w2
                g22 += w2 * w2
                b0 += w0 * zp
                b1 += w1 * zp
                b2 += w2 * zp
        G[t, 0, 0], G[t, 1, 1], G[t, 2, 2] = g00, g11, g22
        G[t, 0, 1] = G[t, 1, 0] = g01
        G[t, 0, 2] = G[t, 2, 0] = g02
        G[t, 1, 2] = G[t, 2, 1] = g12
        bvec[t, 0], bvec[t, 1], bvec[t, 2] = b0, b1, b2


@njit(cache=True)
def all_tri_sse(z, valid, vmap, vr, vc, vz, tris, hull):
    """:func:`tri_sse` of every triangle: (m,) float64 SSE and (m,) int64 owned points."""
    m = tris.shape[0]
    out = np.zeros(m, dtype=np.float64)
    npts = np.zeros(m, dtype=np.int64)
    for t in range(m):
        out[t], npts[t] = tri_sse(
            z,
            valid,
            vmap,
            vr,
            vc,
            vz,
            tris[t, 0],
            tris[t, 1],
            tris[t, 2],
            hull[t, 0],
            hull[t, 1],
            hull[t, 2],
        )
    return out, npts


@njit(cache=True)
def owner_counts(valid, vmap, vr, vc, tris, hull, counts):
    """Add 1 to ``counts`` at every grid point each triangle owns (valid or not; vertices
    excluded). For tests: over a triangulation of the hull every non-vertex point in it gets 1."""
    H, W = valid.shape
    for t in range(tris.shape[0]):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        x0, y0, x1, y1, x2, y2 = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c]
        if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) <= 0:
            continue
        for y in range(max(min(y0, min(y1, y2)), 0), min(max(y0, max(y1, y2)), H - 1) + 1):
            lo, hi = 0, W - 1
            lo, hi = _span(x1, y1, x2, y2, y, hull[t, 0], lo, hi)
            lo, hi = _span(x2, y2, x0, y0, y, hull[t, 1], lo, hi)
            lo, hi = _span(x0, y0, x1, y1, y, hull[t, 2], lo, hi)
            for x in range(lo, hi + 1):
                if vmap[y, x] < 0:
                    counts[y, x] += 1


@njit(cache=True)
def tri_worst(z, valid, vmap, vr, vc, vz, a, b, c, h0, h1, h2):
    """The owned valid point of triangle (a, b, c) with the largest abs error.

    Same ownership as :func:`tri_sse`. Returns ``(abs_error, row, col)``; ``(-1.0, -1, -1)``
    when the triangle owns no valid point.
    """
    H, W = z.shape
    x0, y0, x1, y1, x2, y2 = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c]
    area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
    best, br, bc = -1.0, -1, -1
    if area2 <= 0:
        return best, br, bc
    z0, z1, z2 = vz[a], vz[b], vz[c]
    inv = 1.0 / area2
    gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
    gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
    for y in range(max(min(y0, min(y1, y2)), 0), min(max(y0, max(y1, y2)), H - 1) + 1):
        lo, hi = 0, W - 1
        lo, hi = _span(x1, y1, x2, y2, y, h0, lo, hi)
        lo, hi = _span(x2, y2, x0, y0, y, h1, lo, hi)
        lo, hi = _span(x0, y0, x1, y1, y, h2, lo, hi)
        base = z0 + gy * (y - y0)
        for x in range(lo, hi + 1):
            if not valid[y, x] or vmap[y, x] >= 0:
                continue
            d = abs(z[y, x] - (base + gx * (x - x0)))
            if d > best:
                best, br, bc = d, y, x
    return best, br, bc


@njit(cache=True)
def _orient3(vr, vc, a, b, c):
    return (vc[b] - vc[a]) * (vr[c] - vr[a]) - (vc[c] - vc[a]) * (vr[b] - vr[a])


@njit(cache=True)
def removal_cost(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, v, t0, ring, rflag, tris_out):
    """Change of Eq. (1) if vertex v were removed and its star re-triangulated.

    The star polygon (v's neighbours in counter-clockwise order; an open chain closed by a hull
    edge when v is on the hull) is triangulated by ear clipping, taking at each step the ear of
    least SSE (a data-dependent choice, as the flips would make); the neighbours keep their
    heights. The removed vertex's own point becomes an ordinary grid point.

    Parameters
    ----------
    z, valid, vmap, vr, vc, vz, tv, tn, t_sse
        As :func:`surfopt._ddt.lop`.
    v : int
    t0 : int
        A triangle with corner v.
    ring : ndarray of shape (>= max degree + 1,), int64
        Work space.
    rflag : ndarray of the same shape, bool
        Work space.
    tris_out : ndarray of shape (>= max degree, 4), int64
        Output: the new triangles ``(a, b, c, hull bits)`` (bit e: edge opposite corner e is on
        the hull), ``deg - 2`` of them (``deg - 1`` ring vertices minus one on the hull).

    Returns
    -------
    cost : float
        New SSE minus old over the star (inf when the ring overflows the work space or no ear
        is found).
    k : int
        Triangles written to ``tris_out``.
    """
    cap = ring.shape[0]
    # Rotate clockwise to the hull (or all the way round): the first triangle of the walk.
    t = t0
    closed = False
    for _ in range(cap):
        i = 0
        while tv[t, i] != v:
            i += 1
        prev = tn[t, (i + 2) % 3]  # across edge v-p
        if prev < 0:
            break
        t = prev
        if t == t0:
            closed = True
            break
    start = t
    old = 0.0
    k = 0
    while True:
        i = 0
        while tv[t, i] != v:
            i += 1
        if k >= cap - 1:
            return np.inf, 0
        ring[k] = tv[t, (i + 1) % 3]
        rflag[k] = tn[t, i] < 0  # edge p -> q opposite v
        k += 1
        old += t_sse[t]
        nxt = tn[t, (i + 1) % 3]  # across edge v-q
        if nxt < 0:
            ring[k] = tv[t, (i + 2) % 3]
            rflag[k] = True  # the closing edge q_last -> p_first replaces two hull edges
            k += 1
            break
        t = nxt
        if t == start:
            break
    if not closed and (k < 3 or _orient3(vr, vc, ring[k - 1], v, ring[0]) != 0):
        return np.inf, 0  # a hull corner: removing it would shrink the hull
    if valid[vr[v], vc[v]]:
        d = z[vr[v], vc[v]] - vz[v]
        old += d * d
    vmap[vr[v], vc[v]] = -1
    new = 0.0
    nt = 0
    ok = True
    while k > 3:
        best = np.inf
        bj = -1
        for j in range(k):
            p, q, r = ring[(j - 1) % k], ring[j], ring[(j + 1) % k]
            if _orient3(vr, vc, p, q, r) <= 0:
                continue
            inside = False
            for o in range(k):
                w = ring[o]
                if w == p or w == q or w == r:
                    continue
                if (
                    _orient3(vr, vc, p, q, w) >= 0
                    and _orient3(vr, vc, q, r, w) >= 0
                    and _orient3(vr, vc, r, p, w) >= 0
                ):
                    inside = True
                    break
            if inside:
                continue
            s, _ = tri_sse(z, valid, vmap, vr, vc, vz, p, q, r, rflag[j], False, rflag[(j - 1) % k])
            if s < best:
                best, bj = s, j
        if bj < 0:
            ok = False
            break
        jp = (bj - 1) % k
        tris_out[nt, 0], tris_out[nt, 1], tris_out[nt, 2] = ring[jp], ring[bj], ring[(bj + 1) % k]
        tris_out[nt, 3] = (1 if rflag[bj] else 0) | (4 if rflag[jp] else 0)
        nt += 1
        new += best
        rflag[jp] = False  # the new diagonal ring[jp] -> ring[bj+1] is interior
        for j in range(bj, k - 1):
            ring[j] = ring[j + 1]
            rflag[j] = rflag[j + 1]
        k -= 1
    if ok:
        p, q, r = ring[0], ring[1], ring[2]
        if _orient3(vr, vc, p, q, r) <= 0:
            ok = False
        else:
            s, _ = tri_sse(z, valid, vmap, vr, vc, vz, p, q, r, rflag[1], rflag[2], rflag[0])
            tris_out[nt, 0], tris_out[nt, 1], tris_out[nt, 2] = p, q, r
            tris_out[nt, 3] = (
                (1 if rflag[1] else 0) | (2 if rflag[2] else 0) | (4 if rflag[0] else 0)
            )
            nt += 1
            new += s
    vmap[vr[v], vc[v]] = v
    if not ok:
        return np.inf, 0
    return new - old, nt


@njit(cache=True)
def removal_costs(z, valid, vmap, vr, vc, vz, tv, tn, t_sse, removable, out):
    """:func:`removal_cost` of every vertex (inf where not ``removable``)."""
    n = vr.shape[0]
    vt = np.full(n, -1, dtype=np.int64)
    for t in range(tv.shape[0]):
        for i in range(3):
            vt[tv[t, i]] = t
    ring = np.empty(256, dtype=np.int64)
    rflag = np.empty(256, dtype=np.bool_)
    tris_out = np.empty((256, 4), dtype=np.int64)
    for v in range(n):
        if not removable[v] or vt[v] < 0:
            out[v] = np.inf
            continue
        out[v], _ = removal_cost(
            z, valid, vmap, vr, vc, vz, tv, tn, t_sse, v, vt[v], ring, rflag, tris_out
        )


@njit(cache=True)
def worst_points(z, valid, vmap, vr, vc, vz, tv, tn, out_err, out_r, out_c):
    """:func:`tri_worst` of every triangle."""
    for t in range(tv.shape[0]):
        out_err[t], out_r[t], out_c[t] = tri_worst(
            z,
            valid,
            vmap,
            vr,
            vc,
            vz,
            tv[t, 0],
            tv[t, 1],
            tv[t, 2],
            tn[t, 0] < 0,
            tn[t, 1] < 0,
            tn[t, 2] < 0,
        )
