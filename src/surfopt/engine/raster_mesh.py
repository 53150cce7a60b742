"""Rasterising a mesh whose vertices may lie anywhere (decimators, other tools' meshes).

The any-mesh scorer (:mod:`surfopt.evaluation.meshscore`) needs vertices off the grid, so
this kernel tests each candidate point against float edge functions instead of solving exact
integer spans; its ownership is the rule of :mod:`surfopt.engine.raster` in symbolic form (the
``(eps, eps**2)`` nudge, :func:`surfopt.engine.raster.owns_edge`, over the rows' candidate
windows of :func:`surfopt.engine.raster.row_window`, as the model search's kernels), plus a
*closed* cover within a tolerance for border points (an arbitrary mesh may leave gaps or fold),
and the plane is :func:`surfopt.engine.raster.plane`. The edge functions stay precomputed per
triangle here (a tolerance test needs their length too).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .raster import owns_edge, plane, row_window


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
        if area2 < 0:  # orient counter-clockwise in (x, y)
            i1, i2 = i2, i1
            x1, y1, x2, y2 = x2, y2, x1, y1
            z1, z2 = z2, z1
            area2 = -area2
        gx, gy = plane(x0, y0, z0, x1, y1, z1, x2, y2, z2)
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
            tie[e] = owns_edge(False, s * edx[e], s * edy[e])
            elen[e] = np.sqrt(edx[e] * edx[e] + edy[e] * edy[e])
        ymin = min(y0, min(y1, y2))
        ymax = max(y0, max(y1, y2))
        ylo = max(int(np.floor(ymin)), 0)
        yhi = min(int(np.ceil(ymax)), H - 1)
        for y in range(ylo, yhi + 1):
            fy = float(y)
            lo, hi = row_window(x0, y0, x1, y1, x2, y2, fy, W)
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
