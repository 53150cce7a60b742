# Cocircular ties broken by the data. Part of _tin.pyx.
#
# A vertex set's Delaunay *subdivision* is unique: its cells are convex polygons of cocircular
# vertices (most are triangles; on a grid many are 4-gons, a few larger). Every Delaunay
# triangulation of the set is that subdivision with each cell of k >= 4 vertices triangulated
# somehow. With tie >= TIE_SSE the engine gives each such cell the triangulation of its polygon
# that fits the surface best over the grid points it covers: least SSE (TIE_SSE), or least max
# abs error and then least SSE among the triangulations reaching it (TIE_MAX_ERROR); exact ties
# go to the first split of a fixed dynamic programme over the polygon listed from its
# lexicographically smallest (row, col) vertex. As the cells' errors add up (and their maxima
# combine by max), the whole mesh is then at least as good as any other Delaunay triangulation
# of the same vertices, in that criterion; and it is a function of (vertex set, surface,
# criterion) alone, so an undone trial restores the mesh exactly.
#
# How: legalisation flips only strictly illegal edges (an exact cocircular quad is left as it
# comes, _legal_tie), so after any operation the mesh is *a* Delaunay triangulation; then
# _tie_pass visits every cell that holds a triangle the operation changed (a cell is gathered
# by walking across edges whose quad is exactly cocircular), computes the cell's best
# triangulation and rewrites the cell's slots with it when it differs (journaled like any
# change). The DP measures each candidate triangle once with the rasteriser's ownership rule
# (points on a diagonal counted once); the chosen triangles keep those measurements (dirty == 2),
# so _flush does not rasterise them again. A cell of more than CELL_K vertices (rare: lattice
# points on one circle with none inside) falls back to the fixed perturbation (TIE_BLIND).

cdef enum:
    CELL_K = 16
    CELL_T = 560          # C(CELL_K, 3): candidate triangles of the largest cell
    # cell_i: polygon | outer half-edges | slots | splits (K*K) | triple offsets (K*K)
    #         | half-edge table (K*K) | chosen triangles (3K) | npts, wr, wc (3 CELL_T)
    #         | interior-edge flags of the cell's triangles (3K)
    CI_POLY = 0
    CI_OUT = CELL_K
    CI_SLOT = 2 * CELL_K
    CI_SPLIT = 3 * CELL_K
    CI_OFF = 3 * CELL_K + CELL_K * CELL_K
    CI_HID = 3 * CELL_K + 2 * CELL_K * CELL_K
    CI_TRI = 3 * CELL_K + 3 * CELL_K * CELL_K
    CI_M = 6 * CELL_K + 3 * CELL_K * CELL_K
    CI_FLG = 6 * CELL_K + 3 * CELL_K * CELL_K + 3 * CELL_T
    CI_N = 9 * CELL_K + 3 * CELL_K * CELL_K + 3 * CELL_T
    # cell_f: cost (K*K) | bottleneck (K*K) | sse, worst (2 CELL_T)
    CF_COST = 0
    CF_BOT = CELL_K * CELL_K
    CF_SSE = 2 * CELL_K * CELL_K
    CF_WORST = 2 * CELL_K * CELL_K + CELL_T
    CF_N = 2 * CELL_K * CELL_K + 2 * CELL_T

#: Entries of the 4-gon memo (direct-mapped by a hash of the cell's grid points).
MEMO_SLOTS = 2048
CELL_INT = CI_N
CELL_FLT = CF_N
CELL_MAX = CELL_K


cdef inline bint _cocircular_edge(TinState s, int64_t e) noexcept nogil:
    # Whether interior half-edge e's quad (its triangle and the vertex beyond) is exactly
    # cocircular: then the edge lies inside a Delaunay cell of k >= 4 vertices.
    cdef int64_t o = s.he[e]
    cdef int64_t e0, a, b, c, d
    if o < 0:
        return False
    e0 = e - e % 3
    a = s.tv[e]
    b = s.tv[e0 + (e + 1) % 3]
    c = s.tv[e0 + (e + 2) % 3]
    d = s.tv[o - o % 3 + (o + 2) % 3]
    return _incircle(s.vc[a], s.vr[a], s.vc[b], s.vr[b], s.vc[c], s.vr[c], s.vc[d],
                     s.vr[d]) == 0


