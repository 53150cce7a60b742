"""Eq. (1) over a cylinder: every valid grid point once, whichever side of the seam it is on."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def periodic_rasterize(z, valid, vr, vc, vz, tris, resid, covered):
    """Per-triangle squared errors of a periodic mesh (columns modulo W).

    Each triangle is walked in its minimal unwrap (vertex columns shifted by multiples of W to
    within W/2 of its first vertex's); grid point (row, x) stands for column ``x mod W``. The
    first triangle that reaches a point, edges and corners included, owns it, so each point
    counts once; on a shared edge both triangles interpolate the same value.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vr, vc : ndarray of shape (n,), int64
        Vertex rows and real columns in [0, W).
    vz : ndarray of shape (n,), float64
    tris : ndarray of shape (m, 3), int64
    resid : ndarray of shape (H, W) or (0, 0), float64
        Output: signed ``z - interpolation`` at owned valid points ((0, 0): skipped).
    covered : ndarray of shape (H, W), uint8
        In/out: 1 at owned points; must start at 0.

    Returns
    -------
    tri_sse : ndarray of shape (m,), float64
    max_abs : float
    """
    H, W = z.shape
    m = tris.shape[0]
    half = W // 2
    out = np.zeros(m, dtype=np.float64)
    want = resid.shape[0] == H and resid.shape[1] == W
    max_abs = 0.0
    for t in range(m):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        x0 = vc[a]
        x1 = x0 + (vc[b] - x0 + half) % W - half
        x2 = x0 + (vc[c] - x0 + half) % W - half
        y0, y1, y2 = vr[a], vr[b], vr[c]
        z0, z1, z2 = vz[a], vz[b], vz[c]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area2 == 0:
            continue
        if area2 < 0:
            x1, y1, z1, x2, y2, z2 = x2, y2, z2, x1, y1, z1
            area2 = -area2
        inv = 1.0 / area2
        gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
        gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
        xlo, xhi = min(x0, x1, x2), max(x0, x1, x2)
        ylo, yhi = max(min(y0, y1, y2), 0), min(max(y0, y1, y2), H - 1)
        s = 0.0
        for y in range(ylo, yhi + 1):
            for x in range(xlo, xhi + 1):
                if (x1 - x0) * (y - y0) - (y1 - y0) * (x - x0) < 0:
                    continue
                if (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1) < 0:
                    continue
                if (x0 - x2) * (y - y2) - (y0 - y2) * (x - x2) < 0:
                    continue
                col = x % W
                if covered[y, col]:
                    continue
                covered[y, col] = 1
                if not valid[y, col]:
                    continue
                e = z[y, col] - (z0 + gx * (x - x0) + gy * (y - y0))
                s += e * e
                if abs(e) > max_abs:
                    max_abs = abs(e)
                if want:
                    resid[y, col] = e
        out[t] = s
    return out, max_abs
