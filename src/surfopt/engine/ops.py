"""Public kernels of the incremental engine: build, insert, greedy, remove, move, totals."""

from __future__ import annotations

import numpy as np
from numba import njit

from .heap import _h_push, _h_remove
from .raster import owns_edge, plane, span_next, span_start, tri_sum
from .state import EHEAP_N, HEAP_N, HEAPED, JOURNAL, JOURNAL_ON, MODE, MODE_SSE, NT, NV, PEND_N
from .topology import (
    _insert_geom,
    _legalize_all,
    _locate,
    _move_geom,
    _new_tri,
    _relabel,
    _remove_geom,
    _set_tri,
    _sorted3,
)


@njit(cache=True, _nrt=False, inline="always")
def _tri_corners(s, t):
    """Corners of triangle t (ids and col, row) and which of its edges it owns."""
    tv, he, vr, vc = s.tv, s.he, s.vr, s.vc
    e = 3 * t
    a = tv[e]
    b = tv[e + 1]
    c = tv[e + 2]
    x0, y0, x1, y1, x2, y2 = vc[a], vr[a], vc[b], vr[b], vc[c], vr[c]
    i0 = owns_edge(he[e] < 0, x1 - x0, y1 - y0)
    i1 = owns_edge(he[e + 1] < 0, x2 - x1, y2 - y1)
    i2 = owns_edge(he[e + 2] < 0, x0 - x2, y0 - y2)
    return a, b, c, x0, y0, x1, y1, x2, y2, i0, i1, i2


@njit(cache=True, _nrt=False)
def _raster(s, t):
    """Per-triangle SSE, owned point count, candidate and priority of triangle t; re-queue it.

    The points are those :mod:`surfopt.engine.raster` gives the triangle (its one rule).
    """
    z, valid = s.z, s.valid
    H, W = z.shape
    a, b, c, x0, y0, x1, y1, x2, y2, i0, i1, i2 = _tri_corners(s, t)
    z0 = s.vz[a]
    gx, gy = plane(x0, y0, z0, x1, y1, s.vz[b], x2, y2, s.vz[c])
    ylo, yhi, w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, W)
    best = -1.0
    br = -1
    bc = -1
    ssum = 0.0
    npts = 0
    for y in range(ylo, yhi + 1):
        lo, hi, w = span_next(x0, y0, x1, y1, x2, y2, y, w)
        if lo > hi:
            continue
        base = z0 + gy * (y - y0) - gx * x0
        uy = np.uint64(y)
        for x in range(np.uint64(lo), np.uint64(hi + 1)):
            if not valid[uy, x]:
                continue
            d = z[uy, x] - (base + gx * x)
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
    if npts > 0 and s.cnt[HEAPED]:
        _h_push(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
        if s.epos.shape[0] > 0:
            _h_push(s.eheap, s.epos, s.t_err, s.cnt, EHEAP_N, t)


def sse_all(s):
    """Eq. (1) of the whole state, triangle by triangle, without touching its accounting
    (vertex points excluded: they add 0 with the grid's heights)."""
    return _sse_all(s, _NO_MAP)


_NO_MAP = np.empty((0, 0))


@njit(cache=True, _nrt=False)
def _sse_all(s, empty):
    total = 0.0
    for t in range(s.cnt[NT]):
        if s.tv[3 * t] >= 0:
            a, b, c, x0, y0, x1, y1, x2, y2, i0, i1, i2 = _tri_corners(s, t)
            ssum, _, _, _, _ = tri_sum(
                s.z,
                s.valid,
                x0,
                y0,
                s.vz[a],
                x1,
                y1,
                s.vz[b],
                x2,
                y2,
                s.vz[c],
                i0,
                i1,
                i2,
                empty,
                False,
            )
            total += ssum
    return total


@njit(cache=True, _nrt=False)
def mark_owned(s, counts):
    """counts[y, x] += 1 for every grid point (valid or not) each triangle owns (for tests)."""
    H, W = counts.shape
    for t in range(s.cnt[NT]):
        if s.tv[3 * t] < 0:
            continue
        a, b, c, x0, y0, x1, y1, x2, y2, i0, i1, i2 = _tri_corners(s, t)
        ylo, yhi, w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, W)
        for y in range(ylo, yhi + 1):
            lo, hi, w = span_next(x0, y0, x1, y1, x2, y2, y, w)
            for x in range(lo, hi + 1):
                counts[y, x] += 1


@njit(cache=True, _nrt=False)
def _flush(s):
    """Re-rasterise every triangle the last operations changed."""
    for i in range(s.cnt[PEND_N]):
        t = s.pending[i]
        s.dirty[t] = 0
        if s.tv[3 * t] >= 0:
            _raster(s, t)
    s.cnt[PEND_N] = 0


