# The Python entry points of the engine's kernels (same names and arguments as the numba
# kernels they replace). Each releases the GIL around its work. Part of _tin.pyx.


def add_vertex_raw(TinState s, int64_t r, int64_t c):
    """Append vertex (r, c) without triangulating it (only to set up the hull polygon).
    Returns its id."""
    cdef int64_t v
    with nogil:
        v = _add_vertex_raw(s, r, c)
    return v


def add_vertices(TinState s, const int64_t[::1] rows, const int64_t[::1] cols):
    """:func:`add_vertex_raw` of each point (the hull polygon before :func:`init_fan`).

    Parameters
    ----------
    s : TinState
    rows, cols : ndarray of shape (k,), int64
    """
    cdef Py_ssize_t i
    with nogil:
        for i in range(rows.shape[0]):
            _add_vertex_raw(s, rows[i], cols[i])


def init_fan(TinState s, const int64_t[::1] hull):
    """Delaunay-triangulate the strictly convex, counter-clockwise polygon ``hull`` (vertex
    ids, shape (k,), int64): a fan, then Lawson flips."""
    with nogil:
        _init_fan(s, hull)


def insert_points(TinState s, const int64_t[::1] rows, const int64_t[::1] cols):
    """Insert grid points (rows, cols: shape (k,), int64) one by one, then rasterise once.

    Returns the number inserted; stops at the first point that is a duplicate or outside the
    hull and returns its negated index minus one.
    """
    cdef int64_t got
    with nogil:
        got = _insert_points(s, rows, cols)
    return got


def insert_at(TinState s, int64_t r, int64_t c):
    """Insert one grid point anywhere in the hull and update SSE / candidates. Returns the
    vertex id or a negative code: -1 already a vertex, -3 the vertex arrays are full, -4
    outside the hull."""
    cdef int64_t v
    with nogil:
        v = _insert_at(s, r, c)
    return v


def greedy_run(TinState s, int64_t n_target, double stop_err):
    """Insert the best candidate until ``n_target`` vertices, no candidate is left, or the
    largest abs error is <= ``stop_err`` (negative: no threshold); turns the heaps on.
    Returns the vertex count."""
    cdef int64_t n
    with nogil:
        n = _greedy_run(s, n_target, stop_err)
    return n


def remove_vertex(TinState s, int64_t v):
    """Remove vertex v for good and re-rasterise the hole; the last vertex takes id v.

    Returns 0, or -1 (a strict hull corner) / -2 (fixed or detached) with nothing changed.
    ``s.delta`` holds the exact change of the total.
    """
    cdef int64_t code
    with nogil:
        code = _remove_vertex(s, v)
    return code


def move_vertex(TinState s, int64_t v, int64_t r, int64_t c):
    """Move vertex v to grid point (r, c) (same id) and re-rasterise.

    Returns 0, or a negative code with the mesh unchanged: -1 (r, c) is a vertex, -2 v is
    fixed, -3 v is a strict hull corner, -4 (r, c) is outside the hull or a no-data cell;
    ``s.delta`` is the exact change of the total.
    """
    cdef int64_t code
    with nogil:
        code = _move_vertex(s, v, r, c)
    return code


def move_in_place(TinState s, int64_t v, int64_t r, int64_t c):
    """The in-place branch of a move alone (no re-rasterisation; for tests): whether v could
    move to (r, c) inside its star (then it did, and the mesh is flipped to Delaunay)."""
    cdef bint moved
    with nogil:
        moved = _move_in_place(s, v, r, c)
        _tie_pass(s)
    return moved


def legalize_all(TinState s):
    """Flip every illegal edge (Lawson) with the state's tie rule (data rules: every Delaunay
    cell triangulated to fit the surface), then re-rasterise."""
    with nogil:
        _legalize_all(s)
        _tie_all(s)
        _flush(s)


def set_mode(TinState s, int64_t mode):
    """Switch the heap priority (MODE_MAX_ERROR or MODE_SSE) and re-key every triangle (the
    second heap by max error exists only if the state was allocated in MODE_SSE)."""
    with nogil:
        _set_mode(s, mode)


def heaps_on(TinState s):
    """Keep the heaps from now on (rebuilt from the per-triangle keys) if they were off;
    returns whether they were on already."""
    cdef bint was
    with nogil:
        was = _heaps_on(s)
    return was


def heaps_off(TinState s):
    """Stop keeping the heaps (emptied): trial moves then skip their upkeep."""
    with nogil:
        _heaps_off(s)


