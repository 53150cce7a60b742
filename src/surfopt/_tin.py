"""A triangulated irregular network over a grid, kept in flat numba arrays.

The TIN is a Delaunay triangulation of selected grid points whose triangles each know their
share of Eq. (1) (the squared errors of the grid points they own) and their worst grid point
(the candidate the next insertion would add). A binary max-heap orders the triangles by
priority, so greedy insertion (Garland & Heckbert 1995; mapbox/delatin, fogleman/hmm) pops the
best candidate in O(log m) and only re-rasterises the triangles an insertion creates.

Every kernel is ``@njit(cache=True, _nrt=False)``: without numba's reference counting, a call
between kernels no longer increfs and decrefs each of the state's ~27 arrays, which made a
call cost ~1.5 us and the whole engine 5-10x slower; no kernel here allocates, so nothing
needs the runtime (scratch space lives in the state, or is passed in).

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
free          (tcap,) i8          recycled triangle slots (vertex removal frees them)
cnt           (9,) i8             counters, indexed by NV, NT, HEAP_N, EHEAP_N, PEND_N,
                                  FREE_N, MODE, STACK_N, TIE
tot           (2,) f8             ``tot[0]``: running total of ``t_sse`` (refresh with
                                  :func:`resum`); ``tot[1]``: the change since it was last
                                  zeroed, summed from the touched triangles only, so the delta
                                  of one operation is exact to the rounding of local sums
vmap          (H W,) i4           vertex id at each grid cell (row-major), -1 if none
vfix          (vcap,) u1          1 for vertices that must not be removed or moved
ring          (4 (vcap + 8),) i8  scratch for a vertex's star and the hole polygon
============  ==================  ============================================================

Ownership of grid points (each valid point counted exactly once): a vertex owns its own point
(its error is zero by construction); every other point belongs to the triangle that contains
the point pushed by an infinitesimal ``(eps, eps**2)`` in (x, y), which on an interior edge is
the "inclusive" side (``dy < 0 or (dy == 0 and dx > 0)`` for the half-edge direction); points
on a hull edge belong to the one triangle that has the edge. Insertion keeps the triangulation
Delaunay with exact integer in-circle tests (grid coordinates, so no round-off), flipping
only strictly illegal edges; cocircular ties keep the current diagonal (what greedy, hmm and
delatin do), or, in a *canonical* TIN, are broken by a fixed pseudo-random perturbation of each
grid cell's lifting (a regular triangulation with infinitesimal weights), so the mesh is a
function of the vertex set alone and a rejected move undone by moving back restores exactly
the triangles, and the SSE, from before.

Removal (:func:`remove_vertex`) detaches a vertex and fills the hole of its star by ear
clipping with the Delaunay criterion (an ear is cut only if no other hole vertex lies strictly
inside its circumcircle; Lawson flips on the new diagonals then repair anything a cocircular
tie left), so only the hole's triangles are re-rasterised. Strict corners of the hull cannot
be removed (the domain would shrink); vertices lying on a straight stretch of the hull can, and
their two hull edges merge. A move (:func:`move_vertex`) is a removal plus an insertion that
keeps the vertex id; vertex ids are otherwise stable except that a permanent removal moves the
last vertex into the freed id (so 0 .. NV-1 stay live). ``tot[1]`` carries each operation's
exact delta.

Local-search kernels for optimizers (on a canonical TIN, where undo is exact):
:func:`try_move`, :func:`relocate_pass`, :func:`relocate_queue` (with a work queue, "don't
look" bits, and an undo log), :func:`removal_cost` / :func:`removal_costs`, :func:`exchange_pass`,
:func:`apply_moves`, :func:`ils_batch` (kick, repair, keep or undo) and :func:`set_mode`.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit

NV, NT, HEAP_N, EHEAP_N, PEND_N, FREE_N, MODE, STACK_N, TIE = range(9)
MODE_MAX_ERROR = 0
MODE_SSE = 1
MODE_GEOM = 2  # evaluation-only build: geometry, no per-triangle accounting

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
        "vmap",
        "vfix",
        "ring",
    ],
)


def allocate(z, valid, vcap: int, mode: int = MODE_MAX_ERROR, canonical: bool = False) -> TinState:
    """Empty state with room for ``vcap`` vertices (and the ``2 vcap`` triangles they allow).

    ``canonical`` breaks cocircular ties by a fixed per-cell perturbation (see
    :func:`_incircle_v`), so the triangulation depends only on the vertex set.
    """
    vcap = int(vcap)
    tcap = 2 * vcap + 8
    ecap = tcap if mode == MODE_SSE else 0
    # An evaluation-only build (MODE_GEOM) never touches the accounting, heap or queue arrays.
    acap = 0 if mode == MODE_GEOM else tcap
    cnt = np.zeros(9, dtype=np.int64)
    cnt[MODE] = mode
    cnt[TIE] = int(bool(canonical))
    return TinState(
        z=z,
        valid=valid,
        vr=np.zeros(vcap, np.int64),
        vc=np.zeros(vcap, np.int64),
        vz=np.zeros(vcap, np.float64),
        v_edge=np.full(vcap, -1, np.int64),
        tv=np.full(3 * tcap, -1, np.int64),
        he=np.full(3 * tcap, -1, np.int64),
        t_sse=np.zeros(acap, np.float64),
        t_npts=np.zeros(acap, np.int64),
        cand_r=np.full(acap, -1, np.int64),
        cand_c=np.full(acap, -1, np.int64),
        t_err=np.full(acap, -1.0),
        t_key=np.full(acap, -np.inf),
        heap=np.zeros(acap, np.int64),
        hpos=np.full(acap, -1, np.int64),
        eheap=np.zeros(ecap, np.int64),
        epos=np.full(ecap, -1, np.int64),
        pending=np.zeros(acap, np.int64),
        dirty=np.zeros(acap, np.uint8),
        stack=np.zeros(3 * tcap + 16, np.int64),
        free=np.zeros(tcap, np.int64),
        cnt=cnt,
        tot=np.zeros(2, np.float64),
        vmap=np.full(z.size, -1, np.int32),
        vfix=np.zeros(vcap, np.uint8),
        ring=np.zeros(4 * (vcap + 8), np.int64),
    )


# --------------------------------------------------------------------------- geometry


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


@njit(cache=True, _nrt=False)
def _inclusive(opp, dx, dy):
    """Whether a triangle owns the points on its half-edge of direction (dx, dy)."""
    if opp < 0:  # hull edge: no other triangle could own them
        return True
    return dy < 0 or (dy == 0 and dx > 0)


@njit(cache=True, _nrt=False)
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


@njit(cache=True, _nrt=False)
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


@njit(cache=True, _nrt=False)
def _row_span(x0, y0, x1, y1, x2, y2, i0, i1, i2, y, W):
    lo, hi = _edge_bound(x0, y0, x1, y1, i0, y, 0, W - 1)
    lo, hi = _edge_bound(x1, y1, x2, y2, i1, y, lo, hi)
    lo, hi = _edge_bound(x2, y2, x0, y0, i2, y, lo, hi)
    return lo, hi


# --------------------------------------------------------------------------- heap


@njit(cache=True, _nrt=False)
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


@njit(cache=True, _nrt=False)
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


@njit(cache=True, _nrt=False)
def _h_push(heap, pos, key, cnt, ci, t):
    i = cnt[ci]
    cnt[ci] = i + 1
    heap[i] = t
    pos[t] = i
    _h_up(heap, pos, key, i)


@njit(cache=True, _nrt=False)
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


@njit(cache=True, _nrt=False, inline="always")
def _new_tri(s):
    if s.cnt[FREE_N] > 0:
        s.cnt[FREE_N] -= 1
        return s.free[s.cnt[FREE_N]]
    t = s.cnt[NT]
    s.cnt[NT] = t + 1
    return t


@njit(cache=True, _nrt=False, inline="always")
def _unaccount(s, t):
    """Take triangle t out of the heaps and the running total (its content is changing)."""
    if s.hpos[t] >= 0:
        _h_remove(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
    if s.epos.shape[0] > 0 and s.epos[t] >= 0:
        _h_remove(s.eheap, s.epos, s.t_err, s.cnt, EHEAP_N, t)
    s.tot[0] -= s.t_sse[t]
    s.tot[1] -= s.t_sse[t]
    s.t_sse[t] = 0.0
    s.t_npts[t] = 0
    s.t_err[t] = -1.0


@njit(cache=True, _nrt=False, inline="always")
def _set_tri(s, t, a, b, c, ab, bc, ca):
    """Write triangle t = (a, b, c) with opposite half-edges ab, bc, ca (-1: hull) and queue it.

    In MODE_GEOM (an evaluation-only build) nothing is accounted or queued: the triangles are
    rasterised once at the end (:func:`evaluate_state`).
    """
    geom = s.cnt[MODE] == MODE_GEOM
    if not geom:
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
    if not geom and s.dirty[t] == 0:
        s.dirty[t] = 1
        s.pending[s.cnt[PEND_N]] = t
        s.cnt[PEND_N] += 1


@njit(cache=True, _nrt=False, inline="always")
def _push_edge(s, e):
    s.stack[s.cnt[STACK_N]] = e
    s.cnt[STACK_N] += 1


@njit(cache=True, _nrt=False, inline="always")
def _flip_if_illegal(s, a):
    """Flip half-edge a's edge if the opposite vertex is strictly inside the circumcircle.

    With p0 the vertex opposite a, the new triangles are (p0, p1, pl) and (p1, p0, pr) in the
    slots of a and its twin. Returns whether it flipped.
    """
    tv, he = s.tv, s.he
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
    if _incircle_v(s, p0, pr, pl, p1) <= 0:
        return False
    hal = he[al]
    har = he[ar]
    hbl = he[bl]
    hbr = he[br]
    _set_tri(s, a0 // 3, p0, p1, pl, -1, hbl, hal)
    _set_tri(s, b0 // 3, p1, p0, pr, a0, har, hbr)
    return True


@njit(cache=True, _nrt=False, inline="always")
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


@njit(cache=True, _nrt=False)
def _legalize_all(s):
    """Lawson's flip algorithm over every edge: any triangulation -> a Delaunay one."""
    changed = True
    while changed:
        changed = False
        for e in range(3 * s.cnt[NT]):
            if s.tv[e - e % 3] >= 0 and s.he[e] > e and _flip_if_illegal(s, e):
                changed = True


