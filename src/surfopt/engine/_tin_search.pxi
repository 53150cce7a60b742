# Local-search kernels for optimizers, on a canonical state (where undo is exact): moving a
# vertex back restores the mesh, and so the SSE, exactly, so "try, then undo if not better" is
# a true trial. Part of _tin.pyx. Queue indices are >= 0 and the queue is never empty when
# they are reduced, so Python's % is C's there.


cdef (int64_t, double) _try_move(TinState s, int64_t v, int64_t r, int64_t c,
                                 double tol) noexcept nogil:
    # Move v to (r, c) if that lowers the total by more than tol; otherwise undo. Returns
    # (status, delta): 1 kept, 0 tried and undone, < 0 impossible (_move_geom's codes).
    cdef int64_t r0 = s.vr[v]
    cdef int64_t c0 = s.vc[v]
    cdef int64_t code
    cdef double d
    s.delta = 0.0
    _journal_on(s)
    code = _move_geom(s, v, r, c)
    _journal_off(s)
    _flush(s)
    if code < 0:
        return code, 0.0
    d = s.delta
    if d < -tol:
        return 1, d
    # Moving back restores the mesh (canonical), so the journal has the old measurements.
    _move_geom(s, v, r0, c0)
    _flush_journal(s)
    return 0, 0.0


cdef inline bint _free_cell(TinState s, int64_t r, int64_t c) noexcept nogil:
    # Whether grid point (r, c) is in the grid, valid and not a vertex (a move target).
    if r < 0 or r >= s.H or c < 0 or c >= s.W:
        return False
    return s.valid[r, c] and s.vmap[r * s.W + c] < 0


cdef (int64_t, int64_t, double) _relocate_pass(TinState s, const int64_t[::1] order,
                                               const int64_t[::1] dr, const int64_t[::1] dc,
                                               double tol_rel, int64_t max_steps,
                                               int64_t max_trials) noexcept nogil:
    cdef int64_t trials = 0
    cdef int64_t acc = 0
    cdef double total = 0.0
    cdef int64_t i, v, step, k, r, c, st
    cdef double d
    cdef bint improved
    for i in range(order.shape[0]):
        v = order[i]
        if s.vfix[v]:
            continue
        for step in range(max_steps):
            improved = False
            for k in range(dr.shape[0]):
                r = s.vr[v] + dr[k]
                c = s.vc[v] + dc[k]
                if not _free_cell(s, r, c):
                    continue
                trials += 1
                st, d = _try_move(s, v, r, c, tol_rel * fabs(s.total))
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


@cython.cdivision(True)
cdef inline void _enqueue(int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh,
                          int64_t v) noexcept nogil:
    # Append vertex v to the circular queue (qh = [head, size]) unless it is queued.
    if inq[v]:
        return
    queue[(qh[0] + qh[1]) % queue.shape[0]] = v
    qh[1] += 1
    inq[v] = 1


cdef int64_t _neighbours(TinState s, int64_t v, int64_t[::1] out) noexcept nogil:
    # The vertices joined to v by an edge, into out; returns their count.
    cdef int64_t n, i, e
    cdef bint on_hull
    n, on_hull = _star(s, v)
    for i in range(n):
        e = s.ring[i]
        out[i] = s.tv[e - e % 3 + (e + 1) % 3]
    if on_hull:
        e = s.ring[n - 1]
        out[n] = s.tv[e - e % 3 + (e + 2) % 3]
        n += 1
    return n


cdef inline void _kept(TinState s, int64_t v, int64_t r0, int64_t c0, int64_t m,
                       int64_t[::1] nb, int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh,
                       int64_t[:, ::1] log, int64_t[::1] logn) noexcept nogil:
    # After a kept move of v from (r0, c0): log it (when log has rows) and queue v, its old
    # neighbours nb[:m] and its new ones (nb is overwritten).
    cdef int64_t i
    if log.shape[0] > 0:
        log[logn[0], 0] = v
        log[logn[0], 1] = r0
        log[logn[0], 2] = c0
        logn[0] += 1
    cdef int64_t t, k
    for i in range(m):
        _enqueue(queue, inq, qh, nb[i])
    m = _neighbours(s, v, nb)
    for i in range(m):
        _enqueue(queue, inq, qh, nb[i])
    _enqueue(queue, inq, qh, v)
    # With data ties a move may also re-triangulate a cocircular cell next to its star: the
    # corners of every triangle the move changed are queued too.
    if s.tie >= TIE_SSE:
        for i in range(s.last_n):
            t = s.pending[i]
            if s.tv[3 * t] >= 0:
                for k in range(3):
                    _enqueue(queue, inq, qh, s.tv[3 * t + k])


