# Ruin-and-recreate kicks for the iterated local search: a large-neighbourhood move on a
# canonical state. Part of _tin.pyx (after _tin_search.pxi, whose kernels it reuses).
#
# One iteration: the k movable vertices nearest (in the mesh's edge graph) to a seed vertex are
# removed together ("ruin"), then the same k ids are inserted back one by one, each at the worst
# point of the largest-SSE triangle of the hole ("recreate": greedy insertion restricted to the
# region); queue relocation repairs the region, and the iteration is kept only if the total
# dropped, otherwise undone exactly (the repair's moves in reverse, then the k vertices removed
# and put back where they were: the canonical mesh is a function of the vertex set).


cdef int64_t _rr_region(TinState s, int64_t v0, int64_t k, int64_t[::1] bfs,
                        uint8_t[::1] mark, int64_t[::1] nb) noexcept nogil:
    # Breadth-first from v0 over the edges: the first k movable vertices met, into bfs[:k]
    # (bfs is also the search frontier; fixed vertices are passed through, not taken).
    # Returns how many were taken. mark is all 0 on entry and on exit.
    cdef int64_t head = 0
    cdef int64_t tail = 0
    cdef int64_t took = 0
    cdef int64_t cap = bfs.shape[0]
    cdef int64_t v, m, i, u, j
    # bfs is the frontier; each vertex taken is swapped to the front (bfs[:took]).
    bfs[tail] = v0
    tail += 1
    mark[v0] = 1
    while head < tail and took < k:
        v = bfs[head]
        head += 1
        if not s.vfix[v]:
            bfs[head - 1] = bfs[took]
            bfs[took] = v
            took += 1
        if took >= k:
            break
        m = _neighbours(s, v, nb)
        for i in range(m):
            u = nb[i]
            if mark[u] or tail >= cap:
                continue
            mark[u] = 1
            bfs[tail] = u
            tail += 1
    for j in range(tail):
        mark[bfs[j]] = 0
    return took


cdef inline void _rr_note_pending(TinState s, int64_t[::1] tl, int64_t* tn) noexcept nogil:
    # Append the triangles waiting for rasterisation (the ones the last operations made) to
    # the region's triangle list tl (tn[0] used), while it has room.
    cdef int64_t i
    for i in range(s.pend_n):
        if tn[0] >= tl.shape[0]:
            return
        tl[tn[0]] = s.pending[i]
        tn[0] += 1


cdef int64_t _rr_pick(TinState s, int64_t[::1] tl, int64_t tn, int64_t rule) noexcept nogil:
    # The live triangle of tl[:tn] with points to give and the largest key (rule 0: SSE,
    # 1: largest abs error); -1 if none.
    cdef int64_t best = -1
    cdef double bk = -1.0
    cdef double key
    cdef int64_t i, t
    for i in range(tn):
        t = tl[i]
        if s.tv[3 * t] < 0 or s.t_npts[t] <= 0:
            continue
        key = s.t_sse[t] if rule == 0 else s.t_err[t]
        if key > bk:
            bk = key
            best = t
    return best


cdef int64_t _rr_pick_all(TinState s, int64_t rule) noexcept nogil:
    # _rr_pick over every triangle (a fallback when the region's list has no candidate).
    cdef int64_t best = -1
    cdef double bk = -1.0
    cdef double key
    cdef int64_t t
    for t in range(s.nt):
        if s.tv[3 * t] < 0 or s.t_npts[t] <= 0:
            continue
        key = s.t_sse[t] if rule == 0 else s.t_err[t]
        if key > bk:
            bk = key
            best = t
    return best


cdef int64_t _rr_place(TinState s, int64_t t, int64_t v) noexcept nogil:
    # Insert detached id v at the candidate point of triangle t; returns the triangle the
    # insertion started from, or -1 if it failed (nothing changed).
    cdef int64_t r = s.cand_r[t]
    cdef int64_t c = s.cand_c[t]
    cdef int64_t t1
    if _insert_as(s, t, r, c, v) >= 0:
        return t
    t1 = _locate(s, r, c, t)
    if t1 < 0 or _insert_as(s, t1, r, c, v) < 0:
        return -1
    return t1


