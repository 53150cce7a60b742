"""Eq. (1) over a cylinder: every valid grid point once, whichever side of the seam it is on.

The kernel, :func:`periodic_rasterize`, is compiled (``surfopt/engine/_periodic_raster.pyx``);
the least-squares blocks run the planar :func:`surfopt.engine._raster.tri_blocks` on the grid
tiled three times.
"""

from __future__ import annotations

import numpy as np

from .._periodic_raster import periodic_rasterize
from .._raster import tri_blocks

__all__ = ["periodic_rasterize", "periodic_tri_blocks", "tiled", "unwrapped_ccw"]


def tiled(z: np.ndarray, valid: np.ndarray):
    """The (H, W) grid repeated three times side by side, (H, 3W): column x of the tiling is
    column ``x mod W``. A periodic triangle in its minimal unwrap shifted by +W (the columns
    :func:`periodic_rasterize` walks) lies inside it, so the planar kernels of the
    rasteriser (``_span.pxd``) walk it unchanged, with the same ownership."""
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

    :func:`surfopt.engine._raster.tri_blocks` run on the :func:`tiled` grid, each triangle given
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
    H, W = z.shape
    t, h, rows, cols = unwrapped_ccw(vr, vc, tris, hull, W)
    m = len(t)
    z3, valid3 = tiled(z, valid)
    G = np.empty((m, 3, 3))
    b = np.empty((m, 3))
    corners = np.arange(3 * m, dtype=np.int64).reshape(m, 3)
    tri_blocks(z3, valid3, rows.reshape(-1).copy(), cols.reshape(-1).copy(), corners, h, G, b)
    return t, G, b
