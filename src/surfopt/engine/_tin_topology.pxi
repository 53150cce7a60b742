# Mesh topology: triangle slots, Delaunay insertion with flips, point location, removal, moves.
# Part of _tin.pyx. None of these re-rasterises: changed triangles are queued in `pending` and
# measured by _flush (_tin_ops.pxi). Half-edge ids and triangle ids are >= 0 wherever they are
# divided here, so Python's // and % give what C's would.


cdef inline int64_t _new_tri(TinState s) noexcept nogil:
    cdef int64_t t
    if s.free_n > 0:
        s.free_n -= 1
        return s.free[s.free_n]
    t = s.nt
    s.nt = t + 1
    return t


cdef inline (int64_t, int64_t, int64_t) _sorted3(int64_t a, int64_t b, int64_t c) noexcept nogil:
    cdef int64_t lo = min(a, min(b, c))
    cdef int64_t hi = max(a, max(b, c))
    return lo, a + b + c - lo - hi, hi


cdef inline int64_t _incircle_v(TinState s, int64_t a, int64_t b, int64_t c,
                                int64_t d) noexcept nogil:
    # Only the blind rule flips an exact tie; data ties are left to the tie pass.
    return incircle_ids(s.vr, s.vc, s.tie == TIE_BLIND, a, b, c, d)


cdef void _journal(TinState s, int64_t t) noexcept nogil:
    # Note triangle t's corners and measurements before a trial changes it (see
    # flush_journal); a full journal notes nothing more.
    cdef int64_t k = s.journal_n
    cdef int64_t e, a, b, c
    if k >= s.jint.shape[0]:
        return
    e = 3 * t
    a, b, c = _sorted3(s.tv[e], s.tv[e + 1], s.tv[e + 2])
    s.jint[k, 0] = a
    s.jint[k, 1] = b
    s.jint[k, 2] = c
    s.jint[k, 3] = s.t_npts[t]
    s.jint[k, 4] = s.cand_r[t]
    s.jint[k, 5] = s.cand_c[t]
    s.jflt[k, 0] = s.t_sse[t]
    s.jflt[k, 1] = s.t_err[t]
    s.jflt[k, 2] = s.t_key[t]
    s.journal_n = k + 1


cdef inline void _unaccount(TinState s, int64_t t) noexcept nogil:
    # Take triangle t out of the heaps and the running total (its content is changing). While
    # a trial keeps a journal, a triangle measured before the trial (live and not yet
    # re-queued) is noted first.
    if s.journal_on and s.dirty[t] == 0 and s.tv[3 * t] >= 0:
        _journal(s, t)
    if s.hpos[t] >= 0:
        _h_remove(s.heap, s.hpos, s.t_key, &s.heap_n, t)
    if s.epos.shape[0] > 0 and s.epos[t] >= 0:
        _h_remove(s.eheap, s.epos, s.t_err, &s.eheap_n, t)
    s.total -= s.t_sse[t]
    s.delta -= s.t_sse[t]
    s.t_sse[t] = 0.0
    s.t_npts[t] = 0
    s.t_err[t] = -1.0


cdef inline void _set_tri(TinState s, int64_t t, int64_t a, int64_t b, int64_t c, int64_t ab,
                          int64_t bc, int64_t ca) noexcept nogil:
    # Write triangle t = (a, b, c) with opposite half-edges ab, bc, ca (-1: hull) and queue
    # it. In MODE_GEOM (an evaluation-only build) nothing is accounted or queued.
    cdef bint geom = s.mode == MODE_GEOM
    cdef int64_t e = 3 * t
    if not geom:
        _unaccount(s, t)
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
        s.pending[s.pend_n] = t
        s.pend_n += 1


cdef inline void _push_edge(TinState s, int64_t e) noexcept nogil:
    s.stack[s.stack_n] = e
    s.stack_n += 1


