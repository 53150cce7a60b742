"""A triangulated irregular network over a grid, kept in flat numba arrays.

The TIN is a Delaunay triangulation of selected grid points whose triangles each know their
share of Eq. (1) (the squared errors of the grid points they own) and their worst grid point
(the candidate the next insertion would add). A binary max-heap orders the triangles by
priority, so greedy insertion (Garland & Heckbert 1995; mapbox/delatin, fogleman/hmm) pops the
best candidate in O(log m) and only re-rasterises the triangles an insertion creates.

State layout (:class:`TinState`, a named tuple of arrays so that every kernel is a plain
``@njit`` function with no jitclass to compile):

============  ==================  ============================================================
field         shape, dtype        meaning
============  ==================  ============================================================
z, valid      (H, W) f8 / bool    the surface (NaN where invalid)
vr, vc, vz    (vcap,) i8/i8/f8    vertex row, column and height; vertices 0 .. NV-1 are live
v_edge        (vcap,) i8          one half-edge *leaving* each vertex (``tv[e] == v``), so a
                                  vertex's fan can be walked for removal / moves (issue 5)
tv            (3 tcap,) i8        half-edge ``e = 3 t + k`` leaves vertex ``tv[e]`` and ends at
                                  ``tv[3 t + (k + 1) % 3]``; triangles are counter-clockwise in
                                  (x, y) = (col, row), i.e. ``_orient > 0``; ``tv[3 t] == -1``
                                  marks a free slot
he            (3 tcap,) i8        opposite half-edge, or -1 on the convex hull
t_sse         (tcap,) f8          squared errors of the grid points the triangle owns
t_npts        (tcap,) i8          valid grid points it owns (vertices excluded)
cand_r/c      (tcap,) i8          its candidate: the owned valid point of largest abs error
t_err         (tcap,) f8          that abs error (-1 when it owns no valid point)
t_key         (tcap,) f8          heap priority: ``t_err`` (MODE_MAX_ERROR) or ``t_sse``
heap, hpos    (tcap,) i8          max-heap of triangles by ``t_key`` and each one's slot (-1)
eheap, epos   (tcap,) or (0,) i8  second max-heap by ``t_err`` (only in MODE_SSE, so a
                                  max-error stop is O(1) there too)
pending       (tcap,) i8          triangles changed by the current operation, to re-rasterise
dirty         (tcap,) u1          1 while a triangle is in ``pending``
stack         (3 tcap + 16,) i8   half-edges waiting for the Delaunay test
free          (tcap,) i8          recycled triangle slots (empty until vertex removal exists)
cnt           (8,) i8             counters, indexed by NV, NT, HEAP_N, EHEAP_N, PEND_N,
                                  FREE_N, MODE, STACK_N
tot           (1,) f8             running total of ``t_sse`` (refresh with :func:`resum`)
============  ==================  ============================================================

Ownership of grid points (each valid point counted exactly once): a vertex owns its own point
(its error is zero by construction); every other point belongs to the triangle that contains
the point pushed by an infinitesimal ``(eps, eps**2)`` in (x, y), which on an interior edge is
the "inclusive" side (``dy < 0 or (dy == 0 and dx > 0)`` for the half-edge direction); points
on a hull edge belong to the one triangle that has the edge. Insertion keeps the triangulation
Delaunay with exact integer in-circle tests (grid coordinates, so no round-off), flipping
only strictly illegal edges; cocircular ties keep the current diagonal.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

NV, NT, HEAP_N, EHEAP_N, PEND_N, FREE_N, MODE, STACK_N = range(8)
MODE_MAX_ERROR = 0
MODE_SSE = 1

TinState = namedtuple(
    "TinState",
    [
        "z",
        "valid",
        "vr",
        "vc",
        "vz",
        "v_edge",
        "tv",
        "he",
        "t_sse",
        "t_npts",
        "cand_r",
        "cand_c",
        "t_err",
        "t_key",
        "heap",
        "hpos",
        "eheap",
        "epos",
        "pending",
        "dirty",
        "stack",
        "free",
        "cnt",
        "tot",
    ],
)


def allocate(z, valid, vcap: int, mode: int = MODE_MAX_ERROR) -> TinState:
    """Empty state with room for ``vcap`` vertices (and the ``2 vcap`` triangles they allow)."""
    vcap = int(vcap)
    tcap = 2 * vcap + 8
    ecap = tcap if mode == MODE_SSE else 0
    cnt = np.zeros(8, dtype=np.int64)
    cnt[MODE] = mode
    return TinState(
        z=z,
        valid=valid,
        vr=np.zeros(vcap, np.int64),
        vc=np.zeros(vcap, np.int64),
        vz=np.zeros(vcap, np.float64),
        v_edge=np.full(vcap, -1, np.int64),
        tv=np.full(3 * tcap, -1, np.int64),
        he=np.full(3 * tcap, -1, np.int64),
        t_sse=np.zeros(tcap, np.float64),
        t_npts=np.zeros(tcap, np.int64),
        cand_r=np.full(tcap, -1, np.int64),
        cand_c=np.full(tcap, -1, np.int64),
        t_err=np.full(tcap, -1.0),
        t_key=np.full(tcap, -np.inf),
        heap=np.zeros(tcap, np.int64),
        hpos=np.full(tcap, -1, np.int64),
        eheap=np.zeros(ecap, np.int64),
        epos=np.full(ecap, -1, np.int64),
        pending=np.zeros(tcap, np.int64),
        dirty=np.zeros(tcap, np.uint8),
        stack=np.zeros(3 * tcap + 16, np.int64),
        free=np.zeros(tcap, np.int64),
        cnt=cnt,
        tot=np.zeros(1, np.float64),
    )


# --------------------------------------------------------------------------- geometry


@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of (a, b, c); > 0 when counter-clockwise in (x, y). Exact on ints."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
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


@njit(cache=True)
def _inclusive(opp, dx, dy):
    """Whether a triangle owns the points on its half-edge of direction (dx, dy)."""
    if opp < 0:  # hull edge: no other triangle could own them
        return True
    return dy < 0 or (dy == 0 and dx > 0)


@njit(cache=True)
def _edge_bound(xa, ya, xb, yb, inc, y, lo, hi):
    """Clip the column span [lo, hi] of row y to one edge's inside half-plane.

    Inside means E = (xb - xa)(y - ya) - (yb - ya)(x - xa) >= 0 when ``inc`` else > 0; solved
    exactly in integers, so no point is tested twice or missed. Returns lo > hi when empty.
    """
    k = (xb - xa) * (y - ya)
    if not inc:
        k -= 1  # E > 0 is E >= 1 on integers
    dy = yb - ya
    if dy > 0:
        b = xa + k // dy
        if b < hi:
            hi = b
    elif dy < 0:
        b = xa - ((-k) // dy)  # ceil(k / dy)
        if b > lo:
            lo = b
    elif k < 0:
        hi = lo - 1
    return lo, hi


@njit(cache=True)
def _tri_setup(s, t):
    """Corner coordinates of triangle t and which of its edges it owns."""
    e = 3 * t
    a = s.tv[e]
    b = s.tv[e + 1]
    c = s.tv[e + 2]
    x0, y0 = s.vc[a], s.vr[a]
    x1, y1 = s.vc[b], s.vr[b]
    x2, y2 = s.vc[c], s.vr[c]
    i0 = _inclusive(s.he[e], x1 - x0, y1 - y0)
    i1 = _inclusive(s.he[e + 1], x2 - x1, y2 - y1)
    i2 = _inclusive(s.he[e + 2], x0 - x2, y0 - y2)
    return a, b, c, x0, y0, x1, y1, x2, y2, i0, i1, i2


@njit(cache=True)
def _row_span(x0, y0, x1, y1, x2, y2, i0, i1, i2, y, W):
    lo, hi = _edge_bound(x0, y0, x1, y1, i0, y, 0, W - 1)
    lo, hi = _edge_bound(x1, y1, x2, y2, i1, y, lo, hi)
    lo, hi = _edge_bound(x2, y2, x0, y0, i2, y, lo, hi)
    return lo, hi


# --------------------------------------------------------------------------- heap


@njit(cache=True)
def _h_up(heap, pos, key, i):
    t = heap[i]
    k = key[t]
    while i > 0:
        p = (i - 1) >> 1
        u = heap[p]
        if key[u] >= k:
            break
        heap[i] = u
        pos[u] = i
        i = p
    heap[i] = t
    pos[t] = i


@njit(cache=True)
def _h_down(heap, pos, key, i, n):
    t = heap[i]
    k = key[t]
    i0 = i
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and key[heap[c + 1]] > key[heap[c]]:
            c += 1
        u = heap[c]
        if key[u] <= k:
            break
        heap[i] = u
        pos[u] = i
        i = c
    heap[i] = t
    pos[t] = i
    return i > i0


@njit(cache=True)
def _h_push(heap, pos, key, cnt, ci, t):
    i = cnt[ci]
    cnt[ci] = i + 1
    heap[i] = t
    pos[t] = i
    _h_up(heap, pos, key, i)


@njit(cache=True)
def _h_remove(heap, pos, key, cnt, ci, t):
    i = pos[t]
    n = cnt[ci] - 1
    cnt[ci] = n
    pos[t] = -1
    if i != n:
        u = heap[n]
        heap[i] = u
        pos[u] = i
        if not _h_down(heap, pos, key, i, n):
            _h_up(heap, pos, key, i)


# --------------------------------------------------------------------------- topology


@njit(cache=True)
def _new_tri(s):
    if s.cnt[FREE_N] > 0:
        s.cnt[FREE_N] -= 1
        return s.free[s.cnt[FREE_N]]
    t = s.cnt[NT]
    s.cnt[NT] = t + 1
    return t


@njit(cache=True)
def _unaccount(s, t):
    """Take triangle t out of the heaps and the running total (its content is changing)."""
    if s.hpos[t] >= 0:
        _h_remove(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
    if s.epos.shape[0] > 0 and s.epos[t] >= 0:
        _h_remove(s.eheap, s.epos, s.t_err, s.cnt, EHEAP_N, t)
    s.tot[0] -= s.t_sse[t]
    s.t_sse[t] = 0.0
    s.t_npts[t] = 0
    s.t_err[t] = -1.0


@njit(cache=True)
def _set_tri(s, t, a, b, c, ab, bc, ca):
    """Write triangle t = (a, b, c) with opposite half-edges ab, bc, ca (-1: hull) and queue it."""
    _unaccount(s, t)
    e = 3 * t
    s.tv[e] = a
    s.tv[e + 1] = b
    s.tv[e + 2] = c
    s.he[e] = ab
    s.he[e + 1] = bc
    s.he[e + 2] = ca
    if ab >= 0:
        s.he[ab] = e
    if bc >= 0:
        s.he[bc] = e + 1
    if ca >= 0:
        s.he[ca] = e + 2
    s.v_edge[a] = e
    s.v_edge[b] = e + 1
    s.v_edge[c] = e + 2
    if s.dirty[t] == 0:
        s.dirty[t] = 1
        s.pending[s.cnt[PEND_N]] = t
        s.cnt[PEND_N] += 1


@njit(cache=True)
def _push_edge(s, e):
    s.stack[s.cnt[STACK_N]] = e
    s.cnt[STACK_N] += 1


@njit(cache=True)
def _flip_if_illegal(s, a):
    """Flip half-edge a's edge if the opposite vertex is strictly inside the circumcircle.

    With p0 the vertex opposite a, the new triangles are (p0, p1, pl) and (p1, p0, pr) in the
    slots of a and its twin. Returns whether it flipped.
    """
    tv, he, vr, vc = s.tv, s.he, s.vr, s.vc
    b = he[a]
    if b < 0:
        return False
    a0 = a - a % 3
    b0 = b - b % 3
    al = a0 + (a + 1) % 3
    ar = a0 + (a + 2) % 3
    bl = b0 + (b + 2) % 3
    br = b0 + (b + 1) % 3
    p0 = tv[ar]
    pr = tv[a]
    pl = tv[al]
    p1 = tv[bl]
    if _incircle(vc[p0], vr[p0], vc[pr], vr[pr], vc[pl], vr[pl], vc[p1], vr[p1]) <= 0:
        return False
    hal = he[al]
    har = he[ar]
    hbl = he[bl]
    hbr = he[br]
    _set_tri(s, a0 // 3, p0, p1, pl, -1, hbl, hal)
    _set_tri(s, b0 // 3, p1, p0, pr, a0, har, hbr)
    return True


@njit(cache=True)
def _legalize(s):
    """Flip strictly illegal edges until the stack is empty (exact in-circle test).

    Every stacked half-edge is opposite the vertex just inserted, so after a flip only the
    two edges opposite it in the new triangles need checking (a0 + 1 and b0 + 2).
    """
    while s.cnt[STACK_N] > 0:
        s.cnt[STACK_N] -= 1
        a = s.stack[s.cnt[STACK_N]]
        b = s.he[a]
        if _flip_if_illegal(s, a):
            _push_edge(s, a - a % 3 + 1)
            _push_edge(s, b - b % 3 + 2)


@njit(cache=True)
def _legalize_all(s):
    """Lawson's flip algorithm over every edge: any triangulation -> a Delaunay one."""
    changed = True
    while changed:
        changed = False
        for e in range(3 * s.cnt[NT]):
            if s.tv[e - e % 3] >= 0 and s.he[e] > e and _flip_if_illegal(s, e):
                changed = True