cdef inline bint _before(TinState s, int64_t a, int64_t b) noexcept nogil:
    # Vertex a before vertex b in (row, col) order.
    return s.vr[a] < s.vr[b] or (s.vr[a] == s.vr[b] and s.vc[a] < s.vc[b])


cdef inline TriSum _measure_canon(TinState s, int64_t a, int64_t b, int64_t c, bint h0, bint h1,
                                  bint h2) noexcept nogil:
    # tri_sum of the counter-clockwise triangle (a, b, c) (hull flags of a->b, b->c, c->a),
    # started at its (row, col)-smallest corner, so a triangle's figures are a function of the
    # triangle alone (bit for bit), whatever slot or rotation holds it.
    cdef int64_t t
    cdef bint ht
    cdef Corners k
    if _before(s, b, a) and _before(s, b, c):
        t = a; a = b; b = c; c = t
        ht = h0; h0 = h1; h1 = h2; h2 = ht
    elif _before(s, c, a) and _before(s, c, b):
        t = c; c = b; b = a; a = t
        ht = h2; h2 = h1; h1 = h0; h0 = ht
    k = tri_setup(s.vr, s.vc, a, b, c, h0, h1, h2)
    return tri_sum(s.z, s.valid, k.x0, k.y0, s.vz[a], k.x1, k.y1, s.vz[b], k.x2, k.y2,
                   s.vz[c], k.i0, k.i1, k.i2, NULL, True)


cdef inline void _premeasured(TinState s, int64_t t, int64_t q) noexcept nogil:
    # Give pending triangle t the DP's measurements of candidate q; _flush skips it.
    cdef int64_t M = CI_M + 3 * q
    cdef double sse = s.cell_f[CF_SSE + q]
    cdef double worst = s.cell_f[CF_WORST + q]
    _measured(s, t, sse, s.cell_i[M], s.cell_i[M + 1], s.cell_i[M + 2], worst,
              sse if s.mode == MODE_SSE else worst)
    s.dirty[t] = 2


cdef bint _cell_dp(TinState s, int64_t k) noexcept nogil:
    # The best triangulation of the convex polygon cell_i[CI_POLY:][:k] (ccw; outer
    # half-edges cell_i[CI_OUT:]) into cell_i[CI_SPLIT:]: split[i*K + j] is the apex of the
    # triangle on chord (i, j). Candidate triangle (i, l, j), i < l < j, is number
    # off[i*K + j] + l - i - 1; its figures land in cell_f / cell_i[CI_M:].
    cdef int64_t K = CELL_K
    cdef int64_t i, j, l, d, q, nq, best_l
    cdef int64_t a, b, c
    cdef bint h0, h1, h2, maxmode
    cdef double cst, best, bot, w
    cdef TriSum m
    nq = 0
    for d in range(2, k):
        for i in range(k - d):
            j = i + d
            s.cell_i[CI_OFF + i * K + j] = nq
            nq += d - 1
    # Measure every candidate triangle once.
    for d in range(2, k):
        for i in range(k - d):
            j = i + d
            q = s.cell_i[CI_OFF + i * K + j]
            for l in range(i + 1, j):
                a = s.cell_i[CI_POLY + i]
                b = s.cell_i[CI_POLY + l]
                c = s.cell_i[CI_POLY + j]
                h0 = l == i + 1 and s.cell_i[CI_OUT + i] < 0
                h1 = j == l + 1 and s.cell_i[CI_OUT + l] < 0
                h2 = i == 0 and j == k - 1 and s.cell_i[CI_OUT + k - 1] < 0
                m = _measure_canon(s, a, b, c, h0, h1, h2)
                s.cell_f[CF_SSE + q] = m.sse
                s.cell_f[CF_WORST + q] = m.worst
                s.cell_i[CI_M + 3 * q] = m.npts
                s.cell_i[CI_M + 3 * q + 1] = m.wr
                s.cell_i[CI_M + 3 * q + 2] = m.wc
                q += 1
    maxmode = s.tie == TIE_MAX_ERROR
    bot = INFINITY
    if maxmode:
        # Bottleneck pass: the least possible max error of the cell.
        for i in range(k - 1):
            s.cell_f[CF_BOT + i * K + i + 1] = -1.0
        for d in range(2, k):
            for i in range(k - d):
                j = i + d
                q = s.cell_i[CI_OFF + i * K + j]
                best = INFINITY
                for l in range(i + 1, j):
                    w = max(s.cell_f[CF_WORST + q + l - i - 1],
                            max(s.cell_f[CF_BOT + i * K + l], s.cell_f[CF_BOT + l * K + j]))
                    if l == i + 1 or w < best:
                        best = w
                s.cell_f[CF_BOT + i * K + j] = best
        # Rounding: a point on a cell border or diagonal gets (nearly) the same error from
        # either triangle; maxima within 1e-10 of the least count as equal (SSE decides).
        bot = s.cell_f[CF_BOT + k - 1]
        bot += 1e-10 * fabs(bot)
    # Least SSE (in max-error mode over the triangles within the bottleneck).
    for i in range(k - 1):
        s.cell_f[CF_COST + i * K + i + 1] = 0.0
    for d in range(2, k):
        for i in range(k - d):
            j = i + d
            q = s.cell_i[CI_OFF + i * K + j]
            best = INFINITY
            best_l = i + 1
            for l in range(i + 1, j):
                if maxmode and not s.cell_f[CF_WORST + q + l - i - 1] <= bot:
                    cst = INFINITY
                else:
                    cst = (s.cell_f[CF_SSE + q + l - i - 1] + s.cell_f[CF_COST + i * K + l]
                           + s.cell_f[CF_COST + l * K + j])
                if l == i + 1 or cst < best:
                    best = cst
                    best_l = l
            s.cell_f[CF_COST + i * K + j] = best
            s.cell_i[CI_SPLIT + i * K + j] = best_l
    return True


