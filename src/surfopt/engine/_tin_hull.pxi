# The convex hull of grid points (Andrew's monotone chain). Part of _tin.pyx.


cdef inline int64_t _hull_push(const int64_t[::1] xs, const int64_t[::1] ys, int64_t[::1] out,
                               int64_t k, int64_t floor_, int64_t p) noexcept nogil:
    # Append point p to the chain out[:k], first dropping points that do not turn strictly
    # left (never below floor_); returns the new length.
    while k >= floor_ and _orient(xs[out[k - 2]], ys[out[k - 2]], xs[out[k - 1]],
                                  ys[out[k - 1]], xs[p], ys[p]) <= 0:
        k -= 1
    out[k] = p
    return k + 1


cdef int64_t _chain(const int64_t[::1] xs, const int64_t[::1] ys, const int64_t[::1] order,
                    int64_t[::1] out) noexcept nogil:
    # Strict corners counter-clockwise in (x, y) of points sorted by (x, y), into out (2 n + 1
    # slots); returns their count (< 3 when the points lie on one line).
    cdef int64_t n = order.shape[0]
    cdef int64_t k = 0
    cdef int64_t i, lower
    for i in range(n):  # lower chain
        k = _hull_push(xs, ys, out, k, 2, order[i])
    lower = k + 1
    for i in range(n - 2, -1, -1):  # upper chain
        k = _hull_push(xs, ys, out, k, lower, order[i])
    return k - 1  # the last point is the first again
