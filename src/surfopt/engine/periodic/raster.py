"""Eq. (1) over a cylinder: every valid grid point once, whichever side of the seam it is on."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..raster import owns_edge, plane, span_next, span_start


@njit(cache=True)
def periodic_rasterize(z, valid, vr, vc, vz, tris, hull, resid, covered):
    """Per-triangle squared errors of a periodic mesh (columns modulo W).

    Each triangle is walked in its minimal unwrap (vertex columns shifted by multiples of W to
    within W/2 of its first vertex's); grid point (row, x) stands for column ``x mod W``. The
    points are owned by the rule of :mod:`surfopt.engine.raster` (the same integer row spans:
    the rule is invariant under a shift by W, so the two triangles of a seam edge split its
    points as any other pair): a vertex's own point belongs to the vertex (its error
    ``z - vz`` is added once, into ``vertex_sse``), every other point of a tiling to one
    triangle. ``covered`` also guards against triangles that overlap (given by a caller): a
    point already taken is not counted again.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vr, vc : ndarray of shape (n,), int64
        Vertex rows and real columns in [0, W).
    vz : ndarray of shape (n,), float64
    tris : ndarray of shape (m, 3), int64
    hull : ndarray of shape (m, 3), bool
        ``hull[t, k]``: edge k (corner k -> k + 1) of t has no triangle beyond.
    resid : ndarray of shape (H, W) or (0, 0), float64
        Output: signed ``z - interpolation`` at owned valid points ((0, 0): skipped).
    covered : ndarray of shape (H, W), uint8
        In/out: 1 at owned points and vertex points; must start at 0.

    Returns
    -------
    tri_sse : ndarray of shape (m,), float64
    vertex_sse : float
        Squared errors at the vertices' own valid points.
    max_abs : float
    """
    H, W = z.shape
    m = tris.shape[0]
    half = W // 2
    out = np.zeros(m, dtype=np.float64)
    want = resid.shape[0] == H and resid.shape[1] == W
    max_abs = 0.0
    vertex_sse = 0.0
    for v in range(vr.shape[0]):
        r, c = vr[v], vc[v]
        if covered[r, c]:
            continue
        covered[r, c] = 1
        if valid[r, c]:
            e = z[r, c] - vz[v]
            vertex_sse += e * e
            if abs(e) > max_abs:
                max_abs = abs(e)
            if want:
                resid[r, c] = e
    for t in range(m):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        # Shifted by +W so every unwrapped column is >= 0 for the span walk (bounded by 3W).
        x0 = vc[a] + W
        x1 = x0 + (vc[b] - vc[a] + half) % W - half
        x2 = x0 + (vc[c] - vc[a] + half) % W - half
        y0, y1, y2 = vr[a], vr[b], vr[c]
        z0, z1, z2 = vz[a], vz[b], vz[c]
        h0, h1, h2 = hull[t, 0], hull[t, 1], hull[t, 2]
        area2 = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area2 == 0:
            continue
        if area2 < 0:  # counter-clockwise: a, c, b (edges a->c, c->b, b->a)
            x1, y1, z1, x2, y2, z2 = x2, y2, z2, x1, y1, z1
            h0, h2 = h2, h0
        i0 = owns_edge(h0, x1 - x0, y1 - y0)
        i1 = owns_edge(h1, x2 - x1, y2 - y1)
        i2 = owns_edge(h2, x0 - x2, y0 - y2)
        gx, gy = plane(x0, y0, z0, x1, y1, z1, x2, y2, z2)
        s = 0.0
        ylo, yhi, w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, 3 * W)
        for y in range(ylo, yhi + 1):
            lo, hi, w = span_next(x0, y0, x1, y1, x2, y2, y, w)
            for x in range(lo, hi + 1):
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
    return out, vertex_sse, max_abs


def tiled(z: np.ndarray, valid: np.ndarray):
    """The (H, W) grid repeated three times side by side, (H, 3W): column x of the tiling is
    column ``x mod W``. A periodic triangle in its minimal unwrap shifted by +W (the columns
    :func:`periodic_rasterize` walks) lies inside it, so the planar kernels of
    :mod:`surfopt.engine.raster` walk it unchanged, with the same ownership."""
    return np.ascontiguousarray(np.tile(z, (1, 3))), np.ascontiguousarray(np.tile(valid, (1, 3)))


def unwrapped_ccw(vr, vc, tris, hull, W: int):
    """Each periodic triangle's corners in its minimal unwrap shifted by +W, counter-clockwise.

    Parameters
    ----------
    vr, vc : ndarray of shape (n,), int64
        Vertex rows and real columns in [0, W).
    tris : ndarray of shape (m, 3), int
    hull : ndarray of shape (m, 3), bool
        ``hull[t, k]``: edge k (corner k -> k + 1) of t has no triangle beyond.
    W : int

    Returns
    -------
    tris : ndarray of shape (m, 3), int64
        A copy, clockwise triangles turned (a, b, c -> a, c, b), as :func:`periodic_rasterize`
        turns them.
    hull : ndarray of shape (m, 3), bool
        The hull flags in step.
    rows, cols : ndarray of shape (m, 3), int64
        Corner rows and unwrapped columns (in [W/2, 5W/2)).
    """
    t = np.asarray(tris, dtype=np.int64).reshape(-1, 3).copy()
    h = np.asarray(hull, dtype=bool).reshape(-1, 3).copy()
    half = W // 2
    x0 = vc[t[:, 0]] + W
    x1 = x0 + np.mod(vc[t[:, 1]] - vc[t[:, 0]] + half, W) - half
    x2 = x0 + np.mod(vc[t[:, 2]] - vc[t[:, 0]] + half, W) - half
    y0, y1, y2 = vr[t[:, 0]], vr[t[:, 1]], vr[t[:, 2]]
    cw = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0) < 0
    t[cw] = t[cw][:, [0, 2, 1]]
    h[cw] = h[cw][:, [2, 1, 0]]  # edges a->c, c->b, b->a: the old 2, 1, 0 reversed
    cols = np.c_[x0, np.where(cw, x2, x1), np.where(cw, x1, x2)]
    return t, h, vr[t], cols


def periodic_tri_blocks(z, valid, vr, vc, tris, hull):
    """Per-triangle blocks of the least-squares normal equations on a cylinder.

    :func:`surfopt.engine.raster.tri_blocks` run on the :func:`tiled` grid, each triangle given
    its own copies of its corners in the unwrap :func:`periodic_rasterize` walks, so every grid
    point of the cylinder is counted once, by the triangle that owns it there.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    vr, vc, tris, hull
        As :func:`unwrapped_ccw`.

    Returns
    -------
    tris : ndarray of shape (m, 3), int64
        The triangles counter-clockwise in their unwrap (the blocks' corner order).
    G : ndarray of shape (m, 3, 3), float64
    bvec : ndarray of shape (m, 3), float64
    """
    from ..raster import tri_blocks

    H, W = z.shape
    t, h, rows, cols = unwrapped_ccw(vr, vc, tris, hull, W)
    m = len(t)
    z3, valid3 = tiled(z, valid)
    G = np.empty((m, 3, 3))
    b = np.empty((m, 3))
    corners = np.arange(3 * m, dtype=np.int64).reshape(m, 3)
    tri_blocks(z3, valid3, rows.reshape(-1).copy(), cols.reshape(-1).copy(), corners, h, G, b)
    return t, G, b
