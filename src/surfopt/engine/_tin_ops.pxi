# Rasterising and the state-level kernels: measure a triangle, flush the queue, the trial
# journal, build, greedy insertion, removal, moves, heaps, totals. Part of _tin.pyx.


cdef inline Corners _tri_corners(TinState s, int64_t t) noexcept nogil:
    # Corners of triangle t (col, row) and which of its edges it owns.
    cdef int64_t e = 3 * t
    return tri_setup(s.vr, s.vc, s.tv[e], s.tv[e + 1], s.tv[e + 2], s.he[e] < 0,
                     s.he[e + 1] < 0, s.he[e + 2] < 0)


cdef inline void _measured(TinState s, int64_t t, double ssum, int64_t npts, int64_t br,
                           int64_t bc, double err, double key) noexcept nogil:
    # Give triangle t its measurements, add it to the totals and (when kept) the heaps.
    s.t_sse[t] = ssum
    s.t_npts[t] = npts
    s.total += ssum
    s.delta += ssum
    s.cand_r[t] = br
    s.cand_c[t] = bc
    s.t_err[t] = err
    s.t_key[t] = key
    if npts > 0 and s.heaped:
        _h_push(s.heap, s.hpos, s.t_key, &s.heap_n, t)
        if s.epos.shape[0] > 0:
            _h_push(s.eheap, s.epos, s.t_err, &s.eheap_n, t)


cdef void _raster(TinState s, int64_t t) noexcept nogil:
    # Per-triangle SSE, owned point count, candidate and priority of triangle t; re-queue it.
    # The points are those the rasteriser (_span.pxd) gives the triangle (its one rule).
    cdef int64_t e = 3 * t
    cdef Corners k = _tri_corners(s, t)
    cdef TriSum m = tri_sum(s.z, s.valid, k.x0, k.y0, s.vz[s.tv[e]], k.x1, k.y1,
                            s.vz[s.tv[e + 1]], k.x2, k.y2, s.vz[s.tv[e + 2]], k.i0, k.i1, k.i2,
                            NULL, True)
    _measured(s, t, m.sse, m.npts, m.wr, m.wc, m.worst,
              m.sse if s.mode == MODE_SSE else m.worst)


cdef double _sse_all(TinState s) noexcept nogil:
    cdef double total = 0.0
    cdef int64_t t, e
    cdef Corners k
    cdef TriSum m
    for t in range(s.nt):
        e = 3 * t
        if s.tv[e] >= 0:
            k = _tri_corners(s, t)
            m = tri_sum(s.z, s.valid, k.x0, k.y0, s.vz[s.tv[e]], k.x1, k.y1, s.vz[s.tv[e + 1]],
                        k.x2, k.y2, s.vz[s.tv[e + 2]], k.i0, k.i1, k.i2, NULL, False)
            total += m.sse
    return total


cdef void _mark_owned(TinState s, int64_t[:, ::1] counts) noexcept nogil:
    cdef int64_t t, y, x, lo, hi
    cdef Corners k
    cdef Spans w
    for t in range(s.nt):
        if s.tv[3 * t] < 0:
            continue
        k = _tri_corners(s, t)
        w = span_start(k.x0, k.y0, k.x1, k.y1, k.x2, k.y2, k.i0, k.i1, k.i2, counts.shape[0],
                       counts.shape[1])
        for y in range(w.ylo, w.yhi + 1):
            lo, hi = span_next(k.x0, k.y0, k.x1, k.y1, k.x2, k.y2, y, &w)
            for x in range(lo, hi + 1):
                counts[y, x] += 1


cdef void _flush(TinState s) noexcept nogil:
    # Re-rasterise every triangle the last operations changed.
    cdef int64_t i, t
    if s.mode == MODE_GEOM:
        _tie_all(s)  # an evaluation-only build queues nothing
    else:
        _tie_pass(s)
    for i in range(s.pend_n):
        t = s.pending[i]
        if s.tv[3 * t] >= 0 and s.dirty[t] == 1:
            _raster(s, t)
        s.dirty[t] = 0
    s.last_n = s.pend_n
    s.pend_n = 0


cdef inline void _journal_on(TinState s) noexcept nogil:
    # Start a trial's journal: the triangles the next operation changes are noted with their
    # measurements, so that _flush_journal after the undo need not measure them again.
    s.journal_n = 0
    s.journal_on = 1


cdef inline void _journal_off(TinState s) noexcept nogil:
    # Stop noting triangles (the entries stay for _flush_journal).
    s.journal_on = 0


cdef bint _restore(TinState s, int64_t t) noexcept nogil:
    # Give triangle t the measurements the journal noted for its corners, if it holds them
    # (each entry once); whether it did.
    cdef int64_t e = 3 * t
    cdef int64_t a, b, c, k
    a, b, c = _sorted3(s.tv[e], s.tv[e + 1], s.tv[e + 2])
    for k in range(s.journal_n):
        if s.jint[k, 0] != a or s.jint[k, 1] != b or s.jint[k, 2] != c:
            continue
        s.jint[k, 0] = -1
        _measured(s, t, s.jflt[k, 0], s.jint[k, 3], s.jint[k, 4], s.jint[k, 5], s.jflt[k, 1],
                  s.jflt[k, 2])
        return True
    return False