def resum(TinState s):
    """Recompute the running total from the per-triangle sums (removes drift); returns it."""
    cdef double tot
    with nogil:
        tot = _resum(s)
    return tot


def sse_all(TinState s):
    """Eq. (1) of the whole state, triangle by triangle, without touching its accounting
    (vertex points excluded: they add 0 with the grid's heights)."""
    cdef double tot
    with nogil:
        tot = _sse_all(s)
    return tot


def mark_owned(TinState s, int64_t[:, ::1] counts):
    """``counts[y, x] += 1`` (counts: shape (H, W), int64) for every grid point, valid or
    not, each triangle owns (for tests)."""
    with nogil:
        _mark_owned(s, counts)


def hilbert_keys(const int64_t[::1] rows, const int64_t[::1] cols, int64_t[::1] out):
    """``out[i]``: position of grid point (rows[i], cols[i]) along a Hilbert curve over a
    2^16 x 2^16 square (all of shape (n,), int64)."""
    with nogil:
        _hilbert_keys(rows, cols, out)


def hull_chain(const int64_t[::1] xs, const int64_t[::1] ys, const int64_t[::1] order,
               int64_t[::1] out):
    """Andrew's monotone chain over points (xs, ys) sorted by (x, y) (``order``, shape (n,));
    strict corners only, counter-clockwise in (x, y), into ``out`` (shape (2 n + 1,)).
    Returns their count (< 3 when the points lie on one line)."""
    cdef int64_t h
    with nogil:
        h = _chain(xs, ys, order, out)
    return h


def try_move(TinState s, int64_t v, int64_t r, int64_t c, double tol):
    """Move v to (r, c) if that lowers the total by more than ``tol``; otherwise undo.

    Returns (status, delta): status 1 kept, 0 tried and undone, < 0 impossible (the codes of
    :func:`move_vertex`); delta is the kept change (0 unless kept).
    """
    cdef int64_t st
    cdef double d
    with nogil:
        st, d = _try_move(s, v, r, c, tol)
    return st, d


def relocate_pass(TinState s, const int64_t[::1] order, const int64_t[::1] dr,
                  const int64_t[::1] dc, double tol_rel, int64_t max_steps, int64_t max_trials):
    """Hill-climb each vertex of ``order`` (shape (k,), int64) over the offsets (dr, dc)
    (shape (m,), int64), first improvement.

    A vertex keeps stepping (up to ``max_steps`` accepted moves) while an offset improves the
    total by more than ``tol_rel`` of it. Stops after ``max_trials`` trial moves.

    Returns (trials, accepted, delta).
    """
    cdef int64_t tr, acc
    cdef double d
    with nogil:
        tr, acc, d = _relocate_pass(s, order, dr, dc, tol_rel, max_steps, max_trials)
    return tr, acc, d


def relocate_queue(TinState s, const int64_t[::1] dr, const int64_t[::1] dc, double tol_rel,
                   int64_t max_trials, int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh,
                   int64_t[::1] nb, int64_t[:, ::1] log, int64_t[::1] logn):
    """Relocation with a work queue ("don't look" bits): a vertex is tried again only after
    a kept move of it or of a neighbour changed the triangles it sees.

    Pops a vertex, tries the offsets (dr, dc) in order and keeps the first move that lowers
    the total by more than ``tol_rel`` of it; then the vertex and its old and new neighbours
    are queued again. Runs without the GIL (worker threads run it side by side).

    Parameters
    ----------
    queue : ndarray of shape (vcap,), int64
    inq : ndarray of shape (vcap,), uint8
    qh : ndarray of shape (2,), int64
        [head, size]; ``queue``, ``inq`` and ``qh`` persist between calls (the queue is done
        when ``qh[1] == 0``).
    nb : ndarray of shape (vcap,), int64
        Scratch.
    log : ndarray of shape (k, 3), int64
        Kept moves as (v, old row, old col) from row ``logn[0]`` on (k = 0: no log; a full
        log stops the pass).
    logn : ndarray of shape (1,), int64

    Returns
    -------
    (trials, accepted, delta)
    """
    cdef int64_t tr, acc
    cdef double d
    with nogil:
        tr, acc, d = _relocate_q(s, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, log, logn)
    return tr, acc, d


