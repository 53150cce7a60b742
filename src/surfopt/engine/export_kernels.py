"""numba kernels that decide which triangles of a grid mesh to export (see :mod:`surfopt.mesh`).

Their slow, obvious twins live in ``tests/test_range.py``. Triangles are walked by the one
rasteriser (:mod:`surfopt.engine.raster`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .raster import span_next, span_start


@njit(cache=True)
def _segment_counts(mask, x0, y0, x1, y1, x2, y2):
    """Grid points (in the grid, and in ``mask``) on the segment spanned by three collinear
    points."""
    H, W = mask.shape
    ax, ay, bx, by = x0, y0, x0, y0
    for k in range(1, 3):
        x, y = (x1, y1) if k == 1 else (x2, y2)
        if x < ax or (x == ax and y < ay):
            ax, ay = x, y
        if x > bx or (x == bx and y > by):
            bx, by = x, y
    dx = bx - ax
    dy = by - ay
    g = np.gcd(abs(dx), abs(dy))
    steps = g if g > 0 else 0
    sx = dx // g if g > 0 else 0
    sy = dy // g if g > 0 else 0
    n_in = 0
    n_mask = 0
    for i in range(steps + 1):
        x = ax + i * sx
        y = ay + i * sy
        if 0 <= y < H and 0 <= x < W:
            n_in += 1
            if mask[y, x]:
                n_mask += 1
    return n_in, n_mask


@njit(cache=True)
def triangle_counts(mask, rows, cols, tris):
    """For each triangle: how many grid points it covers, and how many of them are in ``mask``.

    Parameters
    ----------
    mask : ndarray of shape (H, W), bool
    rows, cols : ndarray of shape (n,), int64
        Vertex grid coordinates.
    tris : ndarray of shape (m, 3), int64
        Either winding; points on edges and vertices count as covered (exact integer tests).

    Returns
    -------
    ndarray of shape (m, 2), int64
        ``[covered, covered and in mask]``.
    """
    H, W = mask.shape
    m = tris.shape[0]
    out = np.zeros((m, 2), dtype=np.int64)
    for t in range(m):
        a, b, c = tris[t, 0], tris[t, 1], tris[t, 2]
        area = (cols[b] - cols[a]) * (rows[c] - rows[a]) - (cols[c] - cols[a]) * (rows[b] - rows[a])
        if area < 0:
            b, c = c, b
        x0, y0, x1, y1, x2, y2 = cols[a], rows[a], cols[b], rows[b], cols[c], rows[c]
        if area == 0:  # degenerate: the closed triangle is the segment between its extremes
            n_in, n_mask = _segment_counts(mask, x0, y0, x1, y1, x2, y2)
            out[t, 0] = n_in
            out[t, 1] = n_mask
            continue
        n_in = 0
        n_mask = 0
        # The closed triangle: what the rasteriser gives a triangle that owns all its edges,
        # plus its corners.
        ylo, yhi, w = span_start(x0, y0, x1, y1, x2, y2, True, True, True, H, W)
        for y in range(ylo, yhi + 1):
            lo, hi, w = span_next(x0, y0, x1, y1, x2, y2, y, w)
            for x in range(max(lo, 0), min(hi, W - 1) + 1):  # corners may be off the grid
                n_in += 1
                if mask[y, x]:
                    n_mask += 1
        for k in range(3):
            y, x = (y0, x0) if k == 0 else ((y1, x1) if k == 1 else (y2, x2))
            if 0 <= y < H and 0 <= x < W:
                n_in += 1
                if mask[y, x]:
                    n_mask += 1
        out[t, 0] = n_in
        out[t, 1] = n_mask
    return out


@njit(cache=True)
def edges_jump(z, valid, r0, c0, r1, c1, tau):
    """For each segment: do its ends lie on two surfaces separated by a depth jump?

    The segment is walked one grid step at a time along its major axis (points rounded half
    up). Between consecutive valid samples i and j, a distance ``dist`` pixels apart, the
    surface jumps when ``|z_i - z_j| > tau * min(z_i, z_j) * dist``: a relative jump per pixel,
    MVE's depth-discontinuity test. Invalid samples are skipped. The segment crosses a
    discontinuity when it meets such a jump and its ends differ by more than one pixel's worth,
    ``|z_a - z_b| > tau * min(z_a, z_b)``: an edge of the background that passes behind a thin
    foreground object (a spoke, a cable) has both ends on the background and is kept.

    Parameters
    ----------
    z : ndarray of shape (H, W), float64
    valid : ndarray of shape (H, W), bool
    r0, c0, r1, c1 : ndarray of shape (e,), int64
        Segment ends.
    tau : float
        Relative depth change per pixel allowed.

    Returns
    -------
    ndarray of shape (e,), bool
    """
    e = r0.shape[0]
    out = np.zeros(e, dtype=np.bool_)
    for k in range(e):
        dr = r1[k] - r0[k]
        dc = c1[k] - c0[k]
        steps = max(abs(dr), abs(dc))
        if steps == 0:
            continue
        za = z[r0[k], c0[k]]
        zb = z[r1[k], c1[k]]
        if not abs(za - zb) > tau * min(abs(za), abs(zb)):
            continue
        step_len = np.sqrt(dr * dr + dc * dc) / steps
        last = -1
        last_z = 0.0
        for s in range(steps + 1):
            y = int(np.floor(r0[k] + dr * s / steps + 0.5))
            x = int(np.floor(c0[k] + dc * s / steps + 0.5))
            if not valid[y, x]:
                continue
            zz = z[y, x]
            if last >= 0:
                lo = min(zz, last_z)
                if abs(zz - last_z) > tau * abs(lo) * (s - last) * step_len:
                    out[k] = True
                    break
            last = s
            last_z = zz
    return out