@njit(cache=True, _nrt=False, inline="always")
def journal_on(s):
    """Start a trial's journal: the triangles the next operation changes are noted with their
    measurements, so that :func:`flush_journal` after the undo need not measure them again."""
    s.cnt[JOURNAL] = 0
    s.cnt[JOURNAL_ON] = 1


@njit(cache=True, _nrt=False, inline="always")
def journal_off(s):
    """Stop noting triangles (the entries stay for :func:`flush_journal`)."""
    s.cnt[JOURNAL_ON] = 0


@njit(cache=True, _nrt=False)
def _restore(s, t):
    """Give triangle t the measurements the journal noted for its corners, if it holds
    them (each entry once); whether it did."""
    e = 3 * t
    a, b, c = _sorted3(s.tv[e], s.tv[e + 1], s.tv[e + 2])
    ji, jf = s.jint, s.jflt
    for k in range(s.cnt[JOURNAL]):
        if ji[k, 0] != a or ji[k, 1] != b or ji[k, 2] != c:
            continue
        ji[k, 0] = -1
        ssum = jf[k, 0]
        npts = ji[k, 3]
        s.t_sse[t] = ssum
        s.t_npts[t] = npts
        s.tot[0] += ssum
        s.tot[1] += ssum
        s.cand_r[t] = ji[k, 4]
        s.cand_c[t] = ji[k, 5]
        s.t_err[t] = jf[k, 1]
        s.t_key[t] = jf[k, 2]
        if npts > 0 and s.cnt[HEAPED]:
            _h_push(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
            if s.epos.shape[0] > 0:
                _h_push(s.eheap, s.epos, s.t_err, s.cnt, EHEAP_N, t)
        return True
    return False


@njit(cache=True, _nrt=False)
def flush_journal(s):
    """:func:`_flush` after undoing a trial: a triangle with the corners of one the trial's
    journal noted (the mesh is the one from before the trial, a function of its vertices) gets
    the noted measurements instead of a new rasterisation. Empties the journal."""
    for i in range(s.cnt[PEND_N]):
        t = s.pending[i]
        s.dirty[t] = 0
        if s.tv[3 * t] >= 0 and not _restore(s, t):
            _raster(s, t)
    s.cnt[PEND_N] = 0
    s.cnt[JOURNAL] = 0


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
def legalize_all(s):
    """Flip every illegal edge (Lawson) with the state's tie rule, then re-rasterise."""
    _legalize_all(s)
    _flush(s)


@njit(cache=True, _nrt=False)
def add_vertex_raw(s, r, c):
    """Append a vertex without triangulating it (only to set up the hull polygon)."""
    v = s.cnt[NV]
    s.cnt[NV] = v + 1
    s.vr[v] = r
    s.vc[v] = c
    s.vz[v] = s.z[r, c]
    if s.vmap.shape[0] > 0:
        s.vmap[r * s.z.shape[1] + c] = v
    return v


@njit(cache=True, _nrt=False)
def add_vertices(s, rows, cols):
    """:func:`add_vertex_raw` of each point (the hull polygon before :func:`init_fan`)."""
    for i in range(rows.shape[0]):
        add_vertex_raw(s, rows[i], cols[i])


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
def heaps_on(s):
    """Keep the heaps from now on (rebuilt from the per-triangle keys) if they were off;
    returns whether they were on already."""
    if s.cnt[HEAPED]:
        return True
    s.cnt[HEAPED] = 1
    for t in range(s.cnt[NT]):
        if s.tv[3 * t] >= 0 and s.t_npts[t] > 0:
            _h_push(s.heap, s.hpos, s.t_key, s.cnt, HEAP_N, t)
            if s.epos.shape[0] > 0:
                _h_push(s.eheap, s.epos, s.t_err, s.cnt, EHEAP_N, t)
    return False


@njit(cache=True, _nrt=False)
def heaps_off(s):
    """Stop keeping the heaps (emptied): trial moves then skip their upkeep."""
    s.cnt[HEAPED] = 0
    for i in range(s.cnt[HEAP_N]):
        s.hpos[s.heap[i]] = -1
    for i in range(s.cnt[EHEAP_N]):
        s.epos[s.eheap[i]] = -1
    s.cnt[HEAP_N] = 0
    s.cnt[EHEAP_N] = 0


@njit(cache=True, _nrt=False)
def greedy_run(s, n_target, stop_err):
    """Insert the best candidate until ``n_target`` vertices, no candidate is left, or the
    largest abs error is <= ``stop_err`` (pass a negative value for no threshold); turns the
    heaps on (:func:`heaps_on`)."""
    heaps_on(s)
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
def move_vertex(s, v, r, c):
    """Move vertex v to grid point (r, c) (remove + insert, same id) and re-rasterise.

    Returns 0 or a negative code (see :func:`_move_geom`); ``s.tot[1]`` is the exact change of
    the total.
    """
    s.tot[1] = 0.0
    code = _move_geom(s, v, r, c)
    _flush(s)
    return code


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
        if s.cnt[HEAPED]:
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
