"""numba kernels that decide which triangles of a grid mesh to export (see :mod:`surfopt.mesh`).

Their slow, obvious twins live in ``tests/test_range.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit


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
        xa, ya, xb, yb, xc, yc = cols[a], rows[a], cols[b], rows[b], cols[c], rows[c]
        area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
        sgn = 1 if area >= 0 else -1
        r0 = max(min(ya, yb, yc), 0)
        r1 = min(max(ya, yb, yc), H - 1)
        c0 = max(min(xa, xb, xc), 0)
        c1 = min(max(xa, xb, xc), W - 1)
        n_in = 0
        n_mask = 0
        for y in range(r0, r1 + 1):
            for x in range(c0, c1 + 1):
                e0 = sgn * ((xb - xa) * (y - ya) - (x - xa) * (yb - ya))
                e1 = sgn * ((xc - xb) * (y - yb) - (x - xb) * (yc - yb))
                e2 = sgn * ((xa - xc) * (y - yc) - (x - xc) * (ya - yc))
                if e0 >= 0 and e1 >= 0 and e2 >= 0:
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
