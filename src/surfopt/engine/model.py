"""Numba kernels of the model search: a mesh with real-valued vertex positions and heights,
edited by local moves (vertex relocation, edge flips, per-vertex height updates).

Ownership rule (each valid grid point counted once, whatever the vertex positions):

- a grid point at a *boundary vertex* (a vertex on the hull's edge chain; those never move and
  always sit on grid points) is owned by no triangle: its error ``z - h_v`` is a vertex term;
- a point on a hull edge (strictly between its end points) is owned by the edge's triangle;
- any other point is owned by the triangle that contains the point nudged by
  ``(eps, eps**2)`` in (x, y) = (col, row): the rule of :mod:`surfopt.engine.raster` in its
  float form (:func:`surfopt.engine.raster.inside_edge` over the rows' candidate windows,
  :func:`surfopt.engine.raster.row_window`), so the two triangles of an interior edge test
  bit-identical numbers and exactly one of them claims a point on it, even with fractional end
  points. Interpolation is continuous
across edges, so on grid-point vertices this is the Eq. (1) of
:func:`surfopt.evaluation.eq1.evaluate`, only split differently between triangles.

State arrays: ``x, y, h`` (n,) float64 positions (col, row) and heights; ``tv`` (m, 3) int64
counter-clockwise triangles; ``tn`` (m, 3) the triangle across the edge opposite each corner
(-1 on the hull); ``vt`` (n,) one triangle of each vertex; ``t_sse`` (m,) each triangle's SSE;
``bmap`` (H, W) uint8, 1 at boundary-vertex grid points.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .ddt import flip_edge, pop_edge, push_outer, quad
from .raster import NO_MOMENTS, add_moments, inside_edge, row_window


@njit(cache=True, inline="always")
def _inside(x, y, a, b, px, py, hull):
    return inside_edge(x[a], y[a], x[b], y[b], a, b, px, py, hull)


@njit(cache=True, inline="always")
def _owns(x, y, a, b, c, px, py, hull_a, hull_b, hull_c):
    """Whether counter-clockwise triangle (a, b, c) owns p (``hull_a``: edge b->c on the hull,
    and so on)."""
    if not _inside(x, y, b, c, px, py, hull_a):
        return False
    if not _inside(x, y, c, a, px, py, hull_b):
        return False
    return _inside(x, y, a, b, px, py, hull_c)


@njit(cache=True, inline="always")
def _weights(x, y, a, b, c, px, py, inv):
    """Barycentric weights of p for corners a, b, c (``inv`` = 1 / orient(a, b, c))."""
    wa = ((x[c] - x[b]) * (py - y[b]) - (y[c] - y[b]) * (px - x[b])) * inv
    wb = ((x[a] - x[c]) * (py - y[c]) - (y[a] - y[c]) * (px - x[c])) * inv
    return wa, wb, 1.0 - wa - wb


@njit(cache=True, inline="always")
def _box(x, y, a, b, c, H, W):
    """Grid rows r0..r1 and columns c0..c1 of the triangle's bounding box, clipped."""
    r0 = max(0, int(math.ceil(min(y[a], min(y[b], y[c])))))
    r1 = min(H - 1, int(math.floor(max(y[a], max(y[b], y[c])))))
    c0 = max(0, int(math.ceil(min(x[a], min(x[b], x[c])))))
    c1 = min(W - 1, int(math.floor(max(x[a], max(x[b], x[c])))))
    return r0, r1, c0, c1


@njit(cache=True, inline="always")
def orient(x, y, a, b, c):
    """Twice the signed area of (a, b, c) in (x, y)."""
    return (x[b] - x[a]) * (y[c] - y[a]) - (x[c] - x[a]) * (y[b] - y[a])


