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