def ils_mixed(TinState s, const int64_t[::1] kick_v, const int64_t[:, ::1] kick_dr,
              const int64_t[:, ::1] kick_dc, const int64_t[:, ::1] xv, const double[:, ::1] xu,
              const int64_t[::1] dr, const int64_t[::1] dc, double tol_rel, int64_t max_trials,
              int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh, int64_t[::1] nb,
              int64_t[::1] kv, int64_t[:, ::1] log, int64_t[::1] logn, double[:, ::1] kstat):
    """Iterated local search whose iterations are local kicks or *exchange* kicks; kept only
    if the total dropped, otherwise undone exactly. Runs without the GIL.

    Iteration b with ``xv[b, 0] >= 0`` is an exchange: of the candidates ``xv[b]`` (vertex
    ids; negative entries skipped) the one whose removal costs least (:func:`removal_cost`,
    one trial each) jumps to the worst point of the largest-SSE triangle of j drawn with
    probability proportional to their SSE (``xu[b]`` in [0, 1) picks them). Other iterations
    move vertex ``kick_v[b]`` and its first ``k - 1`` neighbours by ``kick_dr[b, j],
    kick_dc[b, j]`` (moves onto taken or invalid cells are skipped). Then queue relocation
    (offsets dr, dc) repairs the neighbourhoods until it converges; if the total did not drop
    by more than ``tol_rel`` of it, every move of the iteration is undone in reverse order.

    Parameters
    ----------
    kick_v : ndarray of shape (B,), int64
    kick_dr, kick_dc : ndarray of shape (B, k), int64
    xv : ndarray of shape (B, m), int64
    xu : ndarray of shape (B, j), float64
    dr, dc : ndarray of shape (q,), int64
    queue, inq, qh, nb, log, logn
        As :func:`relocate_queue` (``log`` bounds the moves per iteration).
    kv : ndarray of shape (k,), int64
        Scratch.
    kstat : ndarray of shape (2, 3) or (0, 3), float64
        Accumulates, for local kicks (row 0) and exchanges (row 1): iterations, trials and
        the SSE gained (kept drops, positive).

    Returns
    -------
    (iterations, improved, trials, delta)
    """
    cdef int64_t it, imp, tr
    cdef double d
    with nogil:
        it, imp, tr, d = _ils_mixed(s, kick_v, kick_dr, kick_dc, xv, xu, dr, dc, tol_rel,
                                    max_trials, queue, inq, qh, nb, kv, log, logn, kstat)
    return it, imp, tr, d


def ils_batch(TinState s, kick_v, kick_dr, kick_dc, dr, dc, double tol_rel, int64_t max_trials,
              queue, inq, qh, nb, kv, log, logn):
    """:func:`ils_mixed` with local kicks only (no exchange, no statistics).

    Returns (iterations, improved, trials, delta).
    """
    B = np.shape(kick_v)[0]
    return ils_mixed(s, kick_v, kick_dr, kick_dc, np.zeros((B, 0), np.int64),
                     np.zeros((0, 1)), dr, dc, tol_rel, max_trials, queue, inq, qh, nb, kv,
                     log, logn, np.zeros((0, 3)))


def removal_cost(TinState s, int64_t v):
    """Exact SSE increase of removing vertex v (removed, measured, put back); inf if it
    cannot be removed. Needs a canonical TIN for the mesh to come back the same.

    :func:`surfopt.engine.fixed.removal_cost` is the same removal (the same ears) on fixed
    (m, 3) triangle arrays with arbitrary heights, without changing them.
    """
    cdef double d
    with nogil:
        d = _removal_cost(s, v)
    return d


def removal_costs(TinState s, const int64_t[::1] ids, double[::1] out):
    """:func:`removal_cost` of each vertex in ``ids`` (shape (k,), int64) into ``out``
    (shape (k,), float64)."""
    cdef Py_ssize_t i
    with nogil:
        for i in range(ids.shape[0]):
            out[i] = _removal_cost(s, ids[i])


def exchange_pass(TinState s, const int64_t[::1] order, int64_t max_fail, double tol_rel):
    """Move vertices (cheapest removal first, ``order``) to the candidate of the triangle at
    the top of the heap, while that pays; stop after ``max_fail`` failures. The heaps are kept
    during the pass and turned off again after it if they were off.

    Returns (trials, accepted, delta).
    """
    cdef int64_t tr, acc
    cdef double d
    with nogil:
        tr, acc, d = _exchange_pass(s, order, max_fail, tol_rel)
    return tr, acc, d


def apply_moves(TinState s, const int64_t[::1] vs, const int64_t[::1] rs,
                const int64_t[::1] cs):
    """Move vertex vs[i] to (rs[i], cs[i]) for each i (all shape (k,), int64),
    unconditionally (children of a crossover). Returns how many moves failed (target taken /
    outside)."""
    cdef int64_t bad
    with nogil:
        bad = _apply_moves(s, vs, rs, cs)
    return bad