@njit(cache=True, inline="always")
def _walk(z, valid, bmap, x, y, h, a, b, c, hull_a, hull_b, hull_c, k):
    """The one walk over the points triangle (a, b, c) owns, and what its callers sum there.

    Returns ``sse, A, B, count`` (as :func:`tri_stats`) and the least-squares moments ``g00,
    g01, g02, g11, g12, g22`` (``sum w_i w_j``) and ``b0, b1, b2`` (``sum w_i z``) of the
    barycentric weights of corners a, b, c; inlined, a caller's unused sums compile away.
    """
    sse = 0.0
    A = 0.0
    B = 0.0
    cnt = 0
    mom = NO_MOMENTS
    area = orient(x, y, a, b, c)
    if area <= 0.0:
        return (sse, A, B, cnt) + mom
    H, W = z.shape
    r0, r1, c0, c1 = _box(x, y, a, b, c, H, W)
    inv = 1.0 / area
    ha, hb, hc = h[a], h[b], h[c]
    for r in range(r0, r1 + 1):
        py = float(r)
        lo, hi = row_window(x[a], y[a], x[b], y[b], x[c], y[c], py, W)
        for col in range(max(lo, c0), min(hi, c1) + 1):
            if not valid[r, col] or bmap[r, col]:
                continue
            px = float(col)
            if not _owns(x, y, a, b, c, px, py, hull_a, hull_b, hull_c):
                continue
            wa, wb, wc = _weights(x, y, a, b, c, px, py, inv)
            zz = z[r, col]
            mom = add_moments(mom, wa, wb, wc, zz)
            res = zz - (wa * ha + wb * hb + wc * hc)
            sse += res * res
            cnt += 1
            if k == a:
                w = wa
            elif k == b:
                w = wb
            elif k == c:
                w = wc
            else:
                continue
            A += w * w
            B += w * res
    return (sse, A, B, cnt) + mom


@njit(cache=True)
def tri_stats(z, valid, bmap, x, y, h, a, b, c, hull_a, hull_b, hull_c, k):
    """SSE of the points triangle (a, b, c) owns, and the quadratic in vertex k's height.

    ``hull_a`` says whether the edge opposite a (b->c) is on the hull, and so on.

    Returns
    -------
    sse : float
    A, B : float
        For k one of a, b, c: ``A = sum w_k^2`` and ``B = sum w_k r`` over the owned points
        (r the residual, w_k the barycentric weight of k), so that moving h_k by d changes the
        SSE by ``-2 d B + d^2 A``. Zero when k is not a corner.
    count : int
        Points owned.
    """
    sse, A, B, cnt, _, _, _, _, _, _, _, _, _ = _walk(
        z, valid, bmap, x, y, h, a, b, c, hull_a, hull_b, hull_c, k
    )
    return sse, A, B, cnt


@njit(cache=True, inline="always")
def stats_of(z, valid, bmap, x, y, h, tv, tn, t, k):
    """:func:`tri_stats` of triangle t of the mesh (its hull edges from ``tn``)."""
    return tri_stats(
        z, valid, bmap, x, y, h, tv[t, 0], tv[t, 1], tv[t, 2],
        tn[t, 0] < 0, tn[t, 1] < 0, tn[t, 2] < 0, k,
    )  # fmt: skip


@njit(cache=True)
def all_sse(z, valid, bmap, x, y, h, tv, tn, t_sse):
    """Fill ``t_sse`` for every triangle; returns the points owned in all."""
    total = 0
    for t in range(tv.shape[0]):
        s, _, _, cnt = stats_of(z, valid, bmap, x, y, h, tv, tn, t, -1)
        t_sse[t] = s
        total += cnt
    return total


@njit(cache=True)
def blocks(z, valid, bmap, x, y, tv, tn, G, bvec):
    """Per-triangle least-squares blocks: ``G[t] = sum w w^T``, ``bvec[t] = sum w z``."""
    for t in range(tv.shape[0]):
        a, b, c = tv[t, 0], tv[t, 1], tv[t, 2]
        # h: unused (k = -1, and only the moments are kept; the residuals fold away).
        _, _, _, _, g00, g01, g02, g11, g12, g22, b0, b1, b2 = _walk(
            z, valid, bmap, x, y, x, a, b, c, tn[t, 0] < 0, tn[t, 1] < 0, tn[t, 2] < 0, -1
        )
        G[t, 0, 0], G[t, 0, 1], G[t, 0, 2] = g00, g01, g02
        G[t, 1, 1], G[t, 1, 2], G[t, 2, 2] = g11, g12, g22
        bvec[t, 0], bvec[t, 1], bvec[t, 2] = b0, b1, b2
        G[t, 1, 0] = G[t, 0, 1]
        G[t, 2, 0] = G[t, 0, 2]
        G[t, 2, 1] = G[t, 1, 2]


# ---------------------------------------------------------------------------- topology


@njit(cache=True, inline="always")
def _corner(tv, t, v):
    for j in range(3):
        if tv[t, j] == v:
            return j
    return -1


