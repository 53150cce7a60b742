"""Binary max-heaps of triangles keyed by a float array (positions kept for O(log m) removal)."""

from __future__ import annotations

from numba import njit


@njit(cache=True, _nrt=False)
def _h_up(heap, pos, key, i):
    t = heap[i]
    k = key[t]
    while i > 0:
        p = (i - 1) >> 1
        u = heap[p]
        if key[u] >= k:
            break
        heap[i] = u
        pos[u] = i
        i = p
    heap[i] = t
    pos[t] = i


@njit(cache=True, _nrt=False)
def _h_down(heap, pos, key, i, n):
    t = heap[i]
    k = key[t]
    i0 = i
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and key[heap[c + 1]] > key[heap[c]]:
            c += 1
        u = heap[c]
        if key[u] <= k:
            break
        heap[i] = u
        pos[u] = i
        i = c
    heap[i] = t
    pos[t] = i
    return i > i0


@njit(cache=True, _nrt=False)
def _h_push(heap, pos, key, cnt, ci, t):
    i = cnt[ci]
    cnt[ci] = i + 1
    heap[i] = t
    pos[t] = i
    _h_up(heap, pos, key, i)


@njit(cache=True, _nrt=False)
def _h_remove(heap, pos, key, cnt, ci, t):
    i = pos[t]
    n = cnt[ci] - 1
    cnt[ci] = n
    pos[t] = -1
    if i != n:
        u = heap[n]
        heap[i] = u
        pos[u] = i
        if not _h_down(heap, pos, key, i, n):
            _h_up(heap, pos, key, i)