cdef int64_t _rr_thin(TinState s, int64_t[::1] ids, int64_t m, int64_t extra,
                     int64_t nv0) noexcept nogil:
    # Of the m region vertices ids[:m] (ids >= nv0 are extra slots), remove the one whose
    # removal costs least, extra times; then give the survivors with ids >= nv0 the freed
    # slots below nv0, so that the ids are 0 .. nv0-1 again. Returns the trials spent.
    cdef int64_t trials = 0
    cdef int64_t j, i, v, bj, nfree, u
    cdef double cost, bc
    for j in range(extra):
        bj = -1
        bc = INFINITY
        for i in range(m):
            trials += 1
            cost = _removal_cost(s, ids[i])
            if cost < bc:
                bc = cost
                bj = i
        if bj < 0:
            break
        _remove_geom(s, ids[bj])
        _flush(s)
        v = ids[bj]  # the removed one goes after the survivors
        ids[bj] = ids[m - 1]
        ids[m - 1] = v
        m -= 1
    # ids[m:] are the removed slots; pair those below nv0 with survivors at or above it.
    nfree = m
    for i in range(m):
        u = ids[i]
        if u < nv0:
            continue
        while nfree < ids.shape[0] and ids[nfree] >= nv0:
            nfree += 1
        _relabel(s, u, ids[nfree])
        ids[i] = ids[nfree]
        nfree += 1
    s.nv = nv0
    return trials


cdef (int64_t, int64_t) _ruin_recreate(TinState s, int64_t v0, int64_t k, int64_t rule,
                                       int64_t[::1] rv, int64_t[:, ::1] old, int64_t[::1] tl,
                                       uint8_t[::1] mark, int64_t[::1] nb) noexcept nogil:
    # Ruin the region of k vertices around v0 and recreate it (see the file's head). The ids
    # and old cells go to old (for the undo). Rule 2 inserts up to twice as many points (into
    # spare slots past nv) and thins them back by removal cost. Returns (vertices moved,
    # trials spent), or (0, 0) if nothing could be removed.
    cdef int64_t took, i, v, t, got, tstart, tn, t1, extra, nv0, m, trials
    took = _rr_region(s, v0, k, tl, mark, nb)
    got = 0
    tstart = -1
    for i in range(took):
        rv[i] = tl[i]
    for i in range(took):
        v = rv[i]
        old[got, 0] = v
        old[got, 1] = s.vr[v]
        old[got, 2] = s.vc[v]
        t = _remove_geom(s, v)
        if t < 0:
            continue  # a strict hull corner: it stays
        tstart = t
        got += 1
    if got == 0:
        return 0, 0
    nv0 = s.nv
    extra = 0
    if rule == 2:
        extra = min(got, s.vr.shape[0] - nv0, rv.shape[0] - got)
    tn = 0
    _rr_note_pending(s, tl, &tn)
    _flush(s)
    m = 0
    for i in range(got + extra):
        v = old[i, 0] if i < got else nv0 + i - got
        t = _rr_pick(s, tl, tn, 0 if rule == 2 else rule)
        if t < 0:
            t = _rr_pick_all(s, 0 if rule == 2 else rule)
        t1 = -1 if t < 0 else _rr_place(s, t, v)
        if t1 < 0:
            if i >= got:
                break  # no room for an extra point
            # no candidate anywhere (cannot happen below the valid points' count)
            t1 = _locate(s, old[i, 1], old[i, 2], tstart)
            _insert_as(s, t1, old[i, 1], old[i, 2], v)
        if i >= got:
            s.vfix[v] = 0
            s.nv = v + 1
        rv[m] = v
        m += 1
        tstart = t1
        _rr_note_pending(s, tl, &tn)
        _flush(s)
    trials = m
    if m > got:
        trials += _rr_thin(s, rv[:m], m, m - got, nv0)
    return got, trials


cdef void _rr_undo(TinState s, int64_t[:, ::1] old, int64_t got) noexcept nogil:
    # Put the vertices old[:got, 0] back at their cells old[:got, 1:3] (all removed first: a
    # recreated vertex may sit on another one's old cell).
    cdef int64_t i, t, tstart
    tstart = -1
    for i in range(got):
        t = _remove_geom(s, old[i, 0])
        if t >= 0:
            tstart = t
    for i in range(got):
        t = _locate(s, old[i, 1], old[i, 2], tstart)
        _insert_as(s, t, old[i, 1], old[i, 2], old[i, 0])
        tstart = t
    _flush(s)


