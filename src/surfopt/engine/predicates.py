"""Exact geometric predicates on grid points (int64 arithmetic, no round-off).

Cocircular ties are broken, in a *canonical* state, by a fixed pseudo-random perturbation of
each grid cell's lifting (a regular triangulation with infinitesimal weights), so the
triangulation is a function of the vertex set alone.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .state import TIE


@njit(cache=True, _nrt=False)
def _orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of (a, b, c); > 0 when counter-clockwise in (x, y). Exact on ints."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True, _nrt=False)
def _incircle(ax, ay, bx, by, cx, cy, dx, dy):
    """> 0 when d is strictly inside the circle through the counter-clockwise a, b, c.

    Exact in int64 for coordinates below about 30,000 (degree-4 terms).
    """
    adx = ax - dx
    ady = ay - dy
    bdx = bx - dx
    bdy = by - dy
    cdx = cx - dx
    cdy = cy - dy
    ad = adx * adx + ady * ady
    bd = bdx * bdx + bdy * bdy
    cd = cdx * cdx + cdy * cdy
    return (
        ad * (bdx * cdy - cdx * bdy) + bd * (cdx * ady - adx * cdy) + cd * (adx * bdy - bdx * ady)
    )


@njit(cache=True, _nrt=False)
def _cell_weight(r, c):
    """A fixed pseudo-random 20-bit integer per grid cell (the tie-breaking perturbation)."""
    h = np.uint64(r) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(c) * np.uint64(0xC2B2AE3D27D4EB4F)
    h ^= h >> np.uint64(29)
    h *= np.uint64(0xBF58476D1CE4E5B9)
    h ^= h >> np.uint64(32)
    return np.int64(h & np.uint64(0xFFFFF))


@njit(cache=True, _nrt=False, inline="always")
def _incircle_v(s, a, b, c, d):
    """In-circle test of vertex d against counter-clockwise a, b, c (> 0: strictly inside).

    In a canonical TIN an exact zero (cocircular) is resolved by lifting each point to
    ``x^2 + y^2 + eps * w(point)`` with :func:`_cell_weight`: the sign of the ``eps`` term.
    """
    vr, vc = s.vr, s.vc
    ax, ay, bx, by, cx, cy, dx, dy = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c], vc[d], vr[d]
    det = _incircle(ax, ay, bx, by, cx, cy, dx, dy)
    if det != 0 or s.cnt[TIE] == 0:
        return det
    wd = _cell_weight(dy, dx)
    adx = ax - dx
    ady = ay - dy
    bdx = bx - dx
    bdy = by - dy
    cdx = cx - dx
    cdy = cy - dy
    return (
        (_cell_weight(ay, ax) - wd) * (bdx * cdy - cdx * bdy)
        + (_cell_weight(by, bx) - wd) * (cdx * ady - adx * cdy)
        + (_cell_weight(cy, cx) - wd) * (adx * bdy - bdx * ady)
    )
