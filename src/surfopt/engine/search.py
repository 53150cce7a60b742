"""Local-search kernels for optimizers, on a canonical state (where undo is exact).

Moving a vertex back restores the mesh, and so the SSE, exactly, so "try, then undo if not
better" is a true trial.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .ops import _flush, flush_journal, heaps_off, heaps_on, journal_off, journal_on
from .state import HEAP_N, NT, NV
from .topology import _insert_as, _locate, _move_geom, _remove_geom, star_of


@njit(cache=True, _nrt=False)
def try_move(s, v, r, c, tol):
    """Move v to (r, c) if that lowers the total by more than ``tol``; otherwise undo.

    Returns (status, delta): status 1 kept, 0 tried and undone, < 0 impossible (codes of
    :func:`_move_geom`); delta is the kept change (0 unless kept).
    """
    r0 = s.vr[v]
    c0 = s.vc[v]
    s.tot[1] = 0.0
    journal_on(s)
    code = _move_geom(s, v, r, c)
    journal_off(s)
    _flush(s)
    if code < 0:
        return code, 0.0
    d = s.tot[1]
    if d < -tol:
        return 1, d
    # Moving back restores the mesh (canonical), so the journal has the old measurements.
    _move_geom(s, v, r0, c0)
    flush_journal(s)
    return 0, 0.0


@njit(cache=True, _nrt=False)
def relocate_pass(s, order, dr, dc, tol_rel, max_steps, max_trials):
    """Hill-climb each vertex of ``order`` over the offsets (dr, dc), first improvement.

    A vertex keeps stepping (up to ``max_steps`` accepted moves) while an offset improves the
    total by more than ``tol_rel`` of it. Stops after ``max_trials`` trial moves.

    Returns (trials, accepted, delta).
    """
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
                if not _free_cell(s, r, c):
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
    buf, n, on_hull = star_of(s, v)
    for i in range(n):
        e = buf[i]
        out[i] = s.tv[e - e % 3 + (e + 1) % 3]
    if on_hull:
        e = buf[n - 1]
        out[n] = s.tv[e - e % 3 + (e + 2) % 3]
        n += 1
    return n


@njit(cache=True, _nrt=False, inline="always")
def _kept(s, v, r0, c0, m, nb, queue, inq, qh, log, logn):
    """After a kept move of v from (r0, c0): log it (when ``log`` has rows) and queue v, its
    old neighbours ``nb[:m]`` and its new ones (``nb`` is overwritten)."""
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


@njit(cache=True, _nrt=False, inline="always")
def _free_cell(s, r, c):
    """Whether grid point (r, c) is in the grid, valid and not a vertex (a move target)."""
    H, W = s.z.shape
    if r < 0 or r >= H or c < 0 or c >= W:
        return False
    return s.valid[r, c] and s.vmap[r * W + c] < 0


@njit(cache=True, _nrt=False)
def _relocate_q(s, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, log, logn):
    """:func:`relocate_queue`, also appending each kept move (v, old row, old col) to ``log``
    (shape (k, 3); ``logn[0]`` entries used) while there is room."""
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
            st, d = try_move(s, v, r, c, tol_rel * abs(s.tot[0]))
            if st == 1:
                acc += 1
                total += d
                _kept(s, v, r0, c0, m, nb, queue, inq, qh, log, logn)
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

    A Python entry point to :func:`ils_mixed` without exchange kicks.

    Returns (iterations, improved, trials, delta).
    """
    xv = np.zeros((kick_v.shape[0], 0), np.int64)  # no exchange kicks
    return ils_mixed(
        s, kick_v, kick_dr, kick_dc, xv, np.zeros((0, 1)), dr, dc, tol_rel, max_trials,
        queue, inq, qh, nb, kv, log, logn, np.zeros((0, 3)),
    )  # fmt: skip


