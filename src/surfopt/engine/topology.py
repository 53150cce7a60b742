"""Mesh topology: triangle slots, Delaunay insertion with flips, point location, removal.

None of these re-rasterises: changed triangles are queued in ``pending`` and measured by
:func:`surfopt.engine.ops.flush`.
"""

from __future__ import annotations

from numba import njit

from .heap import _h_remove
from .predicates import _incircle_v, _orient, pick_ear
from .state import (
    EHEAP_N,
    FREE_N,
    HEAP_N,
    IN_PLACE,
    JOURNAL,
    JOURNAL_ON,
    MODE,
    MODE_GEOM,
    NT,
    NV,
    PEND_N,
    STACK_N,
    TIE,
)  # fmt: skip


@njit(cache=True, _nrt=False, inline="always")
def _new_tri(s):
    if s.cnt[FREE_N] > 0:
        s.cnt[FREE_N] -= 1
        return s.free[s.cnt[FREE_N]]
    t = s.cnt[NT]
    s.cnt[NT] = t + 1
    return t


@njit(cache=True, _nrt=False, inline="always")
def _sorted3(a, b, c):
    """a, b, c in increasing order."""
    lo = min(a, min(b, c))
    hi = max(a, max(b, c))
    return lo, a + b + c - lo - hi, hi


@njit(cache=True, _nrt=False)
def _journal(s, t):
    """Note triangle t's corners and measurements before a trial changes it (see
    :func:`surfopt.engine.ops.flush_journal`); a full journal notes nothing more."""
    k = s.cnt[JOURNAL]
    if k >= s.jint.shape[0]:
        return
    e = 3 * t
    a, b, c = _sorted3(s.tv[e], s.tv[e + 1], s.tv[e + 2])
    ji = s.jint[k]
    ji[0] = a
    ji[1] = b
    ji[2] = c
    ji[3] = s.t_npts[t]
    ji[4] = s.cand_r[t]
    ji[5] = s.cand_c[t]
    jf = s.jflt[k]
    jf[0] = s.t_sse[t]
    jf[1] = s.t_err[t]
    jf[2] = s.t_key[t]
    s.cnt[JOURNAL] = k + 1


@njit(cache=True, _nrt=False, inline="always")
def _unaccount(s, t):
    """Take triangle t out of the heaps and the running total (its content is changing).

    While a trial keeps a journal (``cnt[JOURNAL_ON]``), a triangle measured before the trial
    (live and not yet re-queued) is noted first."""
    if s.cnt[JOURNAL_ON] and s.dirty[t] == 0 and s.tv[3 * t] >= 0:
        _journal(s, t)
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
def _around(tv, a):
    """Half-edge a's triangle: its first slot a0, the next two half-edges al, ar, and the
    vertices p0 opposite a, pr where a starts, pl where it ends."""
    a0 = a - a % 3
    al = a0 + (a + 1) % 3
    ar = a0 + (a + 2) % 3
    return a0, al, ar, tv[ar], tv[a], tv[al]


@njit(cache=True, _nrt=False, inline="always")
def star_of(s, v):
    """The half-edges leaving v (:func:`_star`) in the first quarter of ``s.ring``:
    (buffer, count, on_hull)."""
    buf = s.ring[: s.ring.shape[0] // 4]
    n, on_hull = _star(s, v, buf)
    return buf, n, on_hull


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
    a0, al, ar, p0, pr, pl = _around(tv, a)
    b0 = b - b % 3
    bl = b0 + (b + 2) % 3
    br = b0 + (b + 1) % 3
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
    a0, al, ar, p0, pr, pl = _around(tv, a)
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
        if s.vmap.shape[0] > 0 and s.vmap[r * s.z.shape[1] + c] >= 0:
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
    # An evaluation-only state has no vertex map (its cells would cost more to fill than the
    # whole build): a repeated point shows as a corner of its triangle below.
    has_map = s.vmap.shape[0] > 0
    if has_map and s.vmap[r * W + c] >= 0:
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
    if has_map:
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
        # A non-Delaunay ear (the fallback) cannot happen in exact arithmetic; the flips
        # below would repair the choice.
        j = pick_ear(s.vr, s.vc, s.cnt[TIE], P, k)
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
    buf, n, _ = star_of(s, u)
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
    if s.cnt[IN_PLACE] and _move_in_place(s, v, r, c):
        return 0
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
def _move_in_place(s, v, r, c):
    """Move interior vertex v to the free cell (r, c) inside its star, then flip to Delaunay:
    when every triangle of v's star stays counter-clockwise with v at (r, c), the star is
    still a triangulation, and Lawson flips from its edges (the only ones that may have
    become illegal) give the Delaunay mesh, which with the tie rule is the one removal plus
    re-insertion gives. Returns whether it moved (False: nothing changed).

    A one-cell move of a local search mostly stays inside the star, and so skips the hole's
    ears and the point location; when nothing flips, the triangles keep their slots."""
    if s.vfix[v] or s.v_edge[v] < 0:
        return False
    buf, n, on_hull = star_of(s, v)
    if on_hull:
        return False
    tv, vr, vc = s.tv, s.vr, s.vc
    for i in range(n):
        e = buf[i]
        b = e - e % 3
        p = tv[b + (e + 1) % 3]
        q = tv[b + (e + 2) % 3]
        if _orient(vc[p], vr[p], vc[q], vr[q], c, r) <= 0:
            return False
    W = s.z.shape[1]
    s.vmap[vr[v] * W + vc[v]] = -1
    s.vmap[r * W + c] = v
    vr[v] = r
    vc[v] = c
    s.vz[v] = s.z[r, c]
    for i in range(n):
        e = buf[i]
        t = e // 3
        _unaccount(s, t)
        if s.dirty[t] == 0:
            s.dirty[t] = 1
            s.pending[s.cnt[PEND_N]] = t
            s.cnt[PEND_N] += 1
        _push_edge(s, e)  # the spoke
        _push_edge(s, t * 3 + (e + 1) % 3)  # the link edge
    _legalize_any(s)
    return True
