# Binary max-heaps of triangles keyed by a float array (positions kept for O(log m) removal).
# Part of _tin.pyx (one compilation unit, so the heap calls inline into the kernels).


cdef inline void _h_up(int64_t[::1] heap, int64_t[::1] pos, const double[::1] key,
                       int64_t i) noexcept nogil:
    cdef int64_t t = heap[i]
    cdef double k = key[t]
    cdef int64_t p, u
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


cdef inline bint _h_down(int64_t[::1] heap, int64_t[::1] pos, const double[::1] key, int64_t i,
                         int64_t n) noexcept nogil:
    cdef int64_t t = heap[i]
    cdef double k = key[t]
    cdef int64_t i0 = i
    cdef int64_t c, u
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


cdef inline void _h_push(int64_t[::1] heap, int64_t[::1] pos, const double[::1] key,
                         int64_t* n, int64_t t) noexcept nogil:
    cdef int64_t i = n[0]
    n[0] = i + 1
    heap[i] = t
    pos[t] = i
    _h_up(heap, pos, key, i)


cdef inline void _h_remove(int64_t[::1] heap, int64_t[::1] pos, const double[::1] key,
                           int64_t* n, int64_t t) noexcept nogil:
    cdef int64_t i = pos[t]
    cdef int64_t m = n[0] - 1
    cdef int64_t u
    n[0] = m
    pos[t] = -1
    if i != m:
        u = heap[m]
        heap[i] = u
        pos[u] = i
        if not _h_down(heap, pos, key, i, m):
            _h_up(heap, pos, key, i)
