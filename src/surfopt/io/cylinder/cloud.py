"""Point clouds onto the (θ, ζ) grid: cells take the median radius of their points."""

from __future__ import annotations

import numpy as np

from ...exceptions import InputError
from .grid import MIN_FILL, POINTS_PER_CELL, cells, default_grid


def _coarse_fill(theta, zeta, start, span, zmax, dz, shape=(32, 32)):
    """Share of a coarse grid's cells that hold a point (the scan's footprint, roughly)."""
    r, c, inside = cells(theta, zeta, start, span, zmax, dz, shape)
    occ = np.zeros(shape, dtype=bool)
    occ[r[inside], c[inside]] = True
    return float(occ.mean())


def _bin_median(theta, zeta, rho, start, span, zmax, dz, shape):
    """(H, W) median radius of the points in each cell, NaN for empty cells."""
    H, W = shape
    r, c, inside = cells(theta, zeta, start, span, zmax, dz, shape)
    cell = (r * W + c)[inside]
    vals = rho[inside]
    order = np.lexsort((vals, cell))
    cell, vals = cell[order], vals[order]
    counts = np.bincount(cell, minlength=H * W)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out = np.full(H * W, np.nan)
    has = counts > 0
    lo = starts[has] + (counts[has] - 1) // 2
    hi = starts[has] + counts[has] // 2
    out[has] = 0.5 * (vals[lo] + vals[hi])
    return out.reshape(H, W)


def _check_dense(where, rho, n_points, shape, theta, zeta, start, span, zmax, dz):
    """Refuse grids so fine that most cells the scan covers stay empty."""
    H, W = shape
    filled = np.isfinite(rho)
    f = 4  # footprint at a 4x coarser resolution
    ch, cw = -(-H // f), -(-W // f)
    occupied = np.zeros((ch, cw), dtype=bool)
    rr, cc = np.nonzero(filled)
    occupied[rr // f, cc // f] = True
    foot = np.repeat(np.repeat(occupied, f, axis=0), f, axis=1)[:H, :W]
    share = np.count_nonzero(filled) / max(np.count_nonzero(foot), 1)
    if share < MIN_FILL:
        cells = (
            n_points / POINTS_PER_CELL / max(_coarse_fill(theta, zeta, start, span, zmax, dz), 0.05)
        )
        h, w = default_grid(cells, W / H)
        raise InputError(
            where,
            f"{n_points} points are too sparse for a {H}x{W} grid: only {100 * share:.0f}% of "
            f"the cells the scan covers got a point (at least {100 * MIN_FILL:.0f}% are "
            f"needed); use a coarser --grid, e.g. {h}x{w}",
        )