cdef int64_t _cell_triangles(TinState s, int64_t k) noexcept nogil:
    # The DP's triangles, as polygon indices (i, l, j), into cell_i[CI_TRI:]; their count.
    # The chord stack lives in the half-edge table's space (free until the rewrite).
    cdef int64_t K = CELL_K
    cdef int64_t sp = 0
    cdef int64_t n = 0
    cdef int64_t i, j, l
    s.cell_i[CI_HID] = 0
    s.cell_i[CI_HID + 1] = k - 1
    sp = 1
    while sp > 0:
        sp -= 1
        i = s.cell_i[CI_HID + 2 * sp]
        j = s.cell_i[CI_HID + 2 * sp + 1]
        if j - i < 2:
            continue
        l = s.cell_i[CI_SPLIT + i * K + j]
        s.cell_i[CI_TRI + 3 * n] = i
        s.cell_i[CI_TRI + 3 * n + 1] = l
        s.cell_i[CI_TRI + 3 * n + 2] = j
        n += 1
        s.cell_i[CI_HID + 2 * sp] = i
        s.cell_i[CI_HID + 2 * sp + 1] = l
        s.cell_i[CI_HID + 2 * sp + 2] = l
        s.cell_i[CI_HID + 2 * sp + 3] = j
        sp += 2
    return n


cdef inline int64_t _poly_index(TinState s, int64_t k, int64_t v) noexcept nogil:
    cdef int64_t i
    for i in range(k):
        if s.cell_i[CI_POLY + i] == v:
            return i
    return -1


cdef inline int64_t _memo_slot(TinState s, int64_t k0, int64_t k1, int64_t k2,
                               int64_t k3) noexcept nogil:
    cdef uint64_t h = (<uint64_t>k0) * <uint64_t>0x9E3779B97F4A7C15ULL
    h ^= (<uint64_t>k1) * <uint64_t>0xC2B2AE3D27D4EB4FULL
    h ^= (<uint64_t>k2) * <uint64_t>0x165667B19E3779F9ULL
    h ^= (<uint64_t>k3) * <uint64_t>0x27D4EB2F165667C5ULL
    h ^= (<uint64_t>s.tie) << 7
    h ^= h >> 31
    return <int64_t>(h % <uint64_t>s.memo_k.shape[0])


