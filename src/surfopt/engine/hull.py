"""The convex hull of grid points (the one hull computation of surfopt)."""

from __future__ import annotations

import numpy as np

from ._tin import hull_chain


def convex_hull(rows, cols) -> np.ndarray:
    """Strict corners of the convex hull of grid points, counter-clockwise in (col, row).

    Parameters
    ----------
    rows, cols : array_like of shape (n,), int

    Returns
    -------
    ndarray of shape (h,), int64
        Indices of the corners, starting at the one of least (col, row); fewer than 3 when the
        points lie on one line (then the two extreme points, or the one point).
    """
    r = np.ascontiguousarray(rows, dtype=np.int64)
    c = np.ascontiguousarray(cols, dtype=np.int64)
    n = len(r)
    if n < 3:
        return np.lexsort((r, c))[: max(n, 0)].astype(np.int64)
    rr = r - r.min()
    order = np.argsort(c * (int(rr.max()) + 1) + rr).astype(np.int64)  # by (col, row)
    out = np.empty(2 * n + 1, np.int64)
    h = hull_chain(c, r, order, out)
    if h < 3:  # on one line: the extreme points
        return np.array([order[0], order[-1]], np.int64) if n > 1 else order[:1]
    return out[:h].copy()


def hull_points(valid: np.ndarray) -> np.ndarray:
    """Vertices of the convex hull of the valid grid points.

    Selecting them makes the triangulation cover every valid grid point. For a fully valid grid
    they are the four corners.

    Parameters
    ----------
    valid : ndarray of shape (H, W), bool

    Returns
    -------
    ndarray of shape (k, 2), int64
        (row, col) points in row-major order.
    """
    H, W = valid.shape
    corners = np.array([[0, 0], [0, W - 1], [H - 1, 0], [H - 1, W - 1]], dtype=np.int64)
    if valid[corners[:, 0], corners[:, 1]].all():
        return corners
    # Only the first and last valid cell of each row can be hull vertices.
    rows = np.flatnonzero(valid.any(axis=1))
    first = valid[rows].argmax(axis=1)
    last = W - 1 - valid[rows, ::-1].argmax(axis=1)
    cand = np.unique(np.concatenate([np.c_[rows, first], np.c_[rows, last]]), axis=0)
    if len(cand) < 3:
        return cand.astype(np.int64)
    # On one line, convex_hull gives the two extreme points, which are enough.
    pts = cand[np.sort(convex_hull(cand[:, 0], cand[:, 1]))]
    return pts[np.lexsort((pts[:, 1], pts[:, 0]))].astype(np.int64)