@njit(cache=True)
def _split_edge(s, pn, a):
    """Insert vertex pn lying strictly inside half-edge a (of a hull or an interior edge)."""
    tv, he = s.tv, s.he
    a0 = a - a % 3
    al = a0 + (a + 1) % 3
    ar = a0 + (a + 2) % 3
    p0 = tv[ar]
    pr = tv[a]
    pl = tv[al]
    hal = he[al]
    har = he[ar]
    b = he[a]
    if b < 0:
        t1 = _new_tri(s)
        _set_tri(s, a0 // 3, pn, p0, pr, -1, har, -1)
        _set_tri(s, t1, p0, pn, pl, a0, -1, hal)
        _push_edge(s, a0 + 1)
        _push_edge(s, 3 * t1 + 2)
        return
    b0 = b - b % 3
    bl = b0 + (b + 2) % 3
    br = b0 + (b + 1) % 3
    p1 = tv[bl]
    hbl = he[bl]
    hbr = he[br]
    t2 = _new_tri(s)
    t3 = _new_tri(s)
    _set_tri(s, a0 // 3, p0, pr, pn, har, -1, -1)
    _set_tri(s, b0 // 3, pr, p1, pn, hbr, -1, a0 + 1)
    _set_tri(s, t2, p1, pl, pn, hbl, -1, b0 + 1)
    _set_tri(s, t3, pl, p0, pn, hal, a0 + 2, 3 * t2 + 1)
    _push_edge(s, a0)
    _push_edge(s, b0)
    _push_edge(s, 3 * t2)
    _push_edge(s, 3 * t3)


@njit(cache=True)
def _insert_geom(s, t, r, c):
    """Add grid point (r, c), known to lie in triangle t, and make the mesh Delaunay again.

    Does not re-rasterise (see :func:`_flush`). Returns the new vertex id, -1 if (r, c) is
    already a vertex, -2 if it is not in t, -3 if the vertex arrays are full.
    """
    tv, vr, vc = s.tv, s.vr, s.vc
    e0 = 3 * t
    p0 = tv[e0]
    p1 = tv[e0 + 1]
    p2 = tv[e0 + 2]
    o0 = _orient(vc[p0], vr[p0], vc[p1], vr[p1], c, r)
    o1 = _orient(vc[p1], vr[p1], vc[p2], vr[p2], c, r)
    o2 = _orient(vc[p2], vr[p2], vc[p0], vr[p0], c, r)
    if o0 < 0 or o1 < 0 or o2 < 0:
        return -2
    if (o0 == 0) + (o1 == 0) + (o2 == 0) >= 2:
        return -1
    pn = s.cnt[NV]
    if pn >= vr.shape[0]:
        return -3
    s.cnt[NV] = pn + 1
    vr[pn] = r
    vc[pn] = c
    s.vz[pn] = s.z[r, c]
    if o0 == 0:
        _split_edge(s, pn, e0)
    elif o1 == 0:
        _split_edge(s, pn, e0 + 1)
    elif o2 == 0:
        _split_edge(s, pn, e0 + 2)
    else:
        he = s.he
        h0 = he[e0]
        h1 = he[e0 + 1]
        h2 = he[e0 + 2]
        t1 = _new_tri(s)
        t2 = _new_tri(s)
        _set_tri(s, t, p0, p1, pn, h0, -1, -1)
        _set_tri(s, t1, p1, p2, pn, h1, -1, e0 + 1)
        _set_tri(s, t2, p2, p0, pn, h2, e0 + 2, 3 * t1 + 1)
        _push_edge(s, e0)
        _push_edge(s, 3 * t1)
        _push_edge(s, 3 * t2)
    _legalize(s)
    return pn


@njit(cache=True)
def _locate(s, r, c, t):
    """A triangle containing grid point (r, c) (on its boundary counts), walking from t; -1 if
    the point is outside the hull."""
    tv, he, vr, vc = s.tv, s.he, s.vr, s.vc
    limit = 4 * s.cnt[NT] + 16
    for _ in range(limit):
        e = 3 * t
        moved = False
        for k in range(3):
            a = tv[e + k]
            b = tv[e + (k + 1) % 3]
            if _orient(vc[a], vr[a], vc[b], vr[b], c, r) < 0:
                o = he[e + k]
                if o < 0:
                    return -1
                t = o // 3
                moved = True
                break
        if not moved:
            return t
    # Walks terminate on Delaunay meshes; this scan only guards against a corrupt state.
    for t in range(s.cnt[NT]):
        e = 3 * t
        if tv[e] < 0:
            continue
        inside = True
        for k in range(3):
            a = tv[e + k]
            b = tv[e + (k + 1) % 3]
            if _orient(vc[a], vr[a], vc[b], vr[b], c, r) < 0:
                inside = False
        if inside:
            return t
    return -1


# --------------------------------------------------------------------------- rasterisation


@njit(cache=True)
def _raster(s, t):
    """Per-triangle SSE, owned point count, candidate and priority of triangle t; re-queue it."""
    z, valid = s.z, s.valid
    H, W = z.shape
    a, b, c, x0, y0, x1, y1, x2, y2, i0, i1, i2 = _tri_setup(s, t)
    z0, z1, z2 = s.vz[a], s.vz[b], s.vz[c]
    inv = 1.0 / _orient(x0, y0, x1, y1, x2, y2)
    # Same plane formula as the evaluator's kernel, so both see the same residuals.
    gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
    gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
    ylo = max(min(y0, min(y1, y2)), 0)
    yhi = min(max(y0, max(y1, y2)), H - 1)
    best = -1.0
    br = -1
    bc = -1
    ssum = 0.0
    npts = 0
    for y in range(ylo, yhi + 1):
        lo, hi = _row_span(x0, y0, x1, y1, x2, y2, i0, i1, i2, y, W)
        if lo > hi:
            continue
        base = z0 + gy * (y - y0)
        corner = y == y0 or y == y1 or y == y2
        for x in range(lo, hi + 1):
            if not valid[y, x]:
                continue
            if corner and ((x == x0 and y == y0) or (x == x1 and y == y1) or (x == x2 and y == y2)):
                continue
            d = z[y, x] - (base + gx * (x - x0))
            ssum += d * d
            npts += 1
            ad = abs(d)
            if ad > best:
                best = ad
                br = y
                bc = x
    key = ssum if s.cnt[MODE] == MODE_SSE else best
    s.t_sse[t] = ssum
    s.t_npts[t] = npts
    s.tot[0] += ssum
    s.cand_r[t] = br
    s.cand_c[t] = bc
    s.t_err[t] = best
    s.t_key[t] = key
    if npts > 0:
        _h_push(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
        if s.epos.shape[0] > 0:
            _h_push(s.eheap, s.epos, s.t_err, s.cnt, EHEAP_N, t)


@njit(cache=True)
def _flush(s):
    """Re-rasterise every triangle the last operations changed."""
    for i in range(s.cnt[PEND_N]):
        t = s.pending[i]
        s.dirty[t] = 0
        if s.tv[3 * t] >= 0:
            _raster(s, t)
    s.cnt[PEND_N] = 0


# --------------------------------------------------------------------------- public kernels


@njit(cache=True)
def init_fan(s, hull):
    """Delaunay-triangulate the strictly convex, counter-clockwise polygon ``hull`` (vertex ids):
    a fan, then Lawson flips."""
    k = hull.shape[0]
    m = k - 2
    for i in range(m):
        t = _new_tri(s)
        _set_tri(s, t, hull[0], hull[i + 1], hull[i + 2], -1, -1, -1)
    # Triangle i = (h0, h[i+1], h[i+2]): its edge 2 is triangle i+1's edge 0, reversed.
    for i in range(m - 1):
        s.he[3 * i + 2] = 3 * (i + 1)
        s.he[3 * (i + 1)] = 3 * i + 2
    _legalize_all(s)


@njit(cache=True)
def add_vertex_raw(s, r, c):
    """Append a vertex without triangulating it (only to set up the hull polygon)."""
    v = s.cnt[NV]
    s.cnt[NV] = v + 1
    s.vr[v] = r
    s.vc[v] = c
    s.vz[v] = s.z[r, c]
    return v


@njit(cache=True)
def insert_points(s, rows, cols):
    """Insert grid points one by one (point location by walking), then rasterise once.

    Returns the number inserted; stops at the first point that is a duplicate or outside the
    hull and returns its negated index minus one.
    """
    t = 0
    for i in range(rows.shape[0]):
        t = _locate(s, rows[i], cols[i], t)
        if t < 0:
            _flush(s)
            return -i - 1
        v = _insert_geom(s, t, rows[i], cols[i])
        if v < 0:
            _flush(s)
            return -i - 1
        t = s.v_edge[v] // 3
    _flush(s)
    return rows.shape[0]


@njit(cache=True)
def insert_at(s, r, c):
    """Insert one grid point anywhere in the hull and update SSE / candidates. Returns vertex id
    or a negative code (see :func:`_insert_geom`; -4 outside the hull)."""
    t = _locate(s, r, c, 0)
    if t < 0:
        return -4
    v = _insert_geom(s, t, r, c)
    _flush(s)
    return v


@njit(cache=True)
def greedy_run(s, n_target, stop_err):
    """Insert the best candidate until ``n_target`` vertices, no candidate is left, or the
    largest abs error is <= ``stop_err`` (pass a negative value for no threshold)."""
    while s.cnt[NV] < n_target:
        if s.cnt[HEAP_N] == 0:
            break
        if stop_err >= 0:
            if s.epos.shape[0] > 0:
                worst = s.t_err[s.eheap[0]]
            else:
                worst = s.t_err[s.heap[0]]
            if worst <= stop_err:
                break
        t = s.heap[0]
        _insert_geom(s, t, s.cand_r[t], s.cand_c[t])
        _flush(s)
    return s.cnt[NV]


@njit(cache=True)
def resum(s):
    """Recompute the running total from the per-triangle sums (removes drift)."""
    tot = 0.0
    for t in range(s.cnt[NT]):
        if s.tv[3 * t] >= 0:
            tot += s.t_sse[t]
    s.tot[0] = tot
    return tot


@njit(cache=True)
def mark_owned(s, counts):
    """counts[y, x] += 1 for every grid point (valid or not) each triangle owns (for tests)."""
    H, W = counts.shape
    for t in range(s.cnt[NT]):
        if s.tv[3 * t] < 0:
            continue
        a, b, c, x0, y0, x1, y1, x2, y2, i0, i1, i2 = _tri_setup(s, t)
        for y in range(max(min(y0, min(y1, y2)), 0), min(max(y0, max(y1, y2)), H - 1) + 1):
            lo, hi = _row_span(x0, y0, x1, y1, x2, y2, i0, i1, i2, y, W)
            for x in range(lo, hi + 1):
                if (x == x0 and y == y0) or (x == x1 and y == y1) or (x == x2 and y == y2):
                    continue
                counts[y, x] += 1


# --------------------------------------------------------------------------- Python face


class Tin:
    """A Delaunay TIN of grid points with per-triangle SSE and candidates (see module doc).

    Parameters
    ----------
    surface : GridSurface
    points_rc : array_like of shape (k, 2), int
        Initial vertices: distinct valid grid points, not all on one line. Their convex hull is
        the domain for ever after (greedy passes the hull of the valid points).
    capacity : int, optional
        Most vertices the TIN will hold (default ``k``); inserting past it fails.
    variant : {"max_error", "sse"}
        Heap priority: a triangle's largest abs error, or its SSE.

    Examples
    --------
    >>> import numpy as np
    >>> from surfopt.grid import GridSurface
    >>> s = GridSurface.from_array(np.add.outer(np.arange(5.0) ** 2, np.arange(6.0)))
    >>> tin = Tin(s, [[0, 0], [0, 5], [4, 0], [4, 5]], capacity=10)
    >>> tin.n_vertices, tin.n_triangles
    (4, 2)
    """

    def __init__(self, surface, points_rc, capacity=None, variant="max_error"):
        from scipy.spatial import ConvexHull, QhullError

        from .errors import ParameterError

        pts = np.asarray(points_rc, dtype=np.int64).reshape(-1, 2)
        if len(pts) < 3:
            raise ParameterError("points_rc: at least 3 points are needed")
        if len(np.unique(pts, axis=0)) != len(pts):
            raise ParameterError("points_rc: repeated grid points")
        H, W = surface.shape
        if pts.min() < 0 or pts[:, 0].max() >= H or pts[:, 1].max() >= W:
            raise ParameterError("points_rc: points outside the grid")
        if not surface.valid[pts[:, 0], pts[:, 1]].all():
            raise ParameterError("points_rc: points on no-data cells")
        if variant not in ("max_error", "sse"):
            raise ParameterError(f"variant: must be 'max_error' or 'sse', got {variant!r}")
        capacity = len(pts) if capacity is None else max(int(capacity), len(pts))
        self.surface = surface
        self.variant = variant
        mode = MODE_SSE if variant == "sse" else MODE_MAX_ERROR
        self.state = s = allocate(surface.z, surface.valid, capacity, mode)
        try:
            hull = ConvexHull(pts[:, ::-1].astype(np.float64)).vertices  # strict corners only
        except QhullError:
            raise ParameterError("points_rc: the points lie on one line") from None
        hx, hy = pts[hull, 1], pts[hull, 0]
        if (hx[1] - hx[0]) * (hy[2] - hy[0]) - (hy[1] - hy[0]) * (hx[2] - hx[0]) < 0:
            hull = hull[::-1]
        for r, c in pts[hull]:
            add_vertex_raw(s, r, c)
        init_fan(s, np.arange(len(hull), dtype=np.int64))
        rest = np.setdiff1d(np.arange(len(pts)), hull)
        rest = rest[np.lexsort((pts[rest, 1], pts[rest, 0]))]  # row-major: reproducible
        got = insert_points(s, pts[rest, 0].copy(), pts[rest, 1].copy())
        if got < 0:  # cannot happen for distinct points inside their own hull
            raise RuntimeError(f"TIN build failed at point {pts[rest[-got - 1]]}")

    # -- sizes and arrays
    @property
    def n_vertices(self) -> int:
        return int(self.state.cnt[NV])

    @property
    def n_triangles(self) -> int:
        return int(np.count_nonzero(self._alive()))

    def _alive(self) -> np.ndarray:
        s = self.state
        return s.tv[: 3 * s.cnt[NT] : 3] >= 0

    def vertices_rc(self) -> np.ndarray:
        """(n, 2) int64 (row, col) of the vertices, in insertion order."""
        s = self.state
        nv = s.cnt[NV]
        return np.c_[s.vr[:nv], s.vc[:nv]]

    def triangles(self) -> np.ndarray:
        """(m, 3) int64 vertex ids, counter-clockwise in (col, row)."""
        s = self.state
        return s.tv[: 3 * s.cnt[NT]].reshape(-1, 3)[self._alive()].copy()

    def per_triangle_sse(self) -> np.ndarray:
        """(m,) float64, aligned with :meth:`triangles`."""
        s = self.state
        return s.t_sse[: s.cnt[NT]][self._alive()].copy()

    def owned_points(self) -> np.ndarray:
        """(m,) int64 valid points each triangle owns, aligned with :meth:`triangles`."""
        s = self.state
        return s.t_npts[: s.cnt[NT]][self._alive()].copy()

    def sse(self) -> float:
        """Eq. (1) of the current mesh, summed afresh over the triangles."""
        return float(resum(self.state))

    def max_error(self) -> float:
        """Largest abs error over the valid grid points (0 when all are vertices)."""
        s = self.state
        e = s.t_err[: s.cnt[NT]][self._alive()]
        return float(max(e.max(), 0.0)) if len(e) else 0.0

    def owner_counts(self) -> np.ndarray:
        """(H, W) int64: how many triangles own each grid point (vertices: 0). For tests."""
        counts = np.zeros(self.surface.shape, dtype=np.int64)
        mark_owned(self.state, counts)
        return counts

    # -- operations
    def insert(self, r: int, c: int) -> int:
        """Insert grid point (r, c) (any valid point inside the hull); returns its vertex id."""
        from .errors import ParameterError

        if not (0 <= r < self.surface.shape[0] and 0 <= c < self.surface.shape[1]):
            raise ParameterError(f"point ({r}, {c}) is outside the grid")
        if not self.surface.valid[r, c]:
            raise ParameterError(f"point ({r}, {c}) is a no-data cell")
        v = int(insert_at(self.state, int(r), int(c)))
        if v < 0:
            why = {-1: "is already a vertex", -3: "exceeds the capacity", -4: "is outside the hull"}
            raise ParameterError(f"point ({r}, {c}) {why.get(v, 'cannot be inserted')}")
        return v

    def run(self, n: int, max_error: float | None = None) -> int:
        """Greedy insertion until ``n`` vertices (or ``max_error`` reached); returns the count."""
        stop = -1.0 if max_error is None else float(max_error)
        return int(greedy_run(self.state, int(min(n, len(self.state.vr))), stop))