cdef void _flush_journal(TinState s) noexcept nogil:
    # _flush after undoing a trial: a triangle with the corners of one the trial's journal
    # noted (the mesh is the one from before the trial, a function of its vertices) gets the
    # noted measurements instead of a new rasterisation. Empties the journal.
    cdef int64_t i, t
    _tie_pass(s)
    for i in range(s.pend_n):
        t = s.pending[i]
        if s.tv[3 * t] >= 0 and s.dirty[t] == 1 and not _restore(s, t):
            _raster(s, t)
        s.dirty[t] = 0
    s.pend_n = 0
    s.journal_n = 0


cdef void _init_fan(TinState s, const int64_t[::1] hull) noexcept nogil:
    # Delaunay-triangulate the strictly convex, counter-clockwise polygon hull (vertex ids): a
    # fan, then Lawson flips.
    cdef int64_t k = hull.shape[0]
    cdef int64_t m = k - 2
    cdef int64_t i, t
    for i in range(m):
        t = _new_tri(s)
        _set_tri(s, t, hull[0], hull[i + 1], hull[i + 2], -1, -1, -1)
    # Triangle i = (h0, h[i+1], h[i+2]): its edge 2 is triangle i+1's edge 0, reversed.
    for i in range(m - 1):
        s.he[3 * i + 2] = 3 * (i + 1)
        s.he[3 * (i + 1)] = 3 * i + 2
    _legalize_all(s)


cdef int64_t _add_vertex_raw(TinState s, int64_t r, int64_t c) noexcept nogil:
    # Append a vertex without triangulating it (only to set up the hull polygon).
    cdef int64_t v = s.nv
    s.nv = v + 1
    s.vr[v] = r
    s.vc[v] = c
    s.vz[v] = s.z[r, c]
    if s.vmap.shape[0] > 0:
        s.vmap[r * s.W + c] = <int32_t>v
    return v


cdef int64_t _insert_points(TinState s, const int64_t[::1] rows,
                            const int64_t[::1] cols) noexcept nogil:
    # Insert grid points one by one (point location by walking), then rasterise once. Returns
    # the number inserted; stops at the first point that is a duplicate or outside the hull
    # and returns its negated index minus one.
    cdef int64_t t = s.v_edge[0] // 3
    cdef int64_t i, v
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


cdef int64_t _insert_at(TinState s, int64_t r, int64_t c) noexcept nogil:
    cdef int64_t t = _locate(s, r, c, s.v_edge[0] // 3)
    cdef int64_t v
    if t < 0:
        return -4
    v = _insert_geom(s, t, r, c)
    _flush(s)
    return v


cdef bint _heaps_on(TinState s) noexcept nogil:
    # Keep the heaps from now on (rebuilt from the per-triangle keys) if they were off;
    # returns whether they were on already.
    cdef int64_t t
    if s.heaped:
        return True
    s.heaped = 1
    for t in range(s.nt):
        if s.tv[3 * t] >= 0 and s.t_npts[t] > 0:
            _h_push(s.heap, s.hpos, s.t_key, &s.heap_n, t)
            if s.epos.shape[0] > 0:
                _h_push(s.eheap, s.epos, s.t_err, &s.eheap_n, t)
    return False


cdef void _heaps_off(TinState s) noexcept nogil:
    # Stop keeping the heaps (emptied): trial moves then skip their upkeep.
    cdef int64_t i
    s.heaped = 0
    for i in range(s.heap_n):
        s.hpos[s.heap[i]] = -1
    for i in range(s.eheap_n):
        s.epos[s.eheap[i]] = -1
    s.heap_n = 0
    s.eheap_n = 0


cdef int64_t _greedy_run(TinState s, int64_t n_target, double stop_err) noexcept nogil:
    cdef int64_t t
    cdef double worst
    _heaps_on(s)
    while s.nv < n_target:
        if s.heap_n == 0:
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
    return s.nv


cdef int64_t _remove_vertex(TinState s, int64_t v) noexcept nogil:
    cdef int64_t t, last
    s.delta = 0.0
    t = _remove_geom(s, v)
    if t < 0:
        return t
    last = s.nv - 1
    if last != v:
        _relabel(s, last, v)
    s.nv = last
    _flush(s)
    return 0


cdef int64_t _move_vertex(TinState s, int64_t v, int64_t r, int64_t c) noexcept nogil:
    cdef int64_t code
    s.delta = 0.0
    code = _move_geom(s, v, r, c)
    _flush(s)
    return code


cdef void _set_mode(TinState s, int64_t mode) noexcept nogil:
    cdef int64_t t
    s.mode = mode
    for t in range(s.nt):
        if s.hpos[t] >= 0:
            _h_remove(s.heap, s.hpos, s.t_key, &s.heap_n, t)
        if s.tv[3 * t] < 0 or s.t_npts[t] == 0:
            continue
        s.t_key[t] = s.t_sse[t] if mode == MODE_SSE else s.t_err[t]
        if s.heaped:
            _h_push(s.heap, s.hpos, s.t_key, &s.heap_n, t)


cdef void _hilbert_keys(const int64_t[::1] rows, const int64_t[::1] cols,
                        int64_t[::1] out) noexcept nogil:
    cdef int64_t i, x, y, d, q, rx, ry, tmp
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
                tmp = x
                x = y
                y = tmp
            q >>= 1
        out[i] = d


cdef double _resum(TinState s) noexcept nogil:
    # Recompute the running total from the per-triangle sums (removes drift).
    cdef double tot = 0.0
    cdef int64_t t
    for t in range(s.nt):
        if s.tv[3 * t] >= 0:
            tot += s.t_sse[t]
    s.total = tot
    return tot
