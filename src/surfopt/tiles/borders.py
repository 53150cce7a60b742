"""The vertices of the shared segments, chosen once for both neighbouring tiles.

Along a segment the stitched mesh is the polyline through its vertices (both tiles have those
edges), so a grid point on it is interpolated between the two vertices around it: a 1-D
problem. Each segment runs a 1-D greedy insertion of its worst point (the max-error rule of
greedy / delatin); the keys of all segments' insertions are ranked together and the ``budget``
largest are taken, so vertices go where the border profile errs most, not by length. The first
and last valid point of a segment are always vertices: the tiles' hulls meet there.
"""

from __future__ import annotations

import heapq

import numpy as np


def line_greedy(z: np.ndarray, valid: np.ndarray, cap: int):
    """1-D greedy insertion on one profile.

    Parameters
    ----------
    z : ndarray of shape (m,), float64
    valid : ndarray of shape (m,), bool
    cap : int
        The most insertions to make.

    Returns
    -------
    ends : ndarray of shape (0..2,), int64
        The first and last valid offsets (always vertices).
    order : ndarray of shape (k,), int64
        Offsets inserted, in order.
    keys : ndarray of shape (k,), float64
        Max abs error of the profile just before each insertion, made non-increasing.
    """
    p = np.flatnonzero(valid)
    if len(p) == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    ends = np.unique([p[0], p[-1]]).astype(np.int64)
    heap = []

    def push(a, b):
        inner = p[(p > a) & (p < b)]
        if len(inner) == 0:
            return
        t = (inner - a) / (b - a)
        d = np.abs(z[inner] - (z[a] + t * (z[b] - z[a])))
        w = int(np.argmax(d))
        if d[w] > 0:
            heapq.heappush(heap, (-float(d[w]), int(inner[w]), a, b))

    if len(ends) == 2:
        push(int(ends[0]), int(ends[1]))
    order, keys = [], []
    while heap and len(order) < cap:
        # the max-error point over the whole profile is the top of the heap
        negk, m, a, b = heapq.heappop(heap)
        order.append(m)
        keys.append(-negk)
        push(a, m)
        push(m, b)
    keys = np.minimum.accumulate(np.array(keys, dtype=np.float64)) if keys else np.zeros(0)
    return ends, np.array(order, dtype=np.int64), keys


def choose(profiles, budget: int):
    """Vertices of every segment, ``budget`` of them beyond the segments' ends in total.

    Parameters
    ----------
    profiles : list of (z, valid) pairs of 1-D arrays
    budget : int

    Returns
    -------
    list of ndarray of int64
        Sorted vertex offsets of each segment.
    """
    budget = max(0, int(budget))
    total = max(1, sum(len(z) for z, _ in profiles))
    # a segment gets at most a few times its share by length: enough for the ranking to move
    # vertices to rough borders, without running every profile to the whole budget
    runs = [line_greedy(z, v, min(budget, 4 * budget * len(z) // total + 16)) for z, v in profiles]
    # rank all insertions by key (ties: segment, then insertion order); take the top ``budget``
    rank = [(-float(k), s, q) for s, (_, _, keys) in enumerate(runs) for q, k in enumerate(keys)]
    rank.sort()
    take = np.zeros(len(runs), dtype=np.int64)
    for _, s, _ in rank[:budget]:
        take[s] += 1
    return [np.unique(np.r_[e, o[: take[s]]]).astype(np.int64) for s, (e, o, _) in enumerate(runs)]


def profile_error(z: np.ndarray, valid: np.ndarray, verts: np.ndarray) -> tuple[float, float]:
    """Eq. (1) along a segment: SSE and max abs error of its valid points against the polyline
    through ``verts`` (sorted offsets); points outside ``verts``' span are no data."""
    if len(verts) == 0:
        return 0.0, 0.0
    p = np.flatnonzero(valid)
    zi = np.interp(p.astype(np.float64), verts.astype(np.float64), z[verts])
    d = z[p] - zi
    return float(d @ d), float(np.abs(d).max(initial=0.0))