cdef inline bint _flip_if_illegal(TinState s, int64_t a) noexcept nogil:
    # Flip half-edge a's edge if the opposite vertex is strictly inside the circumcircle. With
    # p0 the vertex opposite a, the new triangles are (p0, p1, pl) and (p1, p0, pr) in the
    # slots of a and its twin. Returns whether it flipped.
    cdef int64_t b = s.he[a]
    cdef int64_t a0, al, ar, p0, pr, pl, b0, bl, br, p1, hal, har, hbl, hbr
    if b < 0:
        return False
    a0 = a - a % 3
    al = a0 + (a + 1) % 3
    ar = a0 + (a + 2) % 3
    p0 = s.tv[ar]
    pr = s.tv[a]
    pl = s.tv[al]
    b0 = b - b % 3
    bl = b0 + (b + 2) % 3
    br = b0 + (b + 1) % 3
    p1 = s.tv[bl]
    if _incircle_v(s, p0, pr, pl, p1) <= 0:
        return False
    hal = s.he[al]
    har = s.he[ar]
    hbl = s.he[bl]
    hbr = s.he[br]
    _set_tri(s, a0 // 3, p0, p1, pl, -1, hbl, hal)
    _set_tri(s, b0 // 3, p1, p0, pr, a0, har, hbr)
    return True


cdef inline void _legalize(TinState s) noexcept nogil:
    # Flip strictly illegal edges until the stack is empty. Every stacked half-edge is opposite
    # the vertex just inserted, so after a flip only the two edges opposite it in the new
    # triangles need checking (a0 + 1 and b0 + 2).
    cdef int64_t a, b
    while s.stack_n > 0:
        s.stack_n -= 1
        a = s.stack[s.stack_n]
        b = s.he[a]
        if _flip_if_illegal(s, a):
            _push_edge(s, a - a % 3 + 1)
            _push_edge(s, b - b % 3 + 2)


cdef void _legalize_all(TinState s) noexcept nogil:
    # Lawson's flip algorithm over every edge: any triangulation -> a Delaunay one.
    cdef bint changed = True
    cdef int64_t e
    while changed:
        changed = False
        for e in range(3 * s.nt):
            if s.tv[e - e % 3] >= 0 and s.he[e] > e and _flip_if_illegal(s, e):
                changed = True


cdef inline void _split_edge(TinState s, int64_t pn, int64_t a) noexcept nogil:
    # Insert vertex pn lying strictly inside half-edge a (of a hull or an interior edge).
    cdef int64_t a0 = a - a % 3
    cdef int64_t al = a0 + (a + 1) % 3
    cdef int64_t ar = a0 + (a + 2) % 3
    cdef int64_t p0 = s.tv[ar]
    cdef int64_t pr = s.tv[a]
    cdef int64_t pl = s.tv[al]
    cdef int64_t hal = s.he[al]
    cdef int64_t har = s.he[ar]
    cdef int64_t b = s.he[a]
    cdef int64_t t1, b0, bl, br, p1, hbl, hbr, t2, t3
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
    p1 = s.tv[bl]
    hbl = s.he[bl]
    hbr = s.he[br]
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


cdef int64_t _insert_as(TinState s, int64_t t, int64_t r, int64_t c, int64_t pn) noexcept nogil:
    # Place vertex id pn (a free or detached slot) at grid point (r, c) inside triangle t.
    # Returns pn, or -1 (already a vertex) / -2 (not in t) without changing anything.
    cdef int64_t W = s.W
    # An evaluation-only state has no vertex map: a repeated point shows as a corner of its
    # triangle below.
    cdef bint has_map = s.vmap.shape[0] > 0
    cdef int64_t e0, p0, p1, p2, o0, o1, o2, h0, h1, h2, t1, t2
    if has_map and s.vmap[r * W + c] >= 0:
        return -1
    e0 = 3 * t
    p0 = s.tv[e0]
    p1 = s.tv[e0 + 1]
    p2 = s.tv[e0 + 2]
    o0 = _orient(s.vc[p0], s.vr[p0], s.vc[p1], s.vr[p1], c, r)
    o1 = _orient(s.vc[p1], s.vr[p1], s.vc[p2], s.vr[p2], c, r)
    o2 = _orient(s.vc[p2], s.vr[p2], s.vc[p0], s.vr[p0], c, r)
    if o0 < 0 or o1 < 0 or o2 < 0:
        return -2
    if (o0 == 0) + (o1 == 0) + (o2 == 0) >= 2:
        return -1
    s.vr[pn] = r
    s.vc[pn] = c
    s.vz[pn] = s.z[r, c]
    if has_map:
        s.vmap[r * W + c] = <int32_t>pn
    if o0 == 0:
        _split_edge(s, pn, e0)
    elif o1 == 0:
        _split_edge(s, pn, e0 + 1)
    elif o2 == 0:
        _split_edge(s, pn, e0 + 2)
    else:
        h0 = s.he[e0]
        h1 = s.he[e0 + 1]
        h2 = s.he[e0 + 2]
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


cdef int64_t _insert_geom(TinState s, int64_t t, int64_t r, int64_t c) noexcept nogil:
    # Add grid point (r, c), known to lie in triangle t, and make the mesh Delaunay again.
    # Returns the new vertex id, -1 if (r, c) is already a vertex, -2 if it is not in t, -3 if
    # the vertex arrays are full.
    cdef int64_t pn = s.nv
    cdef int64_t code
    if pn >= s.vr.shape[0]:
        if s.vmap.shape[0] > 0 and s.vmap[r * s.W + c] >= 0:
            return -1
        return -3
    code = _insert_as(s, t, r, c, pn)
    if code < 0:
        return code
    s.nv = pn + 1
    return pn


cdef inline int64_t _locate(TinState s, int64_t r, int64_t c, int64_t t) noexcept nogil:
    # A triangle containing grid point (r, c) (on its boundary counts), walking from t; -1 if
    # the point is outside the hull.
    cdef int64_t limit = 4 * s.nt + 16
    cdef int64_t it, e, k, a, b, o
    cdef bint moved, inside
    for it in range(limit):
        e = 3 * t
        moved = False
        for k in range(3):
            a = s.tv[e + k]
            b = s.tv[e + (k + 1) % 3]
            if _orient(s.vc[a], s.vr[a], s.vc[b], s.vr[b], c, r) < 0:
                o = s.he[e + k]
                if o < 0:
                    return -1
                t = o // 3
                moved = True
                break
        if not moved:
            return t
    # Walks terminate on Delaunay meshes; this scan only guards against a corrupt state.
    for t in range(s.nt):
        e = 3 * t
        if s.tv[e] < 0:
            continue
        inside = True
        for k in range(3):
            a = s.tv[e + k]
            b = s.tv[e + (k + 1) % 3]
            if _orient(s.vc[a], s.vr[a], s.vc[b], s.vr[b], c, r) < 0:
                inside = False
        if inside:
            return t
    return -1


cdef (int64_t, bint) _star(TinState s, int64_t v) noexcept nogil:
    # Half-edges leaving vertex v, counter-clockwise around it, into the first quarter of
    # s.ring. Returns (count, on_hull). For a vertex on the hull the list starts at the hull
    # edge leaving v and the fan is open after the last one.
    cdef int64_t e0 = s.v_edge[v]
    cdef int64_t e = e0
    cdef int64_t tw, start, n
    cdef bint on_hull = False
    while True:  # clockwise to a hull edge, or all the way round
        tw = s.he[e]
        if tw < 0:
            on_hull = True
            break
        e = tw - tw % 3 + (tw + 1) % 3
        if e == e0:
            break
    start = e
    n = 0
    while True:
        s.ring[n] = e
        n += 1
        tw = s.he[e - e % 3 + (e + 2) % 3]  # twin of the edge coming into v
        if tw < 0 or tw == start:
            break
        e = tw
    return n, on_hull


cdef void _legalize_any(TinState s) noexcept nogil:
    # Lawson flips from the stacked half-edges, wherever they are (after a removal).
    cdef int64_t a, b, a0, b0
    while s.stack_n > 0:
        s.stack_n -= 1
        a = s.stack[s.stack_n]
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


cdef int64_t _remove_geom(TinState s, int64_t v) noexcept nogil:
    # Detach vertex v and fill the hole of its star with Delaunay triangles (ears by
    # pick_ear). Frees v's grid cell and leaves slot v unused. Returns a triangle next to the
    # hole (a start for point location), or -1 if v is a strict corner of the hull, -2 if v
    # is fixed or not attached. The ring's quarters: star, hole polygon P, its outer
    # half-edges E, the star's triangle slots.
    cdef int64_t cap, n, i, e, b, lk, k, last, t, used, j, j1, j2
    cdef int64_t P0, E0, S0
    cdef bint on_hull
    if s.vfix[v] or s.v_edge[v] < 0:
        return -2
    cap = s.ring.shape[0] // 4
    P0 = cap
    E0 = 2 * cap
    S0 = 3 * cap
    n, on_hull = _star(s, v)
    for i in range(n):
        e = s.ring[i]
        b = e - e % 3
        lk = b + (e + 1) % 3  # the star triangle's edge opposite v
        s.ring[P0 + i] = s.tv[lk]
        s.ring[E0 + i] = s.he[lk]
        s.ring[S0 + i] = e // 3
    k = n
    if on_hull:
        e = s.ring[n - 1]
        last = s.tv[e - e % 3 + (e + 2) % 3]
        if _orient(s.vc[last], s.vr[last], s.vc[v], s.vr[v], s.vc[s.ring[P0]],
                   s.vr[s.ring[P0]]) != 0:
            return -1
        s.ring[P0 + n] = last
        s.ring[E0 + n] = -1  # the two hull edges through v merge into one
        k = n + 1
    for i in range(n):
        t = s.ring[S0 + i]
        _unaccount(s, t)
        s.tv[3 * t] = -1
    s.v_edge[v] = -1
    s.vmap[s.vr[v] * s.W + s.vc[v]] = -1
    used = 0
    while k > 3:
        # A non-Delaunay ear (the fallback) cannot happen in exact arithmetic; the flips
        # below would repair the choice.
        j = pick_ear(s.vr, s.vc, s.tie == TIE_BLIND, s.ring[P0:E0], k)
        j1 = (j + 1) % k
        j2 = (j + 2) % k
        t = s.ring[S0 + used]
        used += 1
        _set_tri(s, t, s.ring[P0 + j], s.ring[P0 + j1], s.ring[P0 + j2], s.ring[E0 + j],
                 s.ring[E0 + j1], -1)
        _push_edge(s, 3 * t + 2)
        s.ring[E0 + j] = 3 * t + 2  # the hole's new edge P[j] -> P[j2] faces this triangle
        for i in range(j1, k - 1):  # drop hole vertex j1 and its edge
            s.ring[P0 + i] = s.ring[P0 + i + 1]
            s.ring[E0 + i] = s.ring[E0 + i + 1]
        k -= 1
    t = s.ring[S0 + used]
    used += 1
    _set_tri(s, t, s.ring[P0], s.ring[P0 + 1], s.ring[P0 + 2], s.ring[E0], s.ring[E0 + 1],
             s.ring[E0 + 2])
    for i in range(used, n):
        s.free[s.free_n] = s.ring[S0 + i]
        s.free_n += 1
    _legalize_any(s)
    return s.v_edge[s.ring[P0]] // 3


cdef void _relabel(TinState s, int64_t u, int64_t v) noexcept nogil:
    # Give vertex u the id v (slot v is detached): copy its data and rename it in its star.
    cdef int64_t n, i
    cdef bint on_hull
    n, on_hull = _star(s, u)
    for i in range(n):
        s.tv[s.ring[i]] = v
    s.vr[v] = s.vr[u]
    s.vc[v] = s.vc[u]
    s.vz[v] = s.vz[u]
    s.vfix[v] = s.vfix[u]
    s.v_edge[v] = s.v_edge[u]
    s.vmap[s.vr[v] * s.W + s.vc[v]] = <int32_t>v
    s.v_edge[u] = -1
    s.vfix[u] = 0


cdef bint _move_in_place(TinState s, int64_t v, int64_t r, int64_t c) noexcept nogil:
    # Move interior vertex v to the free cell (r, c) inside its star, then flip to Delaunay:
    # when every triangle of v's star stays counter-clockwise with v at (r, c), the star is
    # still a triangulation, and Lawson flips from its edges give the Delaunay mesh, which with
    # the tie rule is the one removal plus re-insertion gives. Returns whether it moved (False:
    # nothing changed). A one-cell move mostly stays inside the star, and so skips the hole's
    # ears and the point location; when nothing flips, the triangles keep their slots.
    cdef int64_t n, i, e, b, p, q, t, W
    cdef bint on_hull
    if s.vfix[v] or s.v_edge[v] < 0:
        return False
    n, on_hull = _star(s, v)
    if on_hull:
        return False
    for i in range(n):
        e = s.ring[i]
        b = e - e % 3
        p = s.tv[b + (e + 1) % 3]
        q = s.tv[b + (e + 2) % 3]
        if _orient(s.vc[p], s.vr[p], s.vc[q], s.vr[q], c, r) <= 0:
            return False
    W = s.W
    s.vmap[s.vr[v] * W + s.vc[v]] = -1
    s.vmap[r * W + c] = <int32_t>v
    s.vr[v] = r
    s.vc[v] = c
    s.vz[v] = s.z[r, c]
    for i in range(n):
        e = s.ring[i]
        t = e // 3
        _unaccount(s, t)
        if s.dirty[t] == 0:
            s.dirty[t] = 1
            s.pending[s.pend_n] = t
            s.pend_n += 1
        _push_edge(s, e)  # the spoke
        _push_edge(s, t * 3 + (e + 1) % 3)  # the link edge
    _legalize_any(s)
    return True


cdef int64_t _move_geom(TinState s, int64_t v, int64_t r, int64_t c) noexcept nogil:
    # Remove v and insert it again at (r, c) under the same id; no re-rasterisation. Returns 0,
    # or a negative code with the mesh unchanged: -1 (r, c) is a vertex, -2 v is fixed, -3 v
    # is a strict hull corner, -4 (r, c) is outside the hull or a no-data cell.
    cdef int64_t W = s.W
    cdef int64_t r0, c0, t, t1
    if not s.valid[r, c]:
        return -4
    if s.vmap[r * W + c] >= 0:
        return -1
    if s.in_place and _move_in_place(s, v, r, c):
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