@cython.cdivision(True)
cdef (int64_t, int64_t, double) _relocate_q(TinState s, const int64_t[::1] dr,
                                            const int64_t[::1] dc, double tol_rel,
                                            int64_t max_trials, int64_t[::1] queue,
                                            uint8_t[::1] inq, int64_t[::1] qh, int64_t[::1] nb,
                                            int64_t[:, ::1] log,
                                            int64_t[::1] logn) noexcept nogil:
    # relocate_queue, also appending each kept move (v, old row, old col) to log (shape (k,
    # 3); logn[0] entries used) while there is room.
    cdef int64_t n = queue.shape[0]
    cdef int64_t trials = 0
    cdef int64_t acc = 0
    cdef double total = 0.0
    cdef int64_t v, m, k, r0, c0, r, c, st
    cdef double d
    while qh[1] > 0 and trials < max_trials:
        v = queue[qh[0]]
        qh[0] = (qh[0] + 1) % n
        qh[1] -= 1
        inq[v] = 0
        if v >= s.nv or s.vfix[v]:
            continue
        m = -1
        for k in range(dr.shape[0]):
            r0 = s.vr[v]
            c0 = s.vc[v]
            r = r0 + dr[k]
            c = c0 + dc[k]
            if not _free_cell(s, r, c):
                continue
            if logn[0] >= log.shape[0] and log.shape[0] > 0:
                qh[1] = 0  # the log is full: stop, so that everything stays undoable
                return trials, acc, total
            if trials >= max_trials:  # out of trials: v waits in the queue for the next call
                _enqueue(queue, inq, qh, v)
                return trials, acc, total
            if m < 0:
                m = _neighbours(s, v, nb)
            trials += 1
            st, d = _try_move(s, v, r, c, tol_rel * fabs(s.total))
            if st == 1:
                acc += 1
                total += d
                _kept(s, v, r0, c0, m, nb, queue, inq, qh, log, logn)
                break
    return trials, acc, total


cdef inline bint _open_tri(TinState s, int64_t t) noexcept nogil:
    # Whether triangle t is live and has a corner that may move.
    cdef int64_t e = 3 * t
    cdef int64_t a = s.tv[e]
    if a < 0:
        return False
    return not (s.vfix[a] and s.vfix[s.tv[e + 1]] and s.vfix[s.tv[e + 2]])


cdef int64_t _pick_triangle(TinState s, double u) noexcept nogil:
    # A live triangle with a movable corner, drawn with probability proportional to its SSE
    # (u in [0, 1)); -1 if every such triangle is exact. (A region worker's copy has every
    # vertex outside its region fixed, so its exchanges stay in and around its region.)
    cdef double tot = 0.0
    cdef double x
    cdef int64_t t, last
    for t in range(s.nt):
        if _open_tri(s, t):
            tot += s.t_sse[t]
    if not tot > 0:
        return -1
    x = u * tot
    last = -1
    for t in range(s.nt):
        if s.t_sse[t] > 0 and _open_tri(s, t):
            last = t
            x -= s.t_sse[t]
            if x < 0:
                return t
    return last


cdef double _removal_cost(TinState s, int64_t v) noexcept nogil:
    # Exact SSE increase of removing vertex v (removed, measured, put back); inf if it cannot
    # be removed. Needs a canonical TIN for the mesh to come back the same.
    cdef int64_t r0 = s.vr[v]
    cdef int64_t c0 = s.vc[v]
    cdef int64_t t
    cdef double d
    s.delta = 0.0
    _journal_on(s)
    t = _remove_geom(s, v)
    _journal_off(s)
    if t < 0:
        return INFINITY
    _flush(s)
    d = s.delta
    _insert_as(s, _locate(s, r0, c0, t), r0, c0, v)
    _flush_journal(s)
    return d


cdef int64_t _exchange_kick(TinState s, const int64_t[:, ::1] xv, const double[:, ::1] xu,
                            int64_t b, int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh,
                            int64_t[::1] nb, int64_t[:, ::1] log,
                            int64_t[::1] logn) noexcept nogil:
    # The exchange kick of ils_mixed iteration b. Returns the trials it spent.
    cdef int64_t trials = 0
    cdef int64_t bv = -1
    cdef double bcost = INFINITY
    cdef double cost
    cdef int64_t j, v, t, t2, r, c, r0, c0, m
    for j in range(xv.shape[1]):
        v = xv[b, j]
        if v < 0 or v >= s.nv or s.vfix[v]:
            continue
        trials += 1
        cost = _removal_cost(s, v)
        if cost < bcost:
            bcost = cost
            bv = v
    if bv < 0:
        return trials
    # The larger of two triangles drawn by SSE: a sharper pull towards the worst triangles
    # (0.96-0.99x the SSE at 600k trials on four surfaces than one draw; three: no better).
    t = _pick_triangle(s, xu[b, 0])
    if t < 0:
        return trials
    for j in range(1, xu.shape[1]):
        t2 = _pick_triangle(s, xu[b, j])
        if s.t_sse[t2] > s.t_sse[t]:
            t = t2
    r = s.cand_r[t]
    c = s.cand_c[t]
    if not _free_cell(s, r, c):
        return trials
    r0 = s.vr[bv]
    c0 = s.vc[bv]
    m = _neighbours(s, bv, nb)
    if _move_geom(s, bv, r, c) < 0:
        return trials
    _flush(s)
    trials += 1
    _kept(s, bv, r0, c0, m, nb, queue, inq, qh, log, logn)
    return trials