@njit(cache=True, _nrt=False, inline="always")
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


@njit(cache=True, _nrt=False)
def _insert_geom(s, t, r, c):
    """Add grid point (r, c), known to lie in triangle t, and make the mesh Delaunay again.

    Does not re-rasterise (see :func:`_flush`). Returns the new vertex id, -1 if (r, c) is
    already a vertex, -2 if it is not in t, -3 if the vertex arrays are full.
    """
    pn = s.cnt[NV]
    if pn >= s.vr.shape[0]:
        if s.vmap[r * s.z.shape[1] + c] >= 0:
            return -1
        return -3
    code = _insert_as(s, t, r, c, pn)
    if code < 0:
        return code
    s.cnt[NV] = pn + 1
    return pn


@njit(cache=True, _nrt=False)
def _insert_as(s, t, r, c, pn):
    """Place vertex id ``pn`` (a free or detached slot) at grid point (r, c) inside triangle t.

    Returns pn, or -1 (already a vertex) / -2 (not in t) without changing anything.
    """
    tv, vr, vc = s.tv, s.vr, s.vc
    W = s.z.shape[1]
    if s.vmap[r * W + c] >= 0:
        return -1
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
    vr[pn] = r
    vc[pn] = c
    s.vz[pn] = s.z[r, c]
    s.vmap[r * W + c] = pn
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


@njit(cache=True, _nrt=False, inline="always")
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


# --------------------------------------------------------------------------- removal


@njit(cache=True, _nrt=False)
def _star(s, v, buf):
    """Half-edges leaving vertex v, counter-clockwise around it, into ``buf``.

    Returns (count, on_hull). For a vertex on the hull the list starts at the hull edge leaving
    v and the fan is open after the last one.
    """
    he = s.he
    e0 = s.v_edge[v]
    e = e0
    on_hull = False
    while True:  # clockwise to a hull edge, or all the way round
        tw = he[e]
        if tw < 0:
            on_hull = True
            break
        e = tw - tw % 3 + (tw + 1) % 3
        if e == e0:
            break
    start = e
    n = 0
    while True:
        buf[n] = e
        n += 1
        tw = he[e - e % 3 + (e + 2) % 3]  # twin of the edge coming into v
        if tw < 0 or tw == start:
            break
        e = tw
    return n, on_hull


@njit(cache=True, _nrt=False)
def _legalize_any(s):
    """Lawson flips from the stacked half-edges, wherever they are (after a removal)."""
    while s.cnt[STACK_N] > 0:
        s.cnt[STACK_N] -= 1
        a = s.stack[s.cnt[STACK_N]]
        if s.tv[a - a % 3] < 0:
            continue
        b = s.he[a]
        if _flip_if_illegal(s, a):
            a0 = a - a % 3
            b0 = b - b % 3
            _push_edge(s, a0 + 1)
            _push_edge(s, a0 + 2)
            _push_edge(s, b0 + 1)
            _push_edge(s, b0 + 2)


