"""The rasteriser: which grid points a triangle owns, row by row, and what they add up to.

Every Eq. (1) figure in surfopt on grid vertices (the evaluator, greedy insertion, local
search, the data-dependent flips and the least-squares assembly) walks a triangle's grid
points with :func:`span_start` / :func:`span_next`, so they all count the same points, and
interpolates with :func:`plane`.

Ownership rule (the one rule; each valid grid point of a triangulated region counted once):

- a grid point that is a corner of the triangle is owned by no triangle: it belongs to its
  vertex (its error, ``z - h_v``, does not depend on the triangulation and is added once,
  apart; it is 0 with the grid's heights);
- any other point belongs to the triangle containing it strictly, or, on an edge, to the
  triangle that contains the point nudged by an infinitesimal ``(eps, eps**2)`` in (x, y) =
  (col, row): for an edge traversed counter-clockwise from a to b, the triangle owns the
  edge's points when ``dy < 0 or (dy == 0 and dx > 0)`` (``dx, dy = b - a``); the two triangles
  sharing an edge traverse it in opposite directions, so exactly one owns it;
- a hull edge (no triangle beyond; a border edge of the mesh) is owned whole by its one
  triangle.

So the rule is order-free: any planar triangulation of a region owns each of the region's
grid points exactly once, whatever the triangles' order, and re-rasterising only the
triangles an operation changed gives the exact change of the total.

The column bounds are exact integer arithmetic: each edge's bound is solved once per
triangle (a float64 floor that is exact on integers, :func:`_bound`) and then stepped from row
to row with integer carries, so no point is tested twice or missed, and no row costs a
division.

Conventions: x = col, y = row; a triangle's corners (x0, y0), (x1, y1), (x2, y2) run
counter-clockwise in (x, y) (``orient > 0``); edge k runs from corner k to corner k + 1, and
``i0, i1, i2`` say whether the triangle owns the points on edges 0, 1, 2 (:func:`owns_edge`);
coordinates are integers (grid points).

Fractional corners (free positions, the model search, any mesh) follow the same rule in its
symbolic form: :func:`inside_edge` tests a point against an edge's float edge function, computed
on the edge's canonical direction (lower vertex id first) so the two triangles of an edge see
bit-identical values of opposite sign, with ties decided by :func:`owns_edge`; the rows are
walked over a candidate window (:func:`row_window`, the float solution of the same bounds,
widened by one column) in which the exact test decides.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, _nrt=False, inline="always")
def owns_edge(hull, dx, dy):
    """Whether a triangle owns the points on its edge of direction (dx, dy) (the rule above)."""
    if hull:
        return True
    return dy < 0 or (dy == 0 and dx > 0)


@njit(cache=True, _nrt=False, inline="always")
def edge_value(xa, ya, xb, yb, a, b, px, py):
    """Edge function of a -> b at p, ``(xb - xa)(py - ya) - (yb - ya)(px - xa)`` (> 0: p is on
    the left, inside a counter-clockwise triangle), computed on the canonical direction (the
    lower of vertex ids a, b first) and negated for the other, so both sides of an edge get
    exactly opposite numbers whatever the (float) end points."""
    if a < b:
        return (xb - xa) * (py - ya) - (yb - ya) * (px - xa)
    return -((xa - xb) * (py - yb) - (ya - yb) * (px - xb))


@njit(cache=True, _nrt=False, inline="always")
def inside_edge(xa, ya, xb, yb, a, b, px, py, hull):
    """Whether edge a -> b of a counter-clockwise triangle lets the triangle own p (the rule
    above, float end points): strictly left of it, or on it and the edge owned
    (:func:`owns_edge`; ``hull``: no triangle beyond)."""
    e = edge_value(xa, ya, xb, yb, a, b, px, py)
    if e > 0.0:
        return True
    if e < 0.0:
        return False
    return owns_edge(hull, xb - xa, yb - ya)


@njit(cache=True, _nrt=False, inline="always")
def row_window(x0, y0, x1, y1, x2, y2, y, W):
    """Candidate columns [lo, hi] of row y for a counter-clockwise triangle with float corners.

    The edges' crossings of the row, solved in floats and widened by one column (so rounding
    never loses a point) and clipped to [0, W - 1]; the exact per-point test
    (:func:`inside_edge`) decides within it.
    """
    lo_f = -1e300
    hi_f = 1e300
    for k3 in range(3):
        if k3 == 0:
            xa, ya, xb, yb = x0, y0, x1, y1
        elif k3 == 1:
            xa, ya, xb, yb = x1, y1, x2, y2
        else:
            xa, ya, xb, yb = x2, y2, x0, y0
        dy = yb - ya
        if dy != 0.0:
            xcut = xa + (xb - xa) * (y - ya) / dy
            if dy > 0:
                hi_f = min(hi_f, xcut)
            else:
                lo_f = max(lo_f, xcut)
    lo = max(int(np.floor(max(lo_f, -1.0))) - 1, 0)
    hi = min(int(np.ceil(min(hi_f, float(W)))) + 1, W - 1)
    return lo, hi


@njit(cache=True, _nrt=False, inline="always")
def plane(x0, y0, z0, x1, y1, z1, x2, y2, z2):
    """Gradient (gx, gy) of the plane through three points (any non-zero-area triangle):
    its height at (x, y) is ``z0 + gx (x - x0) + gy (y - y0)``."""
    inv = 1.0 / ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
    gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
    gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
    return gx, gy


@njit(cache=True, _nrt=False, inline="always")
def _bound(xa, ya, xb, yb, inc, y):
    """One edge's column bound at row y, as a walker stepped row by row without dividing.

    The bound is ``xa + q`` with ``q = floor(k / m)``, ``m = |dy|``, ``k = (xb - xa)(y - ya)
    - (0 if inc else 1)`` (inside is ``E >= 0``, or ``E >= 1`` on integers when the edge is not
    owned): an upper bound when dy > 0, a lower one ``xa - floor(k / m)`` (kept negated) when
    dy < 0. The
    float64 division is exact here: for |k| < 2^52 and |dy| < 2^26 a quotient of integers that
    is not an integer is at least 1/|dy| away from one, so rounding never crosses it.
    Returns (x, q, r, m, qs, rs): k grows by xb - xa a row, so q grows by qs and its remainder
    r by rs, carrying at m = |dy|.
    """
    k = (xb - xa) * (y - ya)
    if not inc:
        k -= 1
    dy = yb - ya
    dxe = xb - xa
    m = dy if dy > 0 else -dy
    q = np.int64(np.floor(k / m))
    qs = np.int64(np.floor(dxe / m))
    r = k - q * m
    rs = dxe - qs * m
    if dy > 0:
        return xa, q, r, m, qs, rs
    # x >= xa + ceil(k / dy) = xa - floor(k / m): the same walk, negated (carries downwards).
    return xa, -q, -r, m, -qs, -rs


@njit(cache=True, _nrt=False, inline="always")
def _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, k3, y):
    """:func:`_bound` of edge k3 (corner k3 -> k3 + 1) at row y."""
    if k3 == 0:
        return _bound(x0, y0, x1, y1, i0, y)
    if k3 == 1:
        return _bound(x1, y1, x2, y2, i1, y)
    return _bound(x2, y2, x0, y0, i2, y)


@njit(cache=True, _nrt=False, inline="always")
def span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, W):
    """Set up the row walk of a triangle's owned grid points (see :func:`span_next`).

    Returns (ylo, yhi, walker): the rows to visit, clipped to the grid, and the state
    :func:`span_next` steps; spans are clipped to the columns [0, W - 1]. One edge bounds every
    row on one side; on the other, the two edges meeting at the middle corner take turns at
    its row ``ym`` (at that row both bounds are the corner, which the span loses anyway), so a
    row steps two walkers. A triangle with a horizontal edge has one edge a side; a horizontal
    edge the triangle does not own removes its whole row (its top or bottom).
    """
    ylo = min(y0, min(y1, y2))
    yhi = max(y0, max(y1, y2))
    if y0 == y1 and not i0:
        if y0 == ylo:
            ylo += 1
        else:
            yhi -= 1
    if y1 == y2 and not i1:
        if y1 == ylo:
            ylo += 1
        else:
            yhi -= 1
    if y2 == y0 and not i2:
        if y2 == ylo:
            ylo += 1
        else:
            yhi -= 1
    ylo = max(ylo, 0)
    yhi = min(yhi, H - 1)
    if y0 != y1 and y1 != y2 and y2 != y0:
        # m: the middle corner; edges m - 1 -> m and m -> m + 1 share a side, the edge
        # m + 1 -> m - 1 (k3 = m + 1) is the other. An edge running down (dy > 0) bounds its
        # rows from above.
        if (y0 - y1) * (y0 - y2) < 0:
            m, ym, yp = 0, y0, y2
        elif (y1 - y0) * (y1 - y2) < 0:
            m, ym, yp = 1, y1, y0
        else:
            m, ym, yp = 2, y2, y1
        e_in = (m + 2) % 3  # ends at m, from corner m - 1 at row yp
        first, second = (e_in, m) if yp < ym else (m, e_in)
        short_up = ym > yp  # edge e_in runs down
        w_one = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, (m + 1) % 3, ylo)
        if ylo >= ym:
            w_a = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, second, ylo)
            w_b = w_a
            ym = -1
        else:
            w_a = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, first, ylo)
            w_b = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, second, ym)
        if short_up:
            return ylo, yhi, (w_a, w_one, w_b, ym, True, W)
        return ylo, yhi, (w_one, w_a, w_b, ym, False, W)
    # One horizontal edge: the two others, one running down (upper bound), one up.
    if y0 == y1:
        ku = 1 if y2 > y1 else 2
    elif y1 == y2:
        ku = 2 if y0 > y2 else 0
    else:
        ku = 0 if y1 > y0 else 1
    kl = 3 - ku - (0 if y0 == y1 else (1 if y1 == y2 else 2))
    w_u = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, ku, ylo)
    w_l = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, kl, ylo)
    return ylo, yhi, (w_u, w_l, w_u, -1, True, W)


@njit(cache=True, _nrt=False, inline="always")
def _up(w):
    x, q, r, m, qs, rs = w
    r += rs
    carry = np.int64(r >= m)  # branch-free: the carries are as good as random
    return (x, q + qs + carry, r - carry * m, m, qs, rs)


@njit(cache=True, _nrt=False, inline="always")
def _down(w):
    x, q, r, m, qs, rs = w
    r += rs
    carry = np.int64(r <= -m)
    return (x, q + qs - carry, r + carry * m, m, qs, rs)


@njit(cache=True, _nrt=False, inline="always")
def span_next(x0, y0, x1, y1, x2, y2, y, walker):
    """Columns [lo, hi] the triangle owns on row y (lo > hi: none), and the walker for y + 1.

    Rows must be visited in order from the ``ylo`` of :func:`span_start`. The corners, which
    their vertices own, are cut off the span ends (a corner is an extreme point of the
    triangle, so it can only end its row's span).
    """
    up, lw, nxt, ym, short_up, W = walker
    if y == ym:
        if short_up:
            up = nxt
        else:
            lw = nxt
    hi = min(up[0] + up[1], W - 1)
    lo = max(lw[0] + lw[1], 0)
    walker = (_up(up), _down(lw), nxt, ym, short_up, W)
    if lo <= hi and (y == y0 or y == y1 or y == y2):
        for _ in range(2):  # twice: two corners can end one row (a horizontal edge)
            if y == y0:
                if lo == x0:
                    lo += 1
                elif hi == x0:
                    hi -= 1
            if y == y1:
                if lo == x1:
                    lo += 1
                elif hi == x1:
                    hi -= 1
            if y == y2:
                if lo == x2:
                    lo += 1
                elif hi == x2:
                    hi -= 1
    return lo, hi, walker


@njit(cache=True, _nrt=False, inline="always")
def tri_sum(z, valid, x0, y0, z0, x1, y1, z1, x2, y2, z2, i0, i1, i2, resid, track):
    """Squared residuals of the valid grid points a triangle owns, and its worst point.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    x0, y0, z0, x1, y1, z1, x2, y2, z2 : number
        Counter-clockwise corners (col, row, height).
    i0, i1, i2 : bool
        Owned edges (:func:`owns_edge`).
    resid : ndarray of shape (H, W) or (0, 0), float64
        Output: the signed residual ``z - plane`` at every owned valid point (skipped when
        empty).
    track : bool
        Find the worst point (pass a constant: the pixel loop is compiled without it when
        False, and then worst, wr, wc stay -1).

    Returns
    -------
    sse : float
    npts : int
        Owned valid points.
    worst, wr, wc : float, int, int
        Largest abs residual and its point; (-1.0, -1, -1) when no valid point is owned.
    """
    H, W = z.shape
    gx, gy = plane(x0, y0, z0, x1, y1, z1, x2, y2, z2)
    want = resid.shape[0] > 0
    ylo, yhi, w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, W)
    ssum = 0.0
    npts = 0
    best = -1.0
    br = -1
    bc = -1
    for y in range(ylo, yhi + 1):
        lo, hi, w = span_next(x0, y0, x1, y1, x2, y2, y, w)
        if lo > hi:
            continue
        base = z0 + gy * (y - y0) - gx * x0
        uy = np.uint64(y)  # unsigned indices: no wraparound checks in the pixel loop
        for x in range(np.uint64(lo), np.uint64(hi + 1)):
            if valid[uy, x]:
                d = z[uy, x] - (base + gx * x)
                ssum += d * d
                npts += 1
                if want:
                    resid[uy, x] = d
                if track:
                    ad = abs(d)
                    if ad > best:
                        best = ad
                        br = y
                        bc = x
    return ssum, npts, best, br, bc


@njit(cache=True, _nrt=False, inline="always")
def tri_setup(vr, vc, a, b, c, h0, h1, h2):
    """Corners (col, row) of counter-clockwise triangle (a, b, c) and the edges it owns.

    ``h0, h1, h2``: whether its edges a -> b, b -> c, c -> a are on the hull (or the mesh
    border).
    """
    x0, y0, x1, y1, x2, y2 = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c]
    i0 = owns_edge(h0, x1 - x0, y1 - y0)
    i1 = owns_edge(h1, x2 - x1, y2 - y1)
    i2 = owns_edge(h2, x0 - x2, y0 - y2)
    return x0, y0, x1, y1, x2, y2, i0, i1, i2


@njit(cache=True)
def rasterize(z, valid, vr, vc, vz, tris, hull, per_tri, resid):
    """Eq. (1) of a triangulation of grid points, triangle by triangle (the module's rule).

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vr, vc : ndarray of shape (n,), int64
        Vertex rows and columns.
    vz : ndarray of shape (n,), float64
        Vertex heights.
    tris : ndarray of shape (m, 3), int64
        Counter-clockwise in (col, row); zero-area triangles own nothing.
    hull : ndarray of shape (m, 3), bool
        ``hull[t, k]``: edge k (corner k -> k + 1) of t has no triangle beyond.
    per_tri : ndarray of shape (m,), float64
        Output: each triangle's SSE (vertex points excluded).
    resid : ndarray of shape (H, W) or (0, 0), float64
        Output: signed residual at every owned valid point (skipped when empty).

    Returns
    -------
    total : float
        The sum of ``per_tri``, in triangle order (as :func:`surfopt.engine.sse_all` sums it).
    max_abs : float
        Largest abs residual over the owned valid points (0 if none).
    owned : int
        Valid points owned by the triangles.
    """
    total = 0.0
    max_abs = 0.0
    owned = 0
    for t in range(tris.shape[0]):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        x0, y0, x1, y1, x2, y2, i0, i1, i2 = tri_setup(
            vr, vc, a, b, c, hull[t, 0], hull[t, 1], hull[t, 2]
        )
        per_tri[t] = 0.0
        if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) <= 0:
            continue
        ssum, npts, worst, _, _ = tri_sum(
            z, valid, x0, y0, vz[a], x1, y1, vz[b], x2, y2, vz[c], i0, i1, i2, resid, True
        )
        per_tri[t] = ssum
        total += ssum
        owned += npts
        if worst > max_abs:
            max_abs = worst
    return total, max_abs, owned


@njit(cache=True)
def owner_counts(vr, vc, tris, hull, counts):
    """``counts[y, x] += 1`` at every grid point (valid or not) each triangle owns.

    For tests and checks: over a planar triangulation every non-vertex grid point of the
    region gets exactly 1. Arguments as :func:`rasterize`; ``counts`` (H, W) int64.
    """
    H, W = counts.shape
    for t in range(tris.shape[0]):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        x0, y0, x1, y1, x2, y2, i0, i1, i2 = tri_setup(
            vr, vc, a, b, c, hull[t, 0], hull[t, 1], hull[t, 2]
        )
        if (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) <= 0:
            continue
        ylo, yhi, w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, W)
        for y in range(ylo, yhi + 1):
            lo, hi, w = span_next(x0, y0, x1, y1, x2, y2, y, w)
            for x in range(lo, hi + 1):
                counts[y, x] += 1


#: Zero least-squares moments ``(g00, g01, g02, g11, g12, g22, b0, b1, b2)``.
NO_MOMENTS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True, _nrt=False, inline="always")
def add_moments(mom, w0, w1, w2, zp):
    """The least-squares moments of a triangle plus one point with barycentric weights
    (w0, w1, w2) and height zp: ``g_ij += w_i w_j`` (upper triangle) and ``b_i += w_i zp``, in
    the order ``(g00, g01, g02, g11, g12, g22, b0, b1, b2)``."""
    g00, g01, g02, g11, g12, g22, b0, b1, b2 = mom
    return (
        g00 + w0 * w0, g01 + w0 * w1, g02 + w0 * w2, g11 + w1 * w1, g12 + w1 * w2,
        g22 + w2 * w2, b0 + w0 * zp, b1 + w1 * zp, b2 + w2 * zp,
    )  # fmt: skip


@njit(cache=True)
def tri_blocks(z, valid, vr, vc, tris, hull, G, bvec):
    """Per-triangle blocks of the least-squares normal equations (the module's rule).

    For each owned valid point p with barycentric weights ``w`` (corners a, b, c) this adds
    ``w w^T`` to ``G[t]`` and ``z_p w`` to ``bvec[t]``; the global system is the scatter of the
    blocks plus one unit row per vertex on a valid cell (its own point).

    Parameters
    ----------
    z, valid, vr, vc, tris, hull
        As :func:`rasterize`.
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
        x0, y0, x1, y1, x2, y2, i0, i1, i2 = tri_setup(
            vr, vc, a, b, c, hull[t, 0], hull[t, 1], hull[t, 2]
        )
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area2 <= 0:
            continue
        # The weights of corners b and c are the planes through (0, 1, 0) and (0, 0, 1).
        g1x, g1y = plane(x0, y0, 0.0, x1, y1, 1.0, x2, y2, 0.0)
        g2x, g2y = plane(x0, y0, 0.0, x1, y1, 0.0, x2, y2, 1.0)
        mom = NO_MOMENTS
        ylo, yhi, w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, W)
        for y in range(ylo, yhi + 1):
            lo, hi, w = span_next(x0, y0, x1, y1, x2, y2, y, w)
            for x in range(lo, hi + 1):
                if not valid[y, x]:
                    continue
                w1 = g1x * (x - x0) + g1y * (y - y0)
                w2 = g2x * (x - x0) + g2y * (y - y0)
                mom = add_moments(mom, 1.0 - w1 - w2, w1, w2, z[y, x])
        g00, g01, g02, g11, g12, g22, b0, b1, b2 = mom
        G[t, 0, 0], G[t, 1, 1], G[t, 2, 2] = g00, g11, g22
        G[t, 0, 1] = G[t, 1, 0] = g01
        G[t, 0, 2] = G[t, 2, 0] = g02
        G[t, 1, 2] = G[t, 2, 1] = g12
        bvec[t, 0], bvec[t, 1], bvec[t, 2] = b0, b1, b2