cdef bint _memo_4gon(TinState s, bint store) noexcept nogil:
    # The memo of the 4-gon in cell_i[CI_POLY:]: with store, note the DP's decision and the
    # chosen triangles' figures; otherwise fill CI_TRI and their figures from the memo and
    # return whether it held them. Candidates of a 4-gon: 0 (0,1,2), 1 (1,2,3), 2 (0,1,3),
    # 3 (0,2,3); diagonal 0-2 is triangles 3 and 0, diagonal 1-3 triangles 2 and 1.
    cdef int64_t W = s.W
    cdef int64_t a[4]
    cdef int64_t i, j, x, slot, d, q0, q1
    if s.memo_k.shape[0] == 0:
        return False
    for i in range(4):
        x = s.cell_i[CI_POLY + i]
        a[i] = s.vr[x] * W + s.vc[x]
    for i in range(1, 4):  # insertion sort
        x = a[i]
        j = i - 1
        while j >= 0 and a[j] > x:
            a[j + 1] = a[j]
            j -= 1
        a[j + 1] = x
    slot = _memo_slot(s, a[0], a[1], a[2], a[3])
    if store:
        d = 0 if s.cell_i[CI_SPLIT + 3] == 2 else 1  # apex of chord (0, 3): 2 is diagonal 0-2
        q0 = 3 if d == 0 else 2
        q1 = 0 if d == 0 else 1
        for i in range(4):
            s.memo_k[slot, i] = a[i]
        s.memo_k[slot, 4] = s.tie
        s.memo_i[slot, 0] = d
        s.memo_f[slot, 0] = s.cell_f[CF_SSE + q0]
        s.memo_f[slot, 1] = s.cell_f[CF_WORST + q0]
        s.memo_f[slot, 2] = s.cell_f[CF_SSE + q1]
        s.memo_f[slot, 3] = s.cell_f[CF_WORST + q1]
        for i in range(3):
            s.memo_i[slot, 1 + i] = s.cell_i[CI_M + 3 * q0 + i]
            s.memo_i[slot, 4 + i] = s.cell_i[CI_M + 3 * q1 + i]
        return True
    for i in range(4):
        if s.memo_k[slot, i] != a[i]:
            return False
    if s.memo_k[slot, 4] != s.tie:
        return False
    d = s.memo_i[slot, 0]
    q0 = 3 if d == 0 else 2
    q1 = 0 if d == 0 else 1
    s.cell_f[CF_SSE + q0] = s.memo_f[slot, 0]
    s.cell_f[CF_WORST + q0] = s.memo_f[slot, 1]
    s.cell_f[CF_SSE + q1] = s.memo_f[slot, 2]
    s.cell_f[CF_WORST + q1] = s.memo_f[slot, 3]
    for i in range(3):
        s.cell_i[CI_M + 3 * q0 + i] = s.memo_i[slot, 1 + i]
        s.cell_i[CI_M + 3 * q1 + i] = s.memo_i[slot, 4 + i]
    # the offsets of the 4-gon's chords, as _cell_dp sets them
    s.cell_i[CI_OFF + 0 * CELL_K + 2] = 0
    s.cell_i[CI_OFF + 1 * CELL_K + 3] = 1
    s.cell_i[CI_OFF + 0 * CELL_K + 3] = 2
    s.cell_i[CI_SPLIT + 3] = 2 if d == 0 else 1
    s.cell_i[CI_SPLIT + 0 * CELL_K + 2] = 1
    s.cell_i[CI_SPLIT + 1 * CELL_K + 3] = 2
    return True