@njit(cache=True, _nrt=False)
def _ear_ok(s, P, k, j, strict):
    """Whether hole vertices j, j+1, j+2 (cyclic) form a clippable ear.

    The ear must turn left; with ``strict`` no other hole vertex may lie strictly inside its
    circumcircle (the Delaunay criterion), otherwise none may lie in the closed triangle.
    """
    vr, vc = s.vr, s.vc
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
            if _incircle_v(s, a, b, c, q) > 0:
                return False
        elif (
            _orient(ax, ay, bx, by, qx, qy) >= 0
            and _orient(bx, by, cx, cy, qx, qy) >= 0
            and _orient(cx, cy, ax, ay, qx, qy) >= 0
        ):
            return False
    return True


@njit(cache=True, _nrt=False)
def _remove_geom(s, v):
    """Detach vertex v and fill the hole of its star with Delaunay triangles.

    Frees v's grid cell and leaves slot v unused (its id is not recycled here). Does not
    re-rasterise. Returns a triangle next to the hole (a start for point location), or -1 if v
    is a strict corner of the hull, -2 if v is fixed or not attached.
    """
    if s.vfix[v] or s.v_edge[v] < 0:
        return -2
    tv, he, vr, vc = s.tv, s.he, s.vr, s.vc
    cap = s.ring.shape[0] // 4
    buf = s.ring[:cap]
    P = s.ring[cap : 2 * cap]
    E = s.ring[2 * cap : 3 * cap]
    slots = s.ring[3 * cap :]
    n, on_hull = _star(s, v, buf)
    for i in range(n):
        e = buf[i]
        b = e - e % 3
        lk = b + (e + 1) % 3  # the star triangle's edge opposite v
        P[i] = tv[lk]
        E[i] = he[lk]
        slots[i] = e // 3
    k = n
    if on_hull:
        e = buf[n - 1]
        last = tv[e - e % 3 + (e + 2) % 3]
        if _orient(vc[last], vr[last], vc[v], vr[v], vc[P[0]], vr[P[0]]) != 0:
            return -1
        P[n] = last
        E[n] = -1  # the two hull edges through v merge into one
        k = n + 1
    for i in range(n):
        t = slots[i]
        _unaccount(s, t)
        tv[3 * t] = -1
    s.v_edge[v] = -1
    s.vmap[vr[v] * s.z.shape[1] + vc[v]] = -1
    used = 0
    while k > 3:
        j = -1
        for i in range(k):
            if _ear_ok(s, P, k, i, True):
                j = i
                break
        if j < 0:  # cannot happen in exact arithmetic; the flips below repair the choice
            for i in range(k):
                if _ear_ok(s, P, k, i, False):
                    j = i
                    break
        j1 = (j + 1) % k
        j2 = (j + 2) % k
        t = slots[used]
        used += 1
        _set_tri(s, t, P[j], P[j1], P[j2], E[j], E[j1], -1)
        _push_edge(s, 3 * t + 2)
        E[j] = 3 * t + 2  # the hole's new edge P[j] -> P[j2] faces this triangle
        for i in range(j1, k - 1):  # drop hole vertex j1 and its edge
            P[i] = P[i + 1]
            E[i] = E[i + 1]
        k -= 1
    t = slots[used]
    used += 1
    _set_tri(s, t, P[0], P[1], P[2], E[0], E[1], E[2])
    for i in range(used, n):
        s.free[s.cnt[FREE_N]] = slots[i]
        s.cnt[FREE_N] += 1
    _legalize_any(s)
    return s.v_edge[P[0]] // 3


@njit(cache=True, _nrt=False)
def _relabel(s, u, v):
    """Give vertex u the id v (slot v is detached): copy its data and rename it in its star."""
    cap = s.ring.shape[0] // 4
    buf = s.ring[:cap]
    n, _ = _star(s, u, buf)
    for i in range(n):
        s.tv[buf[i]] = v
    s.vr[v] = s.vr[u]
    s.vc[v] = s.vc[u]
    s.vz[v] = s.vz[u]
    s.vfix[v] = s.vfix[u]
    s.v_edge[v] = s.v_edge[u]
    s.vmap[s.vr[v] * s.z.shape[1] + s.vc[v]] = v
    s.v_edge[u] = -1
    s.vfix[u] = 0


# --------------------------------------------------------------------------- rasterisation


@njit(cache=True, _nrt=False)
def _edge_walk(xa, ya, xb, yb, inc, y):
    """Start an edge's column bound at row y, to be stepped row by row without dividing.

    The bound is ``xa + q`` (an upper bound, kind 1, dy > 0) or ``xa - q`` (a lower bound,
    kind -1, dy < 0) with ``q = floor(k / m)``, ``k = (xb - xa)(y - ya) - (0 if inc else 1)``,
    ``m = |dy|``, as :func:`_edge_bound` computes it; a horizontal edge (kind 0) keeps ``q = k``
    and empties the row when k < 0. Returns (kind, q, rem, m, qs, rs): k grows by xb - xa a
    row, so q grows by qs and the remainder by rs (carrying at m).
    """
    k = (xb - xa) * (y - ya)
    if not inc:
        k -= 1
    dy = yb - ya
    dxe = xb - xa
    if dy == 0:
        return 0, k, 0, 1, dxe, 0
    m = dy if dy > 0 else -dy
    q = k // m
    qs = dxe // m
    return (1 if dy > 0 else -1), q, k - q * m, m, qs, dxe - qs * m


