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


@njit(cache=True, _nrt=False, inline="always")
def _lift_det(adx, ady, bdx, bdy, cdx, cdy, la, lb, lc):
    """The in-circle determinant of a, b, c against d (coordinates relative to d) for the
    liftings la, lb, lc (relative to d's)."""
    return (
        la * (bdx * cdy - cdx * bdy) + lb * (cdx * ady - adx * cdy) + lc * (adx * bdy - bdx * ady)
    )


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
    return _lift_det(
        adx, ady, bdx, bdy, cdx, cdy, adx * adx + ady * ady, bdx * bdx + bdy * bdy,
        cdx * cdx + cdy * cdy,
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def _cell_weight(r, c):
    """A fixed pseudo-random 20-bit integer per grid cell (the tie-breaking perturbation)."""
    h = np.uint64(r) * np.uint64(0x9E3779B97F4A7C15) + np.uint64(c) * np.uint64(0xC2B2AE3D27D4EB4F)
    h ^= h >> np.uint64(29)
    h *= np.uint64(0xBF58476D1CE4E5B9)
    h ^= h >> np.uint64(32)
    return np.int64(h & np.uint64(0xFFFFF))


@njit(cache=True, _nrt=False, inline="always")
def incircle_ids(vr, vc, tie, a, b, c, d):
    """In-circle test of vertex d against counter-clockwise a, b, c (> 0: strictly inside).

    With ``tie`` (a canonical mesh) an exact zero (cocircular) is resolved by lifting each
    point to ``x^2 + y^2 + eps * w(point)`` with :func:`_cell_weight`: the sign of the ``eps``
    term.
    """
    ax, ay, bx, by, cx, cy, dx, dy = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c], vc[d], vr[d]
    det = _incircle(ax, ay, bx, by, cx, cy, dx, dy)
    if det != 0 or tie == 0:
        return det
    wd = _cell_weight(dy, dx)
    return _lift_det(
        ax - dx, ay - dy, bx - dx, by - dy, cx - dx, cy - dy,
        _cell_weight(ay, ax) - wd, _cell_weight(by, bx) - wd, _cell_weight(cy, cx) - wd,
    )  # fmt: skip


@njit(cache=True, _nrt=False, inline="always")
def _incircle_v(s, a, b, c, d):
    """:func:`incircle_ids` on a state's vertices, with its tie rule."""
    return incircle_ids(s.vr, s.vc, s.cnt[TIE], a, b, c, d)


@njit(cache=True, _nrt=False)
def ear_ok(vr, vc, tie, P, k, j, strict):
    """Whether polygon vertices P[j], P[j+1], P[j+2] (cyclic, k of them, counter-clockwise)
    form a clippable ear: the one ear rule of every vertex removal.

    The ear must turn left; with ``strict`` no other polygon vertex may lie strictly inside its
    circumcircle (the Delaunay criterion, ties by ``tie`` as :func:`incircle_ids`), otherwise
    none may lie in the closed triangle (a fallback that exact arithmetic never needs).
    """
    a = P[j]
    b = P[(j + 1) % k]
    c = P[(j + 2) % k]
    ax, ay, bx, by, cx, cy = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c]
    if _orient(ax, ay, bx, by, cx, cy) <= 0:
        return False
    for i in range(k - 3):
        q = P[(j + 3 + i) % k]
        qx, qy = vc[q], vr[q]
        if strict:
            if incircle_ids(vr, vc, tie, a, b, c, q) > 0:
                return False
        elif (
            _orient(ax, ay, bx, by, qx, qy) >= 0
            and _orient(bx, by, cx, cy, qx, qy) >= 0
            and _orient(cx, cy, ax, ay, qx, qy) >= 0
        ):
            return False
    return True


@njit(cache=True, _nrt=False)
def pick_ear(vr, vc, tie, P, k):
    """The ear every vertex removal clips next from polygon ``P[:k]``: the first that passes
    :func:`ear_ok` strictly, else the first that passes its fallback; -1 when none does."""
    for strict in (True, False):
        for i in range(k):
            if ear_ok(vr, vc, tie, P, k, i, strict):
                return i
    return -1