cdef void _tie_cell(TinState s, int64_t t0) noexcept nogil:
    # Gather the Delaunay cell of triangle t0 (marking its triangles) and give it its best
    # triangulation.
    cdef int64_t K = CELL_K
    cdef int64_t start = s.tl_n
    cdef int64_t i, kk, e, o, u, t, m, k, nb, p, first, cur, n, q, a, b, c, x, y, z_, slot
    cdef int64_t ia, ib, ic
    cdef bint same, found, geom
    cdef int64_t ti, ui
    s.tmark[t0] = 1
    s.tlist[s.tl_n] = t0
    s.tl_n += 1
    for kk in range(3):
        s.cell_i[CI_FLG + kk] = 0
    # Breadth-first across exactly cocircular edges; an edge found interior is flagged on both
    # sides (cell triangles beyond the first CELL_K go unflagged: such a cell is blind).
    i = start
    while i < s.tl_n:
        t = s.tlist[i]
        ti = i - start
        i += 1
        for kk in range(3):
            if ti < K and s.cell_i[CI_FLG + 3 * ti + kk]:
                continue
            e = 3 * t + kk
            if not _cocircular_edge(s, e):
                continue
            o = s.he[e]
            u = o // 3
            if ti < K:
                s.cell_i[CI_FLG + 3 * ti + kk] = 1
            if not s.tmark[u]:
                ui = s.tl_n - start
                s.tmark[u] = 1
                s.tlist[s.tl_n] = u
                s.tl_n += 1
                if ui < K:
                    s.cell_i[CI_FLG + 3 * ui] = 0
                    s.cell_i[CI_FLG + 3 * ui + 1] = 0
                    s.cell_i[CI_FLG + 3 * ui + 2] = 0
                    s.cell_i[CI_FLG + 3 * ui + o % 3] = 1
    m = s.tl_n - start
    if m < 2:
        return
    k = m + 2
    if k > K:
        _tie_cell_blind(s, start, m)
        return
    # The polygon: boundary half-edges (not flagged interior), chained counter-clockwise
    # from the (row, col)-smallest vertex. cell_i[CI_HID:] holds them meanwhile.
    nb = 0
    for i in range(m):
        t = s.tlist[start + i]
        for kk in range(3):
            if s.cell_i[CI_FLG + 3 * i + kk]:
                continue
            e = 3 * t + kk
            if nb >= k:
                return  # not a convex cell (cannot happen on a Delaunay mesh)
            s.cell_i[CI_HID + nb] = e
            nb += 1
    if nb != k:
        return
    first = 0
    for i in range(1, k):
        if _before(s, s.tv[s.cell_i[CI_HID + i]], s.tv[s.cell_i[CI_HID + first]]):
            first = i
    cur = s.cell_i[CI_HID + first]
    for p in range(k):
        s.cell_i[CI_POLY + p] = s.tv[cur]
        s.cell_i[CI_OUT + p] = s.he[cur]
        # the boundary edge leaving this one's end
        x = s.tv[cur - cur % 3 + (cur + 1) % 3]
        found = False
        for i in range(k):
            e = s.cell_i[CI_HID + i]
            if s.tv[e] == x:
                cur = e
                found = True
                break
        if not found:
            return
    for i in range(m):
        s.cell_i[CI_SLOT + i] = s.tlist[start + i]
    if k != 4 or not _memo_4gon(s, False):
        _cell_dp(s, k)
        if k == 4:
            _memo_4gon(s, True)
    n = _cell_triangles(s, k)
    # Same as the mesh has? Each chosen triangle must be one of the cell's (a 4-gon: the
    # same diagonal).
    same = True
    if k == 4:
        t = s.tlist[start]
        for kk in range(3):
            if s.cell_i[CI_FLG + kk]:
                x = s.tv[3 * t + kk]
                y = s.tv[3 * t + (kk + 1) % 3]
        if s.cell_i[CI_SPLIT + 3] == 2:
            a = s.cell_i[CI_POLY]
            b = s.cell_i[CI_POLY + 2]
        else:
            a = s.cell_i[CI_POLY + 1]
            b = s.cell_i[CI_POLY + 3]
        same = (x == a and y == b) or (x == b and y == a)
    for q in range(n if k > 4 else 0):
        a = s.cell_i[CI_POLY + s.cell_i[CI_TRI + 3 * q]]
        b = s.cell_i[CI_POLY + s.cell_i[CI_TRI + 3 * q + 1]]
        c = s.cell_i[CI_POLY + s.cell_i[CI_TRI + 3 * q + 2]]
        x, y, z_ = _sorted3(a, b, c)
        found = False
        for i in range(m):
            t = s.tlist[start + i]
            a, b, c = _sorted3(s.tv[3 * t], s.tv[3 * t + 1], s.tv[3 * t + 2])
            if a == x and b == y and c == z_:
                found = True
                break
        if not found:
            same = False
            break
    geom = s.mode == MODE_GEOM
    if same:
        if not geom:
            for i in range(m):
                t = s.tlist[start + i]
                if s.dirty[t] != 1:
                    continue
                ia = _poly_index(s, k, s.tv[3 * t])
                ib = _poly_index(s, k, s.tv[3 * t + 1])
                ic = _poly_index(s, k, s.tv[3 * t + 2])
                # rotate to i < l < j (ccw order is kept by a rotation)
                while not (ia < ib and ib < ic):
                    x = ia; ia = ib; ib = ic; ic = x
                _premeasured(s, t, s.cell_i[CI_OFF + ia * K + ic] + ib - ia - 1)
        return
    # Rewrite: chosen triangle q goes to slot cell_i[CI_SLOT + q]; edge (a -> b) of polygon
    # indices is half-edge hid[a*K + b].
    for q in range(n):
        slot = s.cell_i[CI_SLOT + q]
        ia = s.cell_i[CI_TRI + 3 * q]
        ib = s.cell_i[CI_TRI + 3 * q + 1]
        ic = s.cell_i[CI_TRI + 3 * q + 2]
        s.cell_i[CI_HID + ia * K + ib] = 3 * slot
        s.cell_i[CI_HID + ib * K + ic] = 3 * slot + 1
        s.cell_i[CI_HID + ic * K + ia] = 3 * slot + 2
    for q in range(n):
        slot = s.cell_i[CI_SLOT + q]
        ia = s.cell_i[CI_TRI + 3 * q]
        ib = s.cell_i[CI_TRI + 3 * q + 1]
        ic = s.cell_i[CI_TRI + 3 * q + 2]
        _set_tri(s, slot, s.cell_i[CI_POLY + ia], s.cell_i[CI_POLY + ib],
                 s.cell_i[CI_POLY + ic],
                 s.cell_i[CI_OUT + ia] if ib == ia + 1 else s.cell_i[CI_HID + ib * K + ia],
                 s.cell_i[CI_OUT + ib] if ic == ib + 1 else s.cell_i[CI_HID + ic * K + ib],
                 s.cell_i[CI_OUT + ic] if (ia == 0 and ic == k - 1)
                 else s.cell_i[CI_HID + ia * K + ic])
        if not geom:
            _premeasured(s, slot, s.cell_i[CI_OFF + ia * K + ic] + ib - ia - 1)


