"""Numba kernels, and nothing else.

Each kernel is small, takes plain arrays, allocates nothing it does not return, and has a slow,
obvious twin in ``tests/naive.py``. Public wrappers that validate and allocate live elsewhere
(``error.py`` for the evaluator).

Grid conventions: a grid point is (row, col) = (y, x) with integer coordinates; triangles are
index triples into vertex arrays ``vr``, ``vc`` (rows, cols) and ``vz`` (heights).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _ceil_div(a, b):
    return -((-a) // b)


@njit(cache=True)
def rasterize_sse(z, valid, vr, vc, vz, tris, resid, covered):
    """Eq. (1) per triangle: squared residuals of the grid points each triangle owns.

    Every grid point inside or on the boundary of a triangle is visited; the first triangle (in
    the order given) that reaches it owns it, so each point counts once. On a shared edge both
    triangles interpolate the same value, so ownership changes nothing but per-triangle sums.
    Rows are scanned with exact integer edge functions: for each row the column span is solved
    from the three edges, so no point outside the triangle is ever touched.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vr, vc : ndarray of shape (n,), int64
        Vertex rows and columns.
    vz : ndarray of shape (n,), float64
        Vertex heights.
    tris : ndarray of shape (m, 3), int64
    resid : ndarray of shape (H, W) or (0, 0), float64
        Output: signed residual ``z - interpolation`` at owned valid points (left untouched
        elsewhere). Pass a (0, 0) array to skip.
    covered : ndarray of shape (H, W), uint8
        In/out: set to 1 at every point a triangle owns; must start at 0.

    Returns
    -------
    tri_sse : ndarray of shape (m,), float64
    max_abs : float
        Largest absolute residual over owned valid points.
    """
    H, W = z.shape
    m = tris.shape[0]
    tri_sse = np.zeros(m, dtype=np.float64)
    want_resid = resid.shape[0] == H and resid.shape[1] == W
    max_abs = 0.0
    for t in range(m):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        x0, y0 = vc[a], vr[a]
        x1, y1 = vc[b], vr[b]
        x2, y2 = vc[c], vr[c]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area2 == 0:
            continue
        z0, z1, z2 = vz[a], vz[b], vz[c]
        if area2 < 0:  # make it counter-clockwise in (x, y)
            x1, y1, x2, y2 = x2, y2, x1, y1
            z1, z2 = z2, z1
            area2 = -area2
        inv = 1.0 / area2
        gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
        gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
        ylo = max(min(y0, min(y1, y2)), 0)
        yhi = min(max(y0, max(y1, y2)), H - 1)
        s = 0.0
        for y in range(ylo, yhi + 1):
            lo = 0
            hi = W - 1
            empty = False
            # Edge a->b holds E(x, y) = (xb - xa)(y - ya) - (yb - ya)(x - xa) >= 0 inside.
            for e in range(3):
                if e == 0:
                    xa, ya, xb, yb = x0, y0, x1, y1
                elif e == 1:
                    xa, ya, xb, yb = x1, y1, x2, y2
                else:
                    xa, ya, xb, yb = x2, y2, x0, y0
                k = (xb - xa) * (y - ya)
                dy = yb - ya
                if dy > 0:
                    bound = xa + k // dy
                    if bound < hi:
                        hi = bound
                elif dy < 0:
                    bound = xa + _ceil_div(k, dy)
                    if bound > lo:
                        lo = bound
                elif k < 0:
                    empty = True
            if empty or lo > hi:
                continue
            base = z0 + gy * (y - y0)
            for x in range(lo, hi + 1):
                if covered[y, x]:
                    continue
                covered[y, x] = 1
                if not valid[y, x]:
                    continue
                # At a vertex the interpolation is the vertex height itself; the plane formula
                # would add rounding noise to what must be exactly 0 for a selected point.
                if x == x0 and y == y0:
                    d = z[y, x] - z0
                elif x == x1 and y == y1:
                    d = z[y, x] - z1
                elif x == x2 and y == y2:
                    d = z[y, x] - z2
                else:
                    d = z[y, x] - (base + gx * (x - x0))
                s += d * d
                if want_resid:
                    resid[y, x] = d
                ad = abs(d)
                if ad > max_abs:
                    max_abs = ad
        tri_sse[t] = s
    return tri_sse, max_abs


@njit(cache=True)
def rasterize_mesh(z, valid, vx, vy, vz, tris, tol, height, count, closed):
    """Mesh heights over the grid for a triangle mesh with arbitrary (float) vertices.

    Each grid point is tested against every triangle whose rows it lies in. A point is *owned*
    by a triangle when the point nudged by an infinitesimal ``(eps, eps**2)`` lies inside it
    (the symbolic form of the top-left fill rule): in a mesh that tiles the plane without
    overlap every point of its interior is owned exactly once, shared edges and vertices
    included, so ``count > 1`` means overlapping (folded) triangles. Each edge function is
    computed from the edge's endpoints in a fixed order (lower vertex index first), so the two
    triangles sharing an edge see bit-identical values of opposite sign and never both claim,
    or both miss, a point on it. Points on the mesh border (owned by no triangle, since the
    nudge leaves the mesh) are still *closed*-covered: within ``tol`` grid units of a triangle.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
        Grid heights (NaN where invalid).
    valid : ndarray of shape (H, W), bool
    vx, vy, vz : ndarray of shape (k,), float64
        Vertex columns, rows (grid units) and heights.
    tris : ndarray of shape (m, 3), int64
        Vertex indices; either orientation.
    tol : float
        Distance (grid units) within which a point still counts as on a triangle's border.
    height : ndarray of shape (H, W), float64
        Output (initialise to NaN): the mesh height at every covered point. Where several
        triangles own a valid point, the one farthest from ``z`` wins (pessimistic); a point
        owned by none but on a border gets the first bordering triangle's height.
    count : ndarray of shape (H, W), int32
        In/out (start at 0): how many triangles own each point.
    closed : ndarray of shape (H, W), uint8
        In/out (start at 0): 1 where a triangle, border included, covers the point.

    Returns
    -------
    n_degenerate : int
        Triangles of zero (x, y) area, which cover nothing.
    """
    H, W = z.shape
    m = tris.shape[0]
    n_degenerate = 0
    ia = np.empty(3, dtype=np.int64)
    ex = np.empty(3, dtype=np.float64)  # canonical start vertex of each edge
    ey = np.empty(3, dtype=np.float64)
    edx = np.empty(3, dtype=np.float64)  # canonical direction
    edy = np.empty(3, dtype=np.float64)
    sgn = np.empty(3, dtype=np.float64)  # +1 when the oriented edge runs the canonical way
    tie = np.empty(3, dtype=np.bool_)  # a nudged point on this edge falls inside
    elen = np.empty(3, dtype=np.float64)
    for t in range(m):
        i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
        x0, y0, x1, y1, x2, y2 = vx[i0], vy[i0], vx[i1], vy[i1], vx[i2], vy[i2]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if not (area2 != 0.0) or i0 == i1 or i1 == i2 or i0 == i2:
            n_degenerate += 1
            continue
        z0, z1, z2 = vz[i0], vz[i1], vz[i2]
        if area2 < 0:  # orient counter-clockwise in (x, y), as rasterize_sse does
            i1, i2 = i2, i1
            x1, y1, x2, y2 = x2, y2, x1, y1
            z1, z2 = z2, z1
            area2 = -area2
        inv = 1.0 / area2
        gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
        gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
        ia[0], ia[1], ia[2] = i0, i1, i2
        for e in range(3):
            a = ia[e]
            b = ia[(e + 1) % 3]
            if a < b:
                p, q, s = a, b, 1.0
            else:
                p, q, s = b, a, -1.0
            ex[e], ey[e] = vx[p], vy[p]
            edx[e], edy[e] = vx[q] - vx[p], vy[q] - vy[p]
            sgn[e] = s
            # d/dx of the oriented edge function is -s*edy, d/dy is s*edx.
            ddx = -s * edy[e]
            tie[e] = ddx > 0 or (ddx == 0 and s * edx[e] > 0)
            elen[e] = np.sqrt(edx[e] * edx[e] + edy[e] * edy[e])
        ymin = min(y0, min(y1, y2))
        ymax = max(y0, max(y1, y2))
        ylo = max(int(np.floor(ymin)), 0)
        yhi = min(int(np.ceil(ymax)), H - 1)
        for y in range(ylo, yhi + 1):
            fy = float(y)
            # Column span from the oriented edges, widened by one so rounding never loses a
            # point; the exact test below decides.
            lo_f = -1e300
            hi_f = 1e300
            for e in range(3):
                a = ia[e]
                b = ia[(e + 1) % 3]
                dy = vy[b] - vy[a]
                if dy != 0.0:
                    xcut = vx[a] + (vx[b] - vx[a]) * (fy - vy[a]) / dy
                    if dy > 0:
                        hi_f = min(hi_f, xcut)
                    else:
                        lo_f = max(lo_f, xcut)
            lo = max(int(np.floor(max(lo_f, -1.0))) - 1, 0)
            hi = min(int(np.ceil(min(hi_f, float(W)))) + 1, W - 1)
            for x in range(lo, hi + 1):
                fx = float(x)
                own = True
                clo = True
                for e in range(3):
                    E = sgn[e] * (edx[e] * (fy - ey[e]) - edy[e] * (fx - ex[e]))
                    if E > 0:
                        continue
                    if E == 0:
                        if not tie[e]:
                            own = False
                        continue
                    own = False
                    if E < -tol * elen[e]:
                        clo = False
                        break
                if not clo:
                    continue
                if fx == x0 and fy == y0:
                    h = z0
                elif fx == x1 and fy == y1:
                    h = z1
                elif fx == x2 and fy == y2:
                    h = z2
                else:
                    h = (z0 + gy * (fy - y0)) + gx * (fx - x0)
                if own:
                    c = count[y, x]
                    count[y, x] = c + 1
                    # The first owner outranks a border-only cover; later owners (overlap)
                    # replace it only when they err more.
                    if c == 0 or (valid[y, x] and abs(z[y, x] - h) > abs(z[y, x] - height[y, x])):
                        height[y, x] = h
                    closed[y, x] = 1
                elif closed[y, x] == 0:
                    height[y, x] = h
                    closed[y, x] = 1
    return n_degenerate