@cython.cdivision(True)
cdef (int64_t, int64_t, int64_t, double) _ils_mixed(
        TinState s, const int64_t[::1] kick_v, const int64_t[:, ::1] kick_dr,
        const int64_t[:, ::1] kick_dc, const int64_t[:, ::1] xv, const double[:, ::1] xu,
        const int64_t[::1] dr, const int64_t[::1] dc, double tol_rel, int64_t max_trials,
        int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh, int64_t[::1] nb, int64_t[::1] kv,
        int64_t[:, ::1] log, int64_t[::1] logn, double[:, ::1] kstat) noexcept nogil:
    cdef int64_t trials = 0
    cdef int64_t improved = 0
    cdef double total = 0.0
    cdef int64_t it = 0
    cdef int64_t kk = kick_dr.shape[1]
    cdef int64_t b, t_start, v0, m, nk, j, v, r0, c0, r, c, mm, tr, acc_, i, row
    cdef double e0, d, tot_
    cdef bint ex, kept
    for b in range(kick_v.shape[0]):
        if trials >= max_trials:
            break
        ex = xv.shape[1] > 0 and xv[b, 0] >= 0
        if trials + ((xv.shape[1] + 1) if ex else kk) > max_trials:
            break  # the kick alone could overrun the trial budget
        it += 1
        e0 = s.total
        t_start = trials
        logn[0] = 0
        if ex:
            trials += _exchange_kick(s, xv, xu, b, queue, inq, qh, nb, log, logn)
        else:
            v0 = kick_v[b]
            if v0 >= s.nv or s.vfix[v0]:
                continue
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
                if not _free_cell(s, r, c):
                    continue
                mm = _neighbours(s, v, nb)
                if _move_geom(s, v, r, c) < 0:
                    continue
                _flush(s)
                trials += 1
                _kept(s, v, r0, c0, mm, nb, queue, inq, qh, log, logn)
        tr, acc_, tot_ = _relocate_q(s, dr, dc, tol_rel, max_trials - trials, queue, inq, qh,
                                     nb, log, logn)
        trials += tr
        while qh[1] > 0:  # drain what is left (trial budget or log full)
            inq[queue[qh[0]]] = 0
            qh[0] = (qh[0] + 1) % queue.shape[0]
            qh[1] -= 1
        d = s.total - e0
        kept = d < -tol_rel * fabs(e0)
        if kept:
            improved += 1
            total += d
        else:
            for i in range(logn[0] - 1, -1, -1):
                _move_geom(s, log[i, 0], log[i, 1], log[i, 2])
            _flush(s)
        if kstat.shape[0] > 0:
            row = 1 if ex else 0
            kstat[row, 0] += 1
            kstat[row, 1] += <double>(trials - t_start)
            if kept:
                kstat[row, 2] -= d
    return it, improved, trials, total


cdef (int64_t, int64_t, double) _exchange_pass(TinState s, const int64_t[::1] order,
                                               int64_t max_fail, double tol_rel) noexcept nogil:
    cdef bint was_on = _heaps_on(s)
    cdef int64_t trials = 0
    cdef int64_t acc = 0
    cdef int64_t fails = 0
    cdef double total = 0.0
    cdef int64_t i, v, t, st
    cdef double d
    for i in range(order.shape[0]):
        v = order[i]
        if s.heap_n == 0 or s.vfix[v]:
            continue
        t = s.heap[0]
        trials += 1
        st, d = _try_move(s, v, s.cand_r[t], s.cand_c[t], tol_rel * fabs(s.total))
        if st == 1:
            acc += 1
            total += d
        elif st == 0:
            fails += 1
            if fails >= max_fail:
                break
    if not was_on:
        _heaps_off(s)
    return trials, acc, total


cdef int64_t _apply_moves(TinState s, const int64_t[::1] vs, const int64_t[::1] rs,
                          const int64_t[::1] cs) noexcept nogil:
    cdef int64_t bad = 0
    cdef int64_t i
    for i in range(vs.shape[0]):
        if _move_geom(s, vs[i], rs[i], cs[i]) < 0:
            bad += 1
    _flush(s)
    return bad