@njit(cache=True, _nrt=False)
def ils_mixed(
    s, kick_v, kick_dr, kick_dc, xv, xu, dr, dc, tol_rel, max_trials,
    queue, inq, qh, nb, kv, log, logn, kstat,
):  # fmt: skip
    """:func:`ils_batch` whose iterations may also be *exchange* kicks.

    Iteration b with ``xv[b, 0] >= 0`` (``xv`` (B, m) i8, ``xu`` (B, j) f8) is an exchange: of
    the candidates ``xv[b]`` (vertex ids; negative entries skipped) the one whose removal costs
    least (:func:`removal_cost`, one trial each) jumps to the worst point of the largest-SSE
    triangle of j drawn with probability proportional to their SSE (``xu[b]`` in [0, 1) picks
    them), then the queue relocation repairs both neighbourhoods; kept only if the total
    dropped, otherwise undone exactly, as a local kick. This moves vertex density across the surface, which kicks of a
    few cells cannot. Other iterations are :func:`ils_batch`'s local kicks. ``kstat`` (2, 3)
    f8 accumulates, for local kicks (row 0) and exchanges (row 1): iterations, trials and the
    SSE gained (kept drops, positive).

    Returns (iterations, improved, trials, delta).
    """
    trials = 0
    improved = 0
    total = 0.0
    it = 0
    kk = kick_dr.shape[1]
    for b in range(kick_v.shape[0]):
        if trials >= max_trials:
            break
        ex = xv.shape[1] > 0 and xv[b, 0] >= 0
        if trials + (xv.shape[1] + 1 if ex else kk) > max_trials:
            break  # the kick alone could overrun the trial budget
        it += 1
        e0 = s.tot[0]
        t_start = trials
        logn[0] = 0
        if ex:
            trials += _exchange_kick(s, xv, xu, b, queue, inq, qh, nb, log, logn)
        else:
            v0 = kick_v[b]
            if v0 >= s.cnt[NV] or s.vfix[v0]:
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
        tr, _, _ = _relocate_q(
            s, dr, dc, tol_rel, max_trials - trials, queue, inq, qh, nb, log, logn
        )
        trials += tr
        while qh[1] > 0:  # drain what is left (trial budget or log full)
            inq[queue[qh[0]]] = 0
            qh[0] = (qh[0] + 1) % queue.shape[0]
            qh[1] -= 1
        d = s.tot[0] - e0
        kept = d < -tol_rel * abs(e0)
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
            kstat[row, 1] += trials - t_start
            if kept:
                kstat[row, 2] -= d
    return it, improved, trials, total


@njit(cache=True, _nrt=False, inline="always")
def _open_tri(s, t):
    """Whether triangle t is live and has a corner that may move."""
    e = 3 * t
    a = s.tv[e]
    if a < 0:
        return False
    return not (s.vfix[a] and s.vfix[s.tv[e + 1]] and s.vfix[s.tv[e + 2]])


@njit(cache=True, _nrt=False)
def _pick_triangle(s, u):
    """A live triangle with a movable corner, drawn with probability proportional to its SSE
    (u in [0, 1)); -1 if every such triangle is exact. (A region worker's copy has every
    vertex outside its region fixed, so its exchanges stay in and around its region.)"""
    tot = 0.0
    for t in range(s.cnt[NT]):
        if _open_tri(s, t):
            tot += s.t_sse[t]
    if not tot > 0:
        return -1
    x = u * tot
    last = -1
    for t in range(s.cnt[NT]):
        if s.t_sse[t] > 0 and _open_tri(s, t):
            last = t
            x -= s.t_sse[t]
            if x < 0:
                return t
    return last


@njit(cache=True, _nrt=False)
def _exchange_kick(s, xv, xu, b, queue, inq, qh, nb, log, logn):
    """The exchange kick of :func:`ils_mixed` iteration b. Returns the trials it spent."""
    trials = 0
    bv = -1
    bcost = np.inf
    for j in range(xv.shape[1]):
        v = xv[b, j]
        if v < 0 or v >= s.cnt[NV] or s.vfix[v]:
            continue
        trials += 1
        cost = removal_cost(s, v)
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


@njit(cache=True, _nrt=False)
def removal_cost(s, v):
    """Exact SSE increase of removing vertex v (removed, measured, put back); inf if it cannot
    be removed. Needs a canonical TIN for the mesh to come back the same.

    The TinState form; :func:`surfopt.engine.fixed.removal_cost` is the same removal (the same
    ears, :func:`surfopt.engine.predicates.pick_ear`) on fixed (m, 3) triangle arrays with
    arbitrary heights, without changing them (its docstring says why both exist)."""
    r0 = s.vr[v]
    c0 = s.vc[v]
    s.tot[1] = 0.0
    journal_on(s)
    t = _remove_geom(s, v)
    journal_off(s)
    if t < 0:
        return np.inf
    _flush(s)
    d = s.tot[1]
    _insert_as(s, _locate(s, r0, c0, t), r0, c0, v)
    flush_journal(s)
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

    The heaps are kept during the pass (:func:`heaps_on`) and turned off again after it if
    they were off.

    Returns (trials, accepted, delta).
    """
    was_on = heaps_on(s)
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
    if not was_on:
        heaps_off(s)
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