def orient(int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t cx, int64_t cy):
    """Twice the signed area of (a, b, c); > 0 when counter-clockwise in (x, y). Exact."""
    return _orient(ax, ay, bx, by, cx, cy)


def incircle(int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t cx, int64_t cy,
             int64_t dx, int64_t dy):
    """> 0 when d is strictly inside the circle through the counter-clockwise a, b, c (exact
    in int64 for coordinates below about 30,000)."""
    return _incircle(ax, ay, bx, by, cx, cy, dx, dy)


def cell_weight(int64_t r, int64_t c):
    """The fixed pseudo-random 20-bit tie-breaking weight of grid cell (r, c)."""
    return _cell_weight(r, c)


def ils_ruin(TinState s, const int64_t[::1] seeds, const int64_t[::1] sizes, int64_t rule,
             const int64_t[::1] dr, const int64_t[::1] dc, double tol_rel, double slack,
             int64_t max_trials,
             int64_t[::1] queue, uint8_t[::1] inq, int64_t[::1] qh, int64_t[::1] nb,
             int64_t[:, ::1] log, int64_t[::1] logn, int64_t[::1] rv, int64_t[:, ::1] old,
             int64_t[::1] tl, uint8_t[::1] mark, double[::1] kstat):
    """Iterated local search by ruin-and-recreate kicks (``_tin_ruin.pxi``); runs without the GIL.

    Iteration b removes the ``sizes[b]`` movable vertices nearest vertex ``seeds[b]`` in the
    edge graph, inserts them again one by one at the worst point of the largest-SSE (``rule``
    0) or largest-error (1) triangle of the hole (rule 2: as 0, up to twice as many points,
    in the state's spare vertex slots, then the cheapest removals among them removed until
    the count is back), repairs by queue relocation (offsets dr, dc;
    ``queue, inq, qh, nb, log, logn`` as :func:`ils_mixed`), and keeps the result only if the
    total dropped by more than ``tol_rel`` of it, or rose by less than ``slack`` (an absolute
    SSE; 0: descent only), otherwise undoes it exactly.

    Parameters
    ----------
    seeds, sizes : ndarray of shape (B,), int64
    rv : ndarray of shape (kmax,), int64
        Scratch; ``kmax`` bounds ``sizes``.
    old : ndarray of shape (kmax, 3), int64
        Scratch: the ruined vertices and their cells.
    tl : ndarray of shape (L,), int64
        Scratch: the region's triangles (L >= 64 kmax is ample).
    mark : ndarray of shape (vcap,), uint8
        Scratch, all 0.
    kstat : ndarray of shape (3,) or (0,), float64
        Accumulates iterations, trials and the SSE gained.

    Returns
    -------
    (iterations, improved, trials, delta)
    """
    cdef int64_t it, imp, tr
    cdef double d
    with nogil:
        it, imp, tr, d = _ils_ruin(s, seeds, sizes, rule, dr, dc, tol_rel, slack, max_trials, queue,
                                   inq, qh, nb, log, logn, rv, old, tl, mark, kstat)
    return it, imp, tr, d


def decimate(TinState s, int64_t n_target):
    """Remove the vertex whose removal raises the total least, again and again, until
    ``n_target`` are left (each removal re-measures its neighbours' costs exactly); fixed
    vertices and strict hull corners stay. Needs a canonical state; the removed ids are left
    detached, so the state is only for reading its vertices afterwards.

    Returns
    -------
    points : ndarray of shape (k, 2), int64
        (row, col) of the vertices left (k = ``n_target`` unless fewer could go).
    evaluations : int
        Removal costs measured.
    """
    cdef int64_t cap = s.nv * 16 + 64
    hk = np.zeros(cap, np.float64)
    hv = np.zeros(cap, np.int64)
    hs = np.zeros(cap, np.int64)
    stamp = np.zeros(s.nv, np.int64)
    nb = np.zeros(s.ring.shape[0], np.int64)
    cdef double[::1] hk_ = hk
    cdef int64_t[::1] hv_ = hv, hs_ = hs, st_ = stamp, nb_ = nb
    cdef int64_t live, ev
    with nogil:
        live, ev = _decimate(s, n_target, hk_, hv_, hs_, st_, nb_)
    nv = s.nv
    attached = np.asarray(s.v_edge)[:nv] >= 0
    pts = np.c_[np.asarray(s.vr)[:nv][attached], np.asarray(s.vc)[:nv][attached]]
    return pts, ev
