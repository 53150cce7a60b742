# Header-only edge-flip topology on (m, 3) triangle arrays, shared by the data-dependent flips
# (surfopt.engine._ddt) and the model search (surfopt.engine._model).
#
# tv[t, j]: counter-clockwise vertex ids; tn[t, e]: the triangle across the edge opposite
# corner e (from corner e+1 to corner e+2), -1 on the hull. An edge to examine is the code
# 3 t + e on a stack, marked in in_stack (one byte per code). Every index here is >= 0, so the
# divisions are C's (cdivision) without changing a result.
#
#   corner_of(tv, u, t_from) -> int64      corner of u not shared with t_from (-1: none)
#   set_nbr(tn, u, old, new)               in u (may be -1), neighbour old becomes new
#   quad(tv, tn, t, e) -> Quad             the quadrilateral around edge e of t
#   flip_edge(tv, tn, t, e) -> Quad        flip it: t = (a, b, d), u = (a, d, c)
#   push_outer(tn, t, u, stack, top, in_stack) -> top
#   pop_edge(stack, top, in_stack) -> (top, t, e)
#   orient_i(vr, vc, a, b, c) -> int64     twice the signed area on integer vertices

cimport cython
from libc.stdint cimport int64_t, uint8_t


cdef struct Quad:
    # t = (a, b, c), its neighbour u holds b, c and d; n_xy: the triangle across outer edge
    # x-y (-1 on the hull)
    int64_t u
    int64_t a
    int64_t b
    int64_t c
    int64_t d
    int64_t n_ab
    int64_t n_ca
    int64_t n_bd
    int64_t n_dc


cdef inline int64_t corner_of(int64_t[:, ::1] tv, int64_t u, int64_t t_from) noexcept nogil:
    cdef int64_t j, w
    for j in range(3):
        w = tv[u, j]
        if w != tv[t_from, 0] and w != tv[t_from, 1] and w != tv[t_from, 2]:
            return j
    return -1


cdef inline void set_nbr(int64_t[:, ::1] tn, int64_t u, int64_t old, int64_t new) noexcept nogil:
    cdef int64_t j
    if u < 0:
        return
    for j in range(3):
        if tn[u, j] == old:
            tn[u, j] = new
            return


@cython.cdivision(True)
cdef inline Quad quad(int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t t, int64_t e) noexcept nogil:
    cdef Quad q
    cdef int64_t jb = 0, jc = 0, k
    q.u = tn[t, e]
    q.a = tv[t, e]
    q.b = tv[t, (e + 1) % 3]
    q.c = tv[t, (e + 2) % 3]
    q.d = tv[q.u, corner_of(tv, q.u, t)]
    for k in range(3):
        if tv[q.u, k] == q.b:
            jb = k
        elif tv[q.u, k] == q.c:
            jc = k
    q.n_ab = tn[t, (e + 2) % 3]
    q.n_ca = tn[t, (e + 1) % 3]
    q.n_bd = tn[q.u, jc]
    q.n_dc = tn[q.u, jb]
    return q


cdef inline Quad flip_edge(int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t t,
                           int64_t e) noexcept nogil:
    # The caller checked convexity.
    cdef Quad q = quad(tv, tn, t, e)
    cdef int64_t u = q.u
    tv[t, 0] = q.a
    tv[t, 1] = q.b
    tv[t, 2] = q.d
    tn[t, 0] = q.n_bd
    tn[t, 1] = u
    tn[t, 2] = q.n_ab
    tv[u, 0] = q.a
    tv[u, 1] = q.d
    tv[u, 2] = q.c
    tn[u, 0] = q.n_dc
    tn[u, 1] = q.n_ca
    tn[u, 2] = t
    set_nbr(tn, q.n_bd, u, t)  # b-d used to border u, now borders t
    set_nbr(tn, q.n_ca, t, u)  # c-a used to border t, now borders u
    return q


cdef inline int64_t _push1(int64_t[:, ::1] tn, int64_t tt, int64_t ee, int64_t[::1] stack,
                           int64_t top, uint8_t[::1] in_stack) noexcept nogil:
    cdef int64_t cd
    if tn[tt, ee] < 0:
        return top
    cd = 3 * tt + ee
    if not in_stack[cd]:
        in_stack[cd] = 1
        stack[top] = cd
        top += 1
    return top


cdef inline int64_t push_outer(int64_t[:, ::1] tn, int64_t t, int64_t u, int64_t[::1] stack,
                               int64_t top, uint8_t[::1] in_stack) noexcept nogil:
    # After a flip into (t, u) = ((a, b, d), (a, d, c)): the quad's four outer edges.
    top = _push1(tn, t, 0, stack, top, in_stack)
    top = _push1(tn, t, 2, stack, top, in_stack)
    top = _push1(tn, u, 0, stack, top, in_stack)
    return _push1(tn, u, 1, stack, top, in_stack)


@cython.cdivision(True)
cdef inline (int64_t, int64_t, int64_t) pop_edge(int64_t[::1] stack, int64_t top,
                                                 uint8_t[::1] in_stack) noexcept nogil:
    cdef int64_t code
    top -= 1
    code = stack[top]
    in_stack[code] = 0
    return top, code // 3, code % 3


cdef inline int64_t orient_i(const int64_t[::1] vr, const int64_t[::1] vc, int64_t a, int64_t b,
                             int64_t c) noexcept nogil:
    return (vc[b] - vc[a]) * (vr[c] - vr[a]) - (vc[c] - vc[a]) * (vr[b] - vr[a])