@njit(cache=True)
def star(tv, tn, vt, v, out):
    """Triangles around vertex v, counter-clockwise, into ``out``; returns ``(count, closed)``
    (closed: v is interior; otherwise the fan from one hull edge to the other)."""
    t0 = vt[v]
    t = t0
    k = 0
    while True:
        out[k] = t
        k += 1
        j = _corner(tv, t, v)
        u = tn[t, (j + 1) % 3]  # across v -> corner j+2: the next triangle counter-clockwise
        if u == t0:
            return k, True
        if u < 0 or k >= out.shape[0]:
            break
        t = u
    # open fan: start again from t0 going clockwise, then reverse that part in front
    t = t0
    back = 0
    while True:
        j = _corner(tv, t, v)
        u = tn[t, (j + 2) % 3]
        if u < 0 or k + back >= out.shape[0]:
            break
        out[k + back] = u
        back += 1
        t = u
    if back:
        tmp = out[: k + back].copy()
        for i in range(back):
            out[i] = tmp[k + back - 1 - i]
        for i in range(k):
            out[back + i] = tmp[i]
    return k + back, False


@njit(cache=True)
def flip_gain(z, valid, bmap, x, y, h, tv, tn, t_sse, t, e, min_area):
    """Gain of flipping the edge opposite corner e of t, and the two new triangles' SSE
    (-inf when on the hull or when the quad is not strictly convex by ``min_area``)."""
    if tn[t, e] < 0:
        return -np.inf, 0.0, 0.0
    u, a, b, c, d, n_ab, n_ca, n_bd, n_dc = quad(tv, tn, t, e)
    if orient(x, y, a, b, d) <= min_area or orient(x, y, a, d, c) <= min_area:
        return -np.inf, 0.0, 0.0
    s1, _, _, _ = tri_stats(z, valid, bmap, x, y, h, a, b, d, n_bd < 0, False, n_ab < 0, -1)
    s2, _, _, _ = tri_stats(z, valid, bmap, x, y, h, a, d, c, n_dc < 0, n_ca < 0, False, -1)
    return t_sse[t] + t_sse[u] - (s1 + s2), s1, s2


@njit(cache=True)
def do_flip(tv, tn, vt, t_sse, t, e, s1, s2):
    u, a, b, c, d = flip_edge(tv, tn, t, e)
    t_sse[t] = s1
    t_sse[u] = s2
    vt[a] = t
    vt[b] = t
    vt[d] = t
    vt[c] = u
    return u


@njit(cache=True)
def lop(z, valid, bmap, x, y, h, tv, tn, vt, t_sse, stack, top, in_stack, floor, min_area,
        max_flips):  # fmt: skip
    """Flip edges while a flip lowers the SSE by more than ``floor``; ``stack[:top]`` holds
    the ``3 t + e`` codes to examine (marked in ``in_stack``). Returns the flips made."""
    flips = 0
    while top > 0 and flips < max_flips:
        top, t, e = pop_edge(stack, top, in_stack)
        if tn[t, e] < 0:
            continue
        gain, s1, s2 = flip_gain(z, valid, bmap, x, y, h, tv, tn, t_sse, t, e, min_area)
        if gain <= floor:
            continue
        u = do_flip(tv, tn, vt, t_sse, t, e, s1, s2)
        flips += 1
        top = push_outer(tn, t, u, stack, top, in_stack)
    return flips


# ---------------------------------------------------------------------------- moves


@njit(cache=True)
def _star_eval(z, valid, bmap, x, y, h, tv, tn, st, k, v, min_area):
    """SSE of v's star at v's current position, and the quadratic in h_v (A, B); a star
    triangle thinner than ``min_area`` makes the position invalid (returns inf)."""
    S = 0.0
    A = 0.0
    B = 0.0
    for i in range(k):
        t = st[i]
        if orient(x, y, tv[t, 0], tv[t, 1], tv[t, 2]) <= min_area:
            return np.inf, 0.0, 0.0
    for i in range(k):
        t = st[i]
        s, a2, b2, _ = stats_of(z, valid, bmap, x, y, h, tv, tn, t, v)
        S += s
        A += a2
        B += b2
    return S, A, B