@cython.cdivision(True)
cdef (int64_t, int64_t, int64_t, double) _ils_ruin(
        TinState s, const int64_t[::1] seeds, const int64_t[::1] sizes, int64_t rule,
        const int64_t[::1] dr, const int64_t[::1] dc, double tol_rel, double slack,
        int64_t max_trials, int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh, int64_t[::1] nb,
        int64_t[:, ::1] log, int64_t[::1] logn, int64_t[::1] rv, int64_t[:, ::1] old,
        int64_t[::1] tl, uint8_t[::1] mark, double[::1] kstat) noexcept nogil:
    cdef int64_t trials = 0
    cdef int64_t improved = 0
    cdef double total = 0.0
    cdef int64_t it = 0
    cdef int64_t b, v0, k, got, i, j, m, tr, acc_, t_start
    cdef double e0, d, tot_
    cdef bint kept
    for b in range(seeds.shape[0]):
        v0 = seeds[b]
        k = min(sizes[b], rv.shape[0])
        if trials + k > max_trials:
            break  # the kick alone could overrun the trial budget
        if v0 >= s.nv or s.vfix[v0]:
            continue
        it += 1
        e0 = s.total
        t_start = trials
        logn[0] = 0
        got, tr = _ruin_recreate(s, v0, k, rule, rv, old, tl, mark, nb)
        if got == 0:
            continue
        trials += tr
        for i in range(got):  # repair: the recreated vertices and their neighbours
            v0 = old[i, 0]
            _enqueue(queue, inq, qh, v0)
            m = _neighbours(s, v0, nb)
            for j in range(m):
                _enqueue(queue, inq, qh, nb[j])
        tr, acc_, tot_ = _relocate_q(s, dr, dc, tol_rel, max_trials - trials, queue, inq, qh,
                                     nb, log, logn)
        trials += tr
        while qh[1] > 0:  # drain what is left (trial budget or log full)
            inq[queue[qh[0]]] = 0
            qh[0] = (qh[0] + 1) % queue.shape[0]
            qh[1] -= 1
        d = s.total - e0
        kept = d < -tol_rel * fabs(e0) + slack
        if kept:
            improved += d < 0
            total += d
        else:
            for i in range(logn[0] - 1, -1, -1):
                _move_geom(s, log[i, 0], log[i, 1], log[i, 2])
            _flush(s)
            _rr_undo(s, old, got)
        if kstat.shape[0] >= 3:
            kstat[0] += 1
            kstat[1] += <double>(trials - t_start)
            if kept and d < 0:
                kstat[2] -= d
    return it, improved, trials, total


# Decimation by exact removal cost: a seed for the search. From a mesh of more vertices than
# wanted, the vertex whose removal raises the total least goes, until n_target are left; its
# neighbours' costs are measured again (a lazy min-heap: an entry whose stamp is not its
# vertex's current one is stale).


cdef inline void _dh_push(double[::1] hk, int64_t[::1] hv, int64_t[::1] hs, int64_t* n,
                          double k, int64_t v, int64_t st) noexcept nogil:
    cdef int64_t i = n[0]
    cdef int64_t p
    if i >= hk.shape[0]:
        return  # full: the vertex keeps no entry (it stays)
    n[0] += 1
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= k:
            break
        hk[i] = hk[p]
        hv[i] = hv[p]
        hs[i] = hs[p]
        i = p
    hk[i] = k
    hv[i] = v
    hs[i] = st


cdef inline void _dh_pop(double[::1] hk, int64_t[::1] hv, int64_t[::1] hs,
                         int64_t* n) noexcept nogil:
    # Drop the top entry (read hk[0], hv[0], hs[0] before).
    cdef int64_t m = n[0] - 1
    cdef double k = hk[m]
    cdef int64_t v = hv[m]
    cdef int64_t st = hs[m]
    cdef int64_t i = 0
    cdef int64_t c
    n[0] = m
    while True:
        c = 2 * i + 1
        if c >= m:
            break
        if c + 1 < m and hk[c + 1] < hk[c]:
            c += 1
        if hk[c] >= k:
            break
        hk[i] = hk[c]
        hv[i] = hv[c]
        hs[i] = hs[c]
        i = c
    if m > 0:
        hk[i] = k
        hv[i] = v
        hs[i] = st


cdef (int64_t, int64_t) _decimate(TinState s, int64_t n_target, double[::1] hk,
                                  int64_t[::1] hv, int64_t[::1] hs, int64_t[::1] stamp,
                                  int64_t[::1] nb) noexcept nogil:
    # Returns (vertices left, removal costs measured). Removed vertices are detached slots
    # (v_edge < 0); the ids of the others do not change.
    cdef int64_t hn = 0
    cdef int64_t live = 0
    cdef int64_t evals = 0
    cdef int64_t v, u, st, m, i
    cdef double cost
    for v in range(s.nv):
        stamp[v] = 0
        if s.v_edge[v] < 0:
            continue
        live += 1
        if s.vfix[v]:
            continue
        cost = _removal_cost(s, v)
        evals += 1
        if cost < INFINITY:
            _dh_push(hk, hv, hs, &hn, cost, v, 0)
    while live > n_target and hn > 0:
        v = hv[0]
        st = hs[0]
        _dh_pop(hk, hv, hs, &hn)
        if st != stamp[v] or s.v_edge[v] < 0:
            continue
        m = _neighbours(s, v, nb)
        if _remove_geom(s, v) < 0:
            continue
        _flush(s)
        live -= 1
        for i in range(m):
            u = nb[i]
            if s.vfix[u] or s.v_edge[u] < 0:
                continue
            stamp[u] += 1
            cost = _removal_cost(s, u)
            evals += 1
            if cost < INFINITY:
                _dh_push(hk, hv, hs, &hn, cost, u, stamp[u])
    return live, evals