cdef void _tie_cell_blind(TinState s, int64_t start, int64_t m) noexcept nogil:
    # A cell too large for the DP: Lawson flips of its diagonals with the fixed perturbation
    # (the flips stay inside the cell: its boundary edges are strictly legal).
    cdef int64_t i, kk, e, t
    cdef int64_t saved = s.tie
    for i in range(m):
        t = s.tlist[start + i]
        for kk in range(3):
            e = 3 * t + kk
            if s.he[e] > e and _cocircular_edge(s, e):
                _push_edge(s, e)
    s.tie = TIE_BLIND
    _legalize_any(s)
    s.tie = saved


cdef void _tie_clear(TinState s) noexcept nogil:
    cdef int64_t i
    for i in range(s.tl_n):
        s.tmark[s.tlist[i]] = 0
    s.tl_n = 0


cdef inline bint _seed_edge(TinState s, int64_t e, bint pending) noexcept nogil:
    # Whether edge e of a seed triangle is cocircular; an edge between two pending triangles is
    # tested from its lower half-edge only (the other seed sees the same quad).
    cdef int64_t o = s.he[e]
    if o < 0 or (pending and o < e and s.dirty[o // 3] != 0):
        return False
    return _cocircular_edge(s, e)


cdef inline void _tie_seed(TinState s, int64_t t, bint pending) noexcept nogil:
    if s.tv[3 * t] < 0 or s.tmark[t]:
        return
    if _seed_edge(s, 3 * t, pending) or _seed_edge(s, 3 * t + 1, pending) or \
            _seed_edge(s, 3 * t + 2, pending):
        _tie_cell(s, t)


cdef void _tie_pass(TinState s) noexcept nogil:
    # Every cell holding a triangle the last operations changed (pending) gets its best
    # triangulation; the pending list grows with rewritten triangles, which are marked.
    cdef int64_t i = 0
    if s.tie < TIE_SSE:
        return
    while i < s.pend_n:
        _tie_seed(s, s.pending[i], True)
        i += 1
    _tie_clear(s)


cdef void _tie_all(TinState s) noexcept nogil:
    # Every cell of the mesh gets its best triangulation.
    cdef int64_t t
    if s.tie < TIE_SSE:
        return
    for t in range(s.nt):
        _tie_seed(s, t, False)
    _tie_clear(s)
