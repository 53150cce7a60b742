# Header-only exact geometric predicates on grid points (int64 arithmetic, no round-off),
# shared by the TIN engine (surfopt.engine._tin) and the kernels on fixed triangulations.
#
# Cocircular ties are broken, when tie != 0, by a fixed pseudo-random perturbation of each grid
# cell's lifting (a regular triangulation with infinitesimal weights), so the triangulation is a
# function of the vertex set alone. The TIN engine passes tie != 0 only for its blind rule
# (TIE_BLIND); its data rules leave exact ties to the tie pass (_tin_ties.pxi).
#
#   _orient(ax, ay, bx, by, cx, cy) -> int64      twice the signed area (> 0: ccw in (x, y))
#   _incircle(ax, ay, bx, by, cx, cy, dx, dy)     > 0: d strictly inside circle(a, b, c)
#   _cell_weight(r, c) -> int64                   the 20-bit tie-breaking weight of a cell
#   incircle_ids(vr, vc, tie, a, b, c, d)         in-circle of vertex ids, with the tie rule
#   ear_ok(vr, vc, tie, P, k, j, strict) -> bint  P[j], P[j+1], P[j+2] is a clippable ear
#   pick_ear(vr, vc, tie, P, k) -> int64          the ear every vertex removal clips next
#
# Integer overflow wraps (the build passes -fwrapv), as numba's int64 did; the in-circle
# determinant is exact for coordinates below about 30,000 (degree-4 terms).

cimport cython
from libc.stdint cimport int64_t, uint64_t


cdef inline int64_t _orient(int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t cx,
                            int64_t cy) noexcept nogil:
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


cdef inline int64_t _lift_det(int64_t adx, int64_t ady, int64_t bdx, int64_t bdy, int64_t cdx,
                              int64_t cdy, int64_t la, int64_t lb, int64_t lc) noexcept nogil:
    # The in-circle determinant of a, b, c against d (coordinates relative to d) for the
    # liftings la, lb, lc (relative to d's).
    return (la * (bdx * cdy - cdx * bdy) + lb * (cdx * ady - adx * cdy)
            + lc * (adx * bdy - bdx * ady))


cdef inline int64_t _incircle(int64_t ax, int64_t ay, int64_t bx, int64_t by, int64_t cx,
                              int64_t cy, int64_t dx, int64_t dy) noexcept nogil:
    cdef int64_t adx = ax - dx
    cdef int64_t ady = ay - dy
    cdef int64_t bdx = bx - dx
    cdef int64_t bdy = by - dy
    cdef int64_t cdx = cx - dx
    cdef int64_t cdy = cy - dy
    return _lift_det(adx, ady, bdx, bdy, cdx, cdy, adx * adx + ady * ady,
                     bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy)


cdef inline int64_t _cell_weight(int64_t r, int64_t c) noexcept nogil:
    # uint64 arithmetic wraps, as numba's np.uint64 did.
    cdef uint64_t h = (<uint64_t>r) * <uint64_t>0x9E3779B97F4A7C15ULL + \
        (<uint64_t>c) * <uint64_t>0xC2B2AE3D27D4EB4FULL
    h ^= h >> 29
    h *= <uint64_t>0xBF58476D1CE4E5B9ULL
    h ^= h >> 32
    return <int64_t>(h & <uint64_t>0xFFFFF)


cdef inline int64_t incircle_ids(const int64_t[::1] vr, const int64_t[::1] vc, int64_t tie,
                                 int64_t a, int64_t b, int64_t c, int64_t d) noexcept nogil:
    # With tie (a canonical mesh) an exact zero (cocircular) is resolved by lifting each point
    # to x^2 + y^2 + eps * w(point) with _cell_weight: the sign of the eps term.
    cdef int64_t ax = vc[a], ay = vr[a], bx = vc[b], by = vr[b]
    cdef int64_t cx = vc[c], cy = vr[c], dx = vc[d], dy = vr[d]
    cdef int64_t det = _incircle(ax, ay, bx, by, cx, cy, dx, dy)
    if det != 0 or tie == 0:
        return det
    cdef int64_t wd = _cell_weight(dy, dx)
    return _lift_det(ax - dx, ay - dy, bx - dx, by - dy, cx - dx, cy - dy,
                     _cell_weight(ay, ax) - wd, _cell_weight(by, bx) - wd,
                     _cell_weight(cy, cx) - wd)


@cython.cdivision(True)
cdef inline bint ear_ok(const int64_t[::1] vr, const int64_t[::1] vc, int64_t tie,
                        const int64_t[::1] P, int64_t k, int64_t j, bint strict) noexcept nogil:
    # The ear must turn left; with strict no other polygon vertex may lie strictly inside its
    # circumcircle (the Delaunay criterion, ties as incircle_ids), otherwise none may lie in
    # the closed triangle (a fallback that exact arithmetic never needs). k > 0 always, and
    # every index is >= 0, so C's % gives Python's.
    cdef int64_t a = P[j]
    cdef int64_t b = P[(j + 1) % k]
    cdef int64_t c = P[(j + 2) % k]
    cdef int64_t ax = vc[a], ay = vr[a], bx = vc[b], by = vr[b], cx = vc[c], cy = vr[c]
    cdef int64_t i, q, qx, qy
    if _orient(ax, ay, bx, by, cx, cy) <= 0:
        return False
    for i in range(k - 3):
        q = P[(j + 3 + i) % k]
        qx = vc[q]
        qy = vr[q]
        if strict:
            if incircle_ids(vr, vc, tie, a, b, c, q) > 0:
                return False
        elif (_orient(ax, ay, bx, by, qx, qy) >= 0 and _orient(bx, by, cx, cy, qx, qy) >= 0
              and _orient(cx, cy, ax, ay, qx, qy) >= 0):
            return False
    return True


cdef inline int64_t pick_ear(const int64_t[::1] vr, const int64_t[::1] vc, int64_t tie,
                             const int64_t[::1] P, int64_t k) noexcept nogil:
    # The first ear that passes ear_ok strictly, else the first that passes its fallback;
    # -1 when none does.
    cdef int64_t i
    for i in range(k):
        if ear_ok(vr, vc, tie, P, k, i, True):
            return i
    for i in range(k):
        if ear_ok(vr, vc, tie, P, k, i, False):
            return i
    return -1