@njit(cache=True, _nrt=False)
def _raster(s, t):
    """Per-triangle SSE, owned point count, candidate and priority of triangle t; re-queue it.

    Rows are spanned like :func:`_row_span`, but each edge's bound is stepped from row to row
    with integer carries (:func:`_edge_walk`) instead of three divisions per row.
    """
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
    ka, qa, ra, ma, sa, ta = _edge_walk(x0, y0, x1, y1, i0, ylo)
    kb, qb, rb, mb, sb, tb = _edge_walk(x1, y1, x2, y2, i1, ylo)
    kc, qc, rc, mc, sc, tc = _edge_walk(x2, y2, x0, y0, i2, ylo)
    best = -1.0
    br = -1
    bc = -1
    ssum = 0.0
    npts = 0
    for y in range(ylo, yhi + 1):
        lo = 0
        hi = W - 1
        if ka == 1:
            hi = min(hi, x0 + qa)
        elif ka == -1:
            lo = max(lo, x0 - qa)
        elif qa < 0:
            hi = -1
        if kb == 1:
            hi = min(hi, x1 + qb)
        elif kb == -1:
            lo = max(lo, x1 - qb)
        elif qb < 0:
            hi = -1
        if kc == 1:
            hi = min(hi, x2 + qc)
        elif kc == -1:
            lo = max(lo, x2 - qc)
        elif qc < 0:
            hi = -1
        qa += sa
        ra += ta
        if ra >= ma:
            ra -= ma
            qa += 1
        qb += sb
        rb += tb
        if rb >= mb:
            rb -= mb
            qb += 1
        qc += sc
        rc += tc
        if rc >= mc:
            rc -= mc
            qc += 1
        if lo > hi:
            continue
        base = z0 + gy * (y - y0)
        if y == y0 or y == y1 or y == y2:
            for x in range(lo, hi + 1):
                if not valid[y, x]:
                    continue
                if (x == x0 and y == y0) or (x == x1 and y == y1) or (x == x2 and y == y2):
                    continue
                d = z[y, x] - (base + gx * (x - x0))
                ssum += d * d
                npts += 1
                ad = abs(d)
                if ad > best:
                    best = ad
                    br = y
                    bc = x
        else:
            for x in range(lo, hi + 1):
                if not valid[y, x]:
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
    s.tot[1] += ssum
    s.cand_r[t] = br
    s.cand_c[t] = bc
    s.t_err[t] = best
    s.t_key[t] = key
    if npts > 0:
        _h_push(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
        if s.epos.shape[0] > 0:
            _h_push(s.eheap, s.epos, s.t_err, s.cnt, EHEAP_N, t)


@njit(cache=True, _nrt=False)
def _flush(s):
    """Re-rasterise every triangle the last operations changed."""
    for i in range(s.cnt[PEND_N]):
        t = s.pending[i]
        s.dirty[t] = 0
        if s.tv[3 * t] >= 0:
            _raster(s, t)
    s.cnt[PEND_N] = 0


# --------------------------------------------------------------------------- public kernels


@njit(cache=True, _nrt=False)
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


@njit(cache=True, _nrt=False)
def add_vertex_raw(s, r, c):
    """Append a vertex without triangulating it (only to set up the hull polygon)."""
    v = s.cnt[NV]
    s.cnt[NV] = v + 1
    s.vr[v] = r
    s.vc[v] = c
    s.vz[v] = s.z[r, c]
    s.vmap[r * s.z.shape[1] + c] = v
    return v


@njit(cache=True, _nrt=False)
def insert_points(s, rows, cols):
    """Insert grid points one by one (point location by walking), then rasterise once.

    Returns the number inserted; stops at the first point that is a duplicate or outside the
    hull and returns its negated index minus one.
    """
    t = s.v_edge[0] // 3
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


@njit(cache=True, _nrt=False)
def insert_at(s, r, c):
    """Insert one grid point anywhere in the hull and update SSE / candidates. Returns vertex id
    or a negative code (see :func:`_insert_geom`; -4 outside the hull)."""
    t = _locate(s, r, c, s.v_edge[0] // 3)
    if t < 0:
        return -4
    v = _insert_geom(s, t, r, c)
    _flush(s)
    return v


@njit(cache=True, _nrt=False)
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


@njit(cache=True, _nrt=False)
def remove_vertex(s, v):
    """Remove vertex v for good and re-rasterise the hole; the last vertex takes id v.

    Returns 0, or -1 (a strict hull corner) / -2 (fixed or detached) with nothing changed.
    ``s.tot[1]`` holds the exact change of the total.
    """
    s.tot[1] = 0.0
    t = _remove_geom(s, v)
    if t < 0:
        return t
    last = s.cnt[NV] - 1
    if last != v:
        _relabel(s, last, v)
    s.cnt[NV] = last
    _flush(s)
    return 0


@njit(cache=True, _nrt=False)
def _move_geom(s, v, r, c):
    """Remove v and insert it again at (r, c) under the same id; no re-rasterisation.

    Returns 0, or a negative code with the mesh unchanged: -1 (r, c) is a vertex, -2 v is
    fixed, -3 v is a strict hull corner, -4 (r, c) is outside the hull or a no-data cell.
    """
    W = s.z.shape[1]
    if not s.valid[r, c]:
        return -4
    if s.vmap[r * W + c] >= 0:
        return -1
    r0 = s.vr[v]
    c0 = s.vc[v]
    t = _remove_geom(s, v)
    if t == -1:
        return -3
    if t < 0:
        return -2
    t1 = _locate(s, r, c, t)
    if t1 < 0:  # outside the hull: put it back where it was
        _insert_as(s, _locate(s, r0, c0, t), r0, c0, v)
        return -4
    t = t1
    _insert_as(s, t, r, c, v)
    return 0


@njit(cache=True, _nrt=False)
def move_vertex(s, v, r, c):
    """Move vertex v to grid point (r, c) (remove + insert, same id) and re-rasterise.

    Returns 0 or a negative code (see :func:`_move_geom`); ``s.tot[1]`` is the exact change of
    the total.
    """
    s.tot[1] = 0.0
    code = _move_geom(s, v, r, c)
    _flush(s)
    return code


# --------------------------------------------------------------------------- local search
# Kernels for optimizers on a canonical TIN, where moving a vertex back restores the mesh
# exactly, so "try, then undo if not better" is a true trial.


@njit(cache=True, _nrt=False)
def try_move(s, v, r, c, tol):
    """Move v to (r, c) if that lowers the total by more than ``tol``; otherwise undo.

    Returns (status, delta): status 1 kept, 0 tried and undone, < 0 impossible (codes of
    :func:`_move_geom`); delta is the kept change (0 unless kept).
    """
    r0 = s.vr[v]
    c0 = s.vc[v]
    code = move_vertex(s, v, r, c)
    if code < 0:
        return code, 0.0
    d = s.tot[1]
    if d < -tol:
        return 1, d
    move_vertex(s, v, r0, c0)
    return 0, 0.0


@njit(cache=True, _nrt=False)
def relocate_pass(s, order, dr, dc, tol_rel, max_steps, max_trials):
    """Hill-climb each vertex of ``order`` over the offsets (dr, dc), first improvement.

    A vertex keeps stepping (up to ``max_steps`` accepted moves) while an offset improves the
    total by more than ``tol_rel`` of it. Stops after ``max_trials`` trial moves.

    Returns (trials, accepted, delta).
    """
    H, W = s.z.shape
    trials = 0
    acc = 0
    total = 0.0
    for v in order:
        if s.vfix[v]:
            continue
        for _ in range(max_steps):
            improved = False
            for k in range(dr.shape[0]):
                r = s.vr[v] + dr[k]
                c = s.vc[v] + dc[k]
                if r < 0 or r >= H or c < 0 or c >= W:
                    continue
                if not s.valid[r, c] or s.vmap[r * W + c] >= 0:
                    continue
                trials += 1
                st, d = try_move(s, v, r, c, tol_rel * abs(s.tot[0]))
                if st == 1:
                    acc += 1
                    total += d
                    improved = True
                    break
            if not improved or trials >= max_trials:
                break
        if trials >= max_trials:
            break
    return trials, acc, total


@njit(cache=True, _nrt=False)
def _enqueue(queue, inq, qh, v):
    """Append vertex v to the circular queue (``qh = [head, size]``) unless it is queued."""
    if inq[v]:
        return
    n = queue.shape[0]
    queue[(qh[0] + qh[1]) % n] = v
    qh[1] += 1
    inq[v] = 1


@njit(cache=True, _nrt=False)
def _neighbours(s, v, out):
    """The vertices joined to v by an edge, into ``out``; returns their count."""
    cap = s.ring.shape[0] // 4
    buf = s.ring[:cap]
    n, on_hull = _star(s, v, buf)
    for i in range(n):
        e = buf[i]
        out[i] = s.tv[e - e % 3 + (e + 1) % 3]
    if on_hull:
        e = buf[n - 1]
        out[n] = s.tv[e - e % 3 + (e + 2) % 3]
        n += 1
    return n


@njit(cache=True, _nrt=False)
def _relocate_q(s, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, log, logn):
    """:func:`relocate_queue`, also appending each kept move (v, old row, old col) to ``log``
    (shape (k, 3); ``logn[0]`` entries used) while there is room."""
    H, W = s.z.shape
    n = queue.shape[0]
    trials = 0
    acc = 0
    total = 0.0
    while qh[1] > 0 and trials < max_trials:
        v = queue[qh[0]]
        qh[0] = (qh[0] + 1) % n
        qh[1] -= 1
        inq[v] = 0
        if v >= s.cnt[NV] or s.vfix[v]:
            continue
        m = -1
        for k in range(dr.shape[0]):
            r0 = s.vr[v]
            c0 = s.vc[v]
            r = r0 + dr[k]
            c = c0 + dc[k]
            if r < 0 or r >= H or c < 0 or c >= W:
                continue
            if not s.valid[r, c] or s.vmap[r * W + c] >= 0:
                continue
            if logn[0] >= log.shape[0] and log.shape[0] > 0:
                qh[1] = 0  # the log is full: stop, so that everything stays undoable
                return trials, acc, total
            if m < 0:
                m = _neighbours(s, v, nb)
            trials += 1
            st, d = try_move(s, v, r, c, tol_rel * abs(s.tot[0]))
            if st == 1:
                acc += 1
                total += d
                if log.shape[0] > 0:
                    log[logn[0], 0] = v
                    log[logn[0], 1] = r0
                    log[logn[0], 2] = c0
                    logn[0] += 1
                for i in range(m):
                    _enqueue(queue, inq, qh, nb[i])
                m = _neighbours(s, v, nb)
                for i in range(m):
                    _enqueue(queue, inq, qh, nb[i])
                _enqueue(queue, inq, qh, v)
                break
    return trials, acc, total


@njit(cache=True, _nrt=False)
def relocate_queue(s, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, log, logn):
    """Relocation with a work queue ("don't look" bits): a vertex is tried again only after
    a kept move of it or of a neighbour changed the triangles it sees.

    Pops a vertex, tries the offsets (dr, dc) in order and keeps the first move that lowers the
    total by more than ``tol_rel`` of it; then the vertex and its old and new neighbours are
    queued again. ``queue`` (vcap,) i8, ``inq`` (vcap,) u1 and ``qh`` = [head, size] persist
    between calls (the queue is done when ``qh[1] == 0``); ``nb`` (vcap,) i8 is scratch.
    Kept moves are logged as (v, old row, old col) in ``log`` (k, 3) i8 from row ``logn[0]``
    on (pass k = 0 for no log; a full log stops the pass). Stops after ``max_trials`` trials.

    Returns (trials, accepted, delta).
    """
    return _relocate_q(s, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, log, logn)


@njit(cache=True, _nrt=False)
def ils_batch(
    s, kick_v, kick_dr, kick_dc, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, kv, log, logn
):
    """Iterated local search: kick, repair locally, keep only if better, else undo exactly.

    Iteration b moves vertex ``kick_v[b]`` and its first ``k - 1`` neighbours by the offsets
    ``kick_dr[b, j], kick_dc[b, j]`` (k = ``kick_dr.shape[1]``; moves onto taken or invalid
    cells are skipped), then runs queue relocation (offsets dr, dc) from the kicked vertices
    and their neighbours until it converges. If the total did not drop by more than
    ``tol_rel`` of it, every move of the iteration is undone in reverse order, which on a
    canonical TIN restores the mesh exactly. ``log`` (m, 3) i8 (with ``logn`` (1,) i8) bounds
    the moves per iteration; ``kv`` (k,) i8 is scratch. Stops after ``max_trials`` trial moves.

    Returns (iterations, improved, trials, delta).
    """
    H, W = s.z.shape
    trials = 0
    improved = 0
    total = 0.0
    it = 0
    kk = kick_dr.shape[1]
    for b in range(kick_v.shape[0]):
        if trials >= max_trials:
            break
        it += 1
        v0 = kick_v[b]
        if v0 >= s.cnt[NV] or s.vfix[v0]:
            continue
        e0 = s.tot[0]
        logn[0] = 0
        m = _neighbours(s, v0, nb)
        # The kicked vertices: v0 then its neighbours (copied out of nb before it is reused).
        nk = min(kk, m + 1)
        for j in range(nk):
            kv[j] = v0 if j == 0 else nb[j - 1]
        for j in range(nk):
            v = kv[j]
            if s.vfix[v]:
                continue
            r0 = s.vr[v]
            c0 = s.vc[v]
            r = r0 + kick_dr[b, j]
            c = c0 + kick_dc[b, j]
            if r < 0 or r >= H or c < 0 or c >= W:
                continue
            if not s.valid[r, c] or s.vmap[r * W + c] >= 0:
                continue
            mm = _neighbours(s, v, nb)
            if _move_geom(s, v, r, c) < 0:
                continue
            _flush(s)
            trials += 1
            log[logn[0], 0] = v
            log[logn[0], 1] = r0
            log[logn[0], 2] = c0
            logn[0] += 1
            for i in range(mm):
                _enqueue(queue, inq, qh, nb[i])
            mm = _neighbours(s, v, nb)
            for i in range(mm):
                _enqueue(queue, inq, qh, nb[i])
            _enqueue(queue, inq, qh, v)
        tr, _, _ = _relocate_q(
            s, dr, dc, tol_rel, max_trials - trials, queue, inq, qh, nb, log, logn
        )
        trials += tr
        while qh[1] > 0:  # drain what is left (trial budget or log full)
            inq[queue[qh[0]]] = 0
            qh[0] = (qh[0] + 1) % queue.shape[0]
            qh[1] -= 1
        d = s.tot[0] - e0
        if d < -tol_rel * abs(e0):
            improved += 1
            total += d
        else:
            for i in range(logn[0] - 1, -1, -1):
                _move_geom(s, log[i, 0], log[i, 1], log[i, 2])
            _flush(s)
    return it, improved, trials, total


@njit(cache=True, _nrt=False)
def removal_cost(s, v):
    """Exact SSE increase of removing vertex v (removed, measured, put back); inf if it cannot
    be removed. Needs a canonical TIN for the mesh to come back the same."""
    r0 = s.vr[v]
    c0 = s.vc[v]
    s.tot[1] = 0.0
    t = _remove_geom(s, v)
    if t < 0:
        return np.inf
    _flush(s)
    d = s.tot[1]
    _insert_as(s, _locate(s, r0, c0, t), r0, c0, v)
    _flush(s)
    return d


@njit(cache=True, _nrt=False)
def removal_costs(s, ids, out):
    """:func:`removal_cost` of each vertex in ``ids`` into ``out``."""
    for i in range(ids.shape[0]):
        out[i] = removal_cost(s, ids[i])


@njit(cache=True, _nrt=False)
def exchange_pass(s, order, max_fail, tol_rel):
    """Move vertices (cheapest removal first, ``order``) to the candidate of the triangle at
    the top of the heap, while that pays; stop after ``max_fail`` failures.

    Returns (trials, accepted, delta).
    """
    trials = 0
    acc = 0
    fails = 0
    total = 0.0
    for v in order:
        if s.cnt[HEAP_N] == 0 or s.vfix[v]:
            continue
        t = s.heap[0]
        trials += 1
        st, d = try_move(s, v, s.cand_r[t], s.cand_c[t], tol_rel * abs(s.tot[0]))
        if st == 1:
            acc += 1
            total += d
        elif st == 0:
            fails += 1
            if fails >= max_fail:
                break
    return trials, acc, total


@njit(cache=True, _nrt=False)
def apply_moves(s, vs, rs, cs):
    """Move vertex vs[i] to (rs[i], cs[i]) for each i, unconditionally (children of a
    crossover). Returns how many moves failed (target taken / outside)."""
    bad = 0
    for i in range(vs.shape[0]):
        if _move_geom(s, vs[i], rs[i], cs[i]) < 0:
            bad += 1
    _flush(s)
    return bad


@njit(cache=True, _nrt=False)
def set_mode(s, mode):
    """Switch the heap priority (MODE_MAX_ERROR or MODE_SSE) and re-key every triangle.

    The second heap by max error exists only if the state was allocated in MODE_SSE.
    """
    s.cnt[MODE] = mode
    for t in range(s.cnt[NT]):
        if s.hpos[t] >= 0:
            _h_remove(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
        if s.tv[3 * t] < 0 or s.t_npts[t] == 0:
            continue
        s.t_key[t] = s.t_sse[t] if mode == MODE_SSE else s.t_err[t]
        _h_push(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)


@njit(cache=True, _nrt=False)
def hilbert_keys(rows, cols, out):
    """``out[i]``: position of grid point i along a Hilbert curve over a 2^16 x 2^16 square."""
    for i in range(rows.shape[0]):
        x = cols[i]
        y = rows[i]
        d = 0
        q = 1 << 15
        while q > 0:
            rx = 1 if (x & q) > 0 else 0
            ry = 1 if (y & q) > 0 else 0
            d += q * q * ((3 * rx) ^ ry)
            if ry == 0:
                if rx == 1:
                    x = q - 1 - x
                    y = q - 1 - y
                x, y = y, x
            q >>= 1
        out[i] = d


@njit(cache=True, _nrt=False)
def resum(s):
    """Recompute the running total from the per-triangle sums (removes drift)."""
    tot = 0.0
    for t in range(s.cnt[NT]):
        if s.tv[3 * t] >= 0:
            tot += s.t_sse[t]
    s.tot[0] = tot
    return tot


@njit(cache=True, _nrt=False)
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


# --------------------------------------------------------------------------- evaluation only


@njit(cache=True, _nrt=False)
def hull_corners(s, rows, cols, out):
    """Strict corners of the convex hull of grid points, by gift wrapping (O(n h)).

    Also rejects repeated points (marking each cell in ``s.vmap``, then clearing it again).

    Parameters
    ----------
    s : TinState
        An empty state (only its ``vmap`` is used, and left all -1).
    rows, cols : ndarray of shape (n,), int64
    out : ndarray of shape (n + 1,), int64
        Output: indices of the corners, counter-clockwise in (x, y) = (col, row).

    Returns
    -------
    int
        The number of corners; -1 for a repeated point, and < 3 when the points lie on a line.
    """
    n = rows.shape[0]
    W = s.z.shape[1]
    dup = False
    for i in range(n):
        k = rows[i] * W + cols[i]
        if s.vmap[k] == -2:
            dup = True
        s.vmap[k] = -2
    for i in range(n):
        s.vmap[rows[i] * W + cols[i]] = -1
    if dup:
        return -1
    p = 0
    for i in range(1, n):  # the lowest (col, row) is a strict corner
        if cols[i] < cols[p] or (cols[i] == cols[p] and rows[i] < rows[p]):
            p = i
    start = p
    h = 0
    while h < n:
        out[h] = p
        h += 1
        q = (p + 1) % n
        px, py = cols[p], rows[p]
        for i in range(n):
            if i == p:
                continue
            o = _orient(px, py, cols[q], rows[q], cols[i], rows[i])
            if o < 0:
                q = i
            elif o == 0:
                # On the line p -> q: keep the farthest, so only strict corners are kept.
                di = (cols[i] - px) ** 2 + (rows[i] - py) ** 2
                dq = (cols[q] - px) ** 2 + (rows[q] - py) ** 2
                if di > dq:
                    q = i
        p = q
        if p == start:
            break
    return h


@njit(cache=True, _nrt=False)
def _lower_walk(xa, ya, xb, yb, inc, y):
    """:func:`_edge_walk` for one edge, as (q, rem, m, qs, rs) of ``floor(k / m)``.

    The division is done in float64: for |k| < 2^52 and m < 2^26 the quotient of two integers
    that is not an integer is at least 1/m away from one, so rounding never crosses it and the
    floor is exact (cheaper than numba's Python-semantics integer division).
    """
    k = (xb - xa) * (y - ya)
    if not inc:
        k -= 1
    dy = yb - ya
    dxe = xb - xa
    m = dy if dy > 0 else -dy
    q = np.int64(np.floor(k / m))
    qs = np.int64(np.floor(dxe / m))
    return q, k - q * m, m, qs, dxe - qs * m


@njit(cache=True, _nrt=False, inline="always")
def _tri_sse_fast(s, t):
    """Squared residuals of the valid grid points triangle t owns (as :func:`_raster` owns them).

    A lean twin of :func:`_raster` for evaluation only: no candidate, no count, no queue. Each
    row's span comes from at most two upper and two lower edge bounds stepped with integer
    carries; the (at most three) vertex points, which a vertex owns, are cut off the span ends
    (a vertex is an extreme point, so it can only be an end of a row's span).
    """
    z, valid, vr, vc, vz, tv, he = s.z, s.valid, s.vr, s.vc, s.vz, s.tv, s.he
    W = z.shape[1]
    e = 3 * t
    a = tv[e]
    b = tv[e + 1]
    c = tv[e + 2]
    x0, y0 = vc[a], vr[a]
    x1, y1 = vc[b], vr[b]
    x2, y2 = vc[c], vr[c]
    z0, z1, z2 = vz[a], vz[b], vz[c]
    inv = 1.0 / _orient(x0, y0, x1, y1, x2, y2)
    gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
    gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
    ylo = min(y0, min(y1, y2))
    yhi = max(y0, max(y1, y2))
    # A horizontal edge the triangle does not own removes its whole row (the top or bottom).
    if y0 == y1 and not _inclusive(he[e], x1 - x0, 0):
        if y0 == ylo:
            ylo += 1
        else:
            yhi -= 1
    if y1 == y2 and not _inclusive(he[e + 1], x2 - x1, 0):
        if y1 == ylo:
            ylo += 1
        else:
            yhi -= 1
    if y2 == y0 and not _inclusive(he[e + 2], x0 - x2, 0):
        if y2 == ylo:
            ylo += 1
        else:
            yhi -= 1
    # Unused bound slots never bind: upper W - 1 + 0, lower 0 - 0, steps 0.
    ux0 = W - 1
    ux1 = W - 1
    uq0 = uq1 = ur0 = ur1 = us0 = us1 = ut0 = ut1 = 0
    um0 = um1 = 1
    lx0 = lx1 = 0
    lq0 = lq1 = lr0 = lr1 = ls0 = ls1 = lt0 = lt1 = 0
    lm0 = lm1 = 1
    nu = 0
    nl = 0
    for k3 in range(3):
        if k3 == 0:
            xa, ya, xb, yb, o = x0, y0, x1, y1, he[e]
        elif k3 == 1:
            xa, ya, xb, yb, o = x1, y1, x2, y2, he[e + 1]
        else:
            xa, ya, xb, yb, o = x2, y2, x0, y0, he[e + 2]
        dy = yb - ya
        if dy == 0:
            continue
        q, r, m, qs, rs = _lower_walk(xa, ya, xb, yb, _inclusive(o, xb - xa, dy), ylo)
        if dy > 0:  # bound xa + floor(k / m) from above
            if nu == 0:
                ux0, uq0, ur0, um0, us0, ut0 = xa, q, r, m, qs, rs
            else:
                ux1, uq1, ur1, um1, us1, ut1 = xa, q, r, m, qs, rs
            nu += 1
        else:  # bound xa - floor(k / m) from below; kept negated, so it carries downwards
            if nl == 0:
                lx0, lq0, lr0, lm0, ls0, lt0 = xa, -q, -r, m, -qs, -rs
            else:
                lx1, lq1, lr1, lm1, ls1, lt1 = xa, -q, -r, m, -qs, -rs
            nl += 1
    ssum = 0.0
    for y in range(ylo, yhi + 1):
        hi = min(ux0 + uq0, ux1 + uq1)
        lo = max(lx0 + lq0, lx1 + lq1)
        uq0 += us0
        ur0 += ut0
        if ur0 >= um0:
            ur0 -= um0
            uq0 += 1
        uq1 += us1
        ur1 += ut1
        if ur1 >= um1:
            ur1 -= um1
            uq1 += 1
        lq0 += ls0
        lr0 += lt0
        if lr0 <= -lm0:
            lr0 += lm0
            lq0 -= 1
        lq1 += ls1
        lr1 += lt1
        if lr1 <= -lm1:
            lr1 += lm1
            lq1 -= 1
        if lo > hi:
            continue
        if y == y0 or y == y1 or y == y2:
            for _ in range(2):  # twice: two vertices can end one row (a horizontal edge)
                if y == y0:
                    if lo == x0:
                        lo += 1
                    elif hi == x0:
                        hi -= 1
                if y == y1:
                    if lo == x1:
                        lo += 1
                    elif hi == x1:
                        hi -= 1
                if y == y2:
                    if lo == x2:
                        lo += 1
                    elif hi == x2:
                        hi -= 1
            if lo > hi:
                continue
        base = z0 + gy * (y - y0) - gx * x0
        uy = np.uint64(y)  # unsigned indices: no wraparound checks in the pixel loop
        for x in range(np.uint64(lo), np.uint64(hi + 1)):
            if valid[uy, x]:
                d = z[uy, x] - (base + gx * x)
                ssum += d * d
    return ssum


@njit(cache=True, _nrt=False)
def sse_all(s):
    """Eq. (1) of the whole TIN, triangle by triangle with :func:`_tri_sse_fast` (in order)."""
    total = 0.0
    for t in range(s.cnt[NT]):
        if s.tv[3 * t] >= 0:
            total += _tri_sse_fast(s, t)
    return total


def build_delaunay(surface, vertices_rc):
    """The Delaunay triangulation of grid points in an evaluation-only state (MODE_GEOM).

    The same incremental build as :class:`Tin` (exact integer predicates, hull corners first,
    then Hilbert order; cocircular ties keep the current diagonal), without per-triangle
    accounting, heap or candidates.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : array_like of shape (n, 2), int
        Distinct valid (row, col) grid points, not all on one line.

    Returns
    -------
    state : TinState
        Vertex ``i`` of the state is input point ``order[i]``; rasterise with :func:`sse_all`.
    order : ndarray of shape (n,), int64
    """
    from .exceptions import ParameterError

    pts = np.asarray(vertices_rc)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
        raise ParameterError(f"vertices_rc: must have shape (n >= 3, 2), got {pts.shape}")
    pts = pts.astype(np.int64)
    rows = np.ascontiguousarray(pts[:, 0])
    cols = np.ascontiguousarray(pts[:, 1])
    H, W = surface.shape
    if rows.min() < 0 or rows.max() >= H or cols.min() < 0 or cols.max() >= W:
        raise ParameterError("vertices_rc: points outside the grid")
    if not surface.valid[rows, cols].all():
        raise ParameterError("vertices_rc: points on no-data cells")
    n = len(pts)
    s = allocate(surface.z, surface.valid, n, MODE_GEOM, False)
    corners = np.empty(n + 1, np.int64)
    h = hull_corners(s, rows, cols, corners)
    if h < 0:
        raise ParameterError("vertices_rc: repeated grid points")
    if h < 3:
        raise ParameterError("vertices_rc: the points lie on one line")
    hull = corners[:h]
    keys = np.empty(n, np.int64)
    hilbert_keys(rows, cols, keys)
    keys[hull] = -1  # the corners sort first, and are dropped: they go in hull order
    order = np.concatenate((hull, np.argsort(keys, kind="stable")[h:]))
    r_in = rows[order]
    c_in = cols[order]
    for i in range(h):
        add_vertex_raw(s, r_in[i], c_in[i])
    init_fan(s, np.arange(h, dtype=np.int64))
    if insert_points(s, r_in[h:], c_in[h:]) < 0:  # cannot happen: distinct, inside the hull
        raise RuntimeError("build_delaunay: the incremental build failed")
    return s, order


def state_triangles(s) -> np.ndarray:
    """(m, 3) int64 live triangles of a state, as vertex ids, counter-clockwise in (col, row)."""
    nt = int(s.cnt[NT])
    tris = s.tv[: 3 * nt].reshape(nt, 3)
    return tris[tris[:, 0] >= 0].copy()


def evaluate_points(surface, vertices_rc, return_triangles=False):
    """Eq. (1) of the Delaunay triangulation of grid points, built and measured in one go.

    The evaluation-only path of the engine (:func:`build_delaunay`, then :func:`sse_all`, one
    lean rasterisation of every triangle; single-threaded). Each valid grid point in the convex
    hull counts once (a vertex owns its own point, whose error is zero).

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : array_like of shape (n, 2), int
        Distinct valid (row, col) grid points, not all on one line.
    return_triangles : bool
        Also return the triangulation.

    Returns
    -------
    sse : float
    triangles : ndarray of shape (m, 3), int64
        Only with ``return_triangles``: indices into ``vertices_rc``, counter-clockwise in
        (col, row); ``surfopt.evaluate(surface, vertices_rc, triangles).sse`` is ``sse``.
    """
    s, order = build_delaunay(surface, vertices_rc)
    sse = float(sse_all(s))
    if not return_triangles:
        return sse
    return sse, order[state_triangles(s)]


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
    fixed : array_like of shape (j, 2), int, optional
        Points among ``points_rc`` that :meth:`remove` and :meth:`move` must refuse (the strict
        corners of the hull are refused in any case).
    canonical : bool
        Break cocircular ties by a fixed perturbation, so the mesh depends only on the vertex
        set (optimizers); the default keeps the current diagonal, as greedy insertion does.

    Examples
    --------
    >>> import numpy as np
    >>> from surfopt.grid import GridSurface
    >>> s = GridSurface.from_array(np.add.outer(np.arange(5.0) ** 2, np.arange(6.0)))
    >>> tin = Tin(s, [[0, 0], [0, 5], [4, 0], [4, 5]], capacity=10)
    >>> tin.n_vertices, tin.n_triangles
    (4, 2)
    """

    def __init__(
        self, surface, points_rc, capacity=None, variant="max_error", fixed=None, canonical=False
    ):
        from scipy.spatial import ConvexHull, QhullError

        from .exceptions import ParameterError

        pts = np.asarray(points_rc, dtype=np.int64).reshape(-1, 2)
        if len(pts) < 3:
            raise ParameterError("points_rc: at least 3 points are needed")
        H, W = surface.shape
        if pts.min() < 0 or pts[:, 0].max() >= H or pts[:, 1].max() >= W:
            raise ParameterError("points_rc: points outside the grid")
        if len(np.unique(pts[:, 0] * W + pts[:, 1])) != len(pts):
            raise ParameterError("points_rc: repeated grid points")
        if not surface.valid[pts[:, 0], pts[:, 1]].all():
            raise ParameterError("points_rc: points on no-data cells")
        if variant not in ("max_error", "sse"):
            raise ParameterError(f"variant: must be 'max_error' or 'sse', got {variant!r}")
        capacity = len(pts) if capacity is None else max(int(capacity), len(pts))
        self.surface = surface
        self.variant = variant
        mode = MODE_SSE if variant == "sse" else MODE_MAX_ERROR
        self.state = s = allocate(surface.z, surface.valid, capacity, mode, canonical)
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
        rest = np.ones(len(pts), bool)
        rest[hull] = False
        rest = np.flatnonzero(rest)
        # Along a Hilbert curve: each point lands next to the last one, and the mesh stays
        # well shaped on the way (fewer flips than row-major order); deterministic.
        keys = np.empty(len(rest), np.int64)
        hilbert_keys(pts[rest, 0], pts[rest, 1], keys)
        rest = rest[np.argsort(keys, kind="stable")]
        got = insert_points(s, pts[rest, 0].copy(), pts[rest, 1].copy())
        if got < 0:  # cannot happen for distinct points inside their own hull
            raise RuntimeError(f"TIN build failed at point {pts[rest[-got - 1]]}")
        s.vfix[: len(hull)] = 1
        if fixed is not None:
            f = np.asarray(fixed, dtype=np.int64).reshape(-1, 2)
            ids = s.vmap[f[:, 0] * W + f[:, 1]]
            if (ids < 0).any():
                raise ParameterError("fixed: points that are not among points_rc")
            s.vfix[ids] = 1

    def copy(self) -> Tin:
        """An independent copy (the surface arrays are shared, read-only)."""
        new = object.__new__(Tin)
        new.surface = self.surface
        new.variant = self.variant
        st = self.state
        new.state = TinState(
            *(a if name in ("z", "valid") else a.copy() for name, a in zip(st._fields, st))
        )
        return new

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

    def vertex_at(self, r: int, c: int) -> int:
        """Vertex id at grid point (r, c), or -1."""
        return int(self.state.vmap[int(r) * self.surface.shape[1] + int(c)])

    def is_fixed(self) -> np.ndarray:
        """(n,) bool: vertices :meth:`remove` and :meth:`move` refuse."""
        s = self.state
        return s.vfix[: s.cnt[NV]].astype(bool)

    @property
    def last_delta(self) -> float:
        """Exact change of the total SSE made by the last :meth:`remove` or :meth:`move`."""
        return float(self.state.tot[1])

    # -- operations
    def remove(self, v: int) -> float:
        """Remove vertex v (the last vertex takes its id); returns the SSE change."""
        from .exceptions import ParameterError

        self._check_vertex(v)
        code = int(remove_vertex(self.state, int(v)))
        if code == -1:
            raise ParameterError(f"vertex {v} is a corner of the hull and cannot be removed")
        if code == -2:
            raise ParameterError(f"vertex {v} is fixed")
        return self.last_delta

    def move(self, v: int, r: int, c: int) -> float:
        """Move vertex v to grid point (r, c), keeping its id; returns the SSE change."""
        from .exceptions import ParameterError

        self._check_vertex(v)
        if not (0 <= r < self.surface.shape[0] and 0 <= c < self.surface.shape[1]):
            raise ParameterError(f"point ({r}, {c}) is outside the grid")
        code = int(move_vertex(self.state, int(v), int(r), int(c)))
        why = {
            -1: f"point ({r}, {c}) is already a vertex",
            -2: f"vertex {v} is fixed",
            -3: f"vertex {v} is a corner of the hull and cannot move",
            -4: f"point ({r}, {c}) is outside the hull or a no-data cell",
        }
        if code < 0:
            raise ParameterError(why[code])
        return self.last_delta

    def _check_vertex(self, v):
        from .exceptions import ParameterError

        if not (0 <= int(v) < self.n_vertices):
            raise ParameterError(f"vertex {v} does not exist ({self.n_vertices} vertices)")

    def insert(self, r: int, c: int) -> int:
        """Insert grid point (r, c) (any valid point inside the hull); returns its vertex id."""
        from .exceptions import ParameterError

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