@njit(cache=True)
def relocate(z, valid, bmap, movable, x, y, h, tv, tn, vt, t_sse, order, steps, dirs_x,
             dirs_y, lsq, integer, flip, max_trials, min_area, tol, st, stack, in_stack):  # fmt: skip
    """Move vertices one at a time to lower the SSE, heights and flips updated locally.

    For each vertex of ``order`` (skipping those not ``movable``): first its height alone (the
    exact 1-D least-squares step on its star, when ``lsq``), then trial positions
    ``p + step * dir`` for each step of ``steps`` (largest first; a step is kept while it
    pays); a position must keep every star triangle counter-clockwise with area above
    ``min_area`` (so the mesh stays a fold-free tiling of the same hull), lie on a valid cell
    (``integer``: be one; its height then the grid's unless ``lsq``), and the SSE of the star
    with the best height there must drop by more than ``tol``. After a kept move the star's
    edges are re-flipped (``flip``).

    Returns
    -------
    trials, kept, flips, done : int
        ``done`` is how many entries of ``order`` were finished (less than ``len(order)`` when
        ``max_trials`` ran out first).
    """
    H, W = z.shape
    trials = 0
    kept = 0
    flips = 0
    nd = dirs_x.shape[0]
    for oi in range(order.shape[0]):
        if trials >= max_trials:
            return trials, kept, flips, oi
        v = order[oi]
        if not movable[v]:
            continue
        k, closed = star(tv, tn, vt, v, st)
        if not closed:
            continue
        S_old = 0.0
        for i in range(k):
            S_old += t_sse[st[i]]
        x0, y0, h0 = x[v], y[v], h[v]
        best_S = S_old
        bx, by, bh = x0, y0, h0
        if lsq:
            S, A, B = _star_eval(z, valid, bmap, x, y, h, tv, tn, st, k, v, -1.0)
            trials += 1
            if A > 0.0 and S - B * B / A < best_S - tol:
                best_S = S - B * B / A
                bh = h0 + B / A
        for si in range(steps.shape[0]):
            step = steps[si]
            improved = True
            while improved and trials < max_trials:
                improved = False
                cx, cy = bx, by
                for di in range(nd):
                    nx = cx + step * dirs_x[di]
                    ny = cy + step * dirs_y[di]
                    ri = int(math.floor(ny + 0.5))
                    ci = int(math.floor(nx + 0.5))
                    if ri < 0 or ri >= H or ci < 0 or ci >= W or not valid[ri, ci]:
                        continue
                    x[v] = nx
                    y[v] = ny
                    if integer:
                        h[v] = bh if lsq else z[ri, ci]
                    else:
                        h[v] = bh
                    S, A, B = _star_eval(z, valid, bmap, x, y, h, tv, tn, st, k, v, min_area)
                    trials += 1
                    if lsq and A > 0.0 and S < np.inf:
                        S = S - B * B / A
                        hn = h[v] + B / A
                    else:
                        hn = h[v]
                    if S < best_S - tol:
                        best_S = S
                        bx, by, bh = nx, ny, hn
                        improved = True
                        break
                x[v] = x0
                y[v] = y0
                h[v] = h0
        if best_S < S_old - tol:
            x[v] = bx
            y[v] = by
            h[v] = bh
            kept += 1
            top = 0
            for i in range(k):
                t = st[i]
                t_sse[t], _, _, _ = stats_of(z, valid, bmap, x, y, h, tv, tn, t, -1)
                if flip:
                    for e in range(3):
                        cd = 3 * t + e
                        if tn[t, e] >= 0 and not in_stack[cd]:
                            in_stack[cd] = 1
                            stack[top] = cd
                            top += 1
            if flip and top:
                flips += lop(z, valid, bmap, x, y, h, tv, tn, vt, t_sse, stack, top, in_stack,
                             tol, min_area, 1 << 20)  # fmt: skip
    return trials, kept, flips, order.shape[0]


@njit(cache=True)
def height_sweep(z, valid, bmap, x, y, h, tv, tn, vt, t_sse, order, st, vterm):
    """One Gauss-Seidel sweep of the heights: each vertex of ``order`` takes the exact
    least-squares height on its star with the others fixed (plus its own grid point's term
    when ``vterm[v]``, a boundary vertex on a valid cell). Returns the SSE gained."""
    gained = 0.0
    H, W = z.shape
    for oi in range(order.shape[0]):
        v = order[oi]
        k, _ = star(tv, tn, vt, v, st)
        S, A, B = _star_eval(z, valid, bmap, x, y, h, tv, tn, st, k, v, -1.0)
        if vterm[v]:
            r = z[int(y[v]), int(x[v])] - h[v]
            A += 1.0
            B += r
        if A <= 0.0:
            continue
        d = B / A
        h[v] += d
        gained += B * B / A
        for i in range(k):
            t = st[i]
            t_sse[t], _, _, _ = stats_of(z, valid, bmap, x, y, h, tv, tn, t, -1)
    return gained
