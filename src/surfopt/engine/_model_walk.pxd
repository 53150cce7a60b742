# The model search's one walk over the grid points a triangle with real-valued corners owns
# (the ownership rule of surfopt.engine._model's docstring), header-only so that the moves of
# _model.pyx compile it into their loops.
#
#   orient_f(x, y, a, b, c) -> double      twice the signed area of (a, b, c) in (x, y)
#   walk(z, valid, bmap, x, y, h, a, b, c, hull_a, hull_b, hull_c, k, sums, moments) -> Walk
#       sse, A, B, cnt (with sums) and the least-squares moments g.., b.. (with moments)
#   tri_stats_w(... same up to k) -> Walk  (sums only)
#   stats_of_w(z, valid, bmap, x, y, h, tv, tn, t, k) -> Walk   triangle t, hull from tn

from libc.math cimport ceil, floor
from libc.stdint cimport int64_t, uint8_t

from surfopt.engine._span cimport (Moments, add_moments, inside_edge_f, no_moments,
                                   row_window_f)


cdef struct Walk:
    double sse
    double A
    double B
    int64_t cnt
    Moments mom


cdef inline double orient_f(double[::1] x, double[::1] y, int64_t a, int64_t b,
                            int64_t c) noexcept nogil:
    return (x[b] - x[a]) * (y[c] - y[a]) - (x[c] - x[a]) * (y[b] - y[a])


cdef inline Walk walk(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                      const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y, double[::1] h,
                      int64_t a, int64_t b, int64_t c, bint hull_a, bint hull_b, bint hull_c,
                      int64_t k, bint sums, bint moments) noexcept nogil:
    # The one walk over the points (a, b, c) owns: SSE, A, B, count (``sums``) and the
    # least-squares moments of the corners' barycentric weights (``moments``). Inlined with
    # constant flags, so a caller's unused sums compile away. The corners are read once into
    # locals: the values the arrays hold, so the arithmetic is unchanged.
    cdef Walk o
    cdef double area, inv, ha, hb, hc, py, px, wa, wb, wc, zz, res, w
    cdef double xa = x[a], ya = y[a], xb = x[b], yb = y[b], xc = x[c], yc = y[c]
    cdef int64_t H, W, r0, r1, c0, c1, r, col, lo, hi, clo, chi
    o.sse = 0.0
    o.A = 0.0
    o.B = 0.0
    o.cnt = 0
    o.mom = no_moments()
    area = (xb - xa) * (yc - ya) - (xc - xa) * (yb - ya)
    if area <= 0.0:
        return o
    H = z.shape[0]
    W = z.shape[1]
    # the bounding box, clipped
    r0 = max(<int64_t>0, <int64_t>ceil(min(ya, min(yb, yc))))
    r1 = min(H - 1, <int64_t>floor(max(ya, max(yb, yc))))
    c0 = max(<int64_t>0, <int64_t>ceil(min(xa, min(xb, xc))))
    c1 = min(W - 1, <int64_t>floor(max(xa, max(xb, xc))))
    inv = 1.0 / area
    ha = h[a]
    hb = h[b]
    hc = h[c]
    for r in range(r0, r1 + 1):
        py = <double>r
        lo, hi = row_window_f(xa, ya, xb, yb, xc, yc, py, W)
        clo = max(lo, c0)
        chi = min(hi, c1)
        for col in range(clo, chi + 1):
            if not valid[r, col] or bmap[r, col]:
                continue
            px = <double>col
            # owned: inside edges b->c (hull_a), c->a (hull_b) and a->b (hull_c)
            if not inside_edge_f(xb, yb, xc, yc, b, c, px, py, hull_a):
                continue
            if not inside_edge_f(xc, yc, xa, ya, c, a, px, py, hull_b):
                continue
            if not inside_edge_f(xa, ya, xb, yb, a, b, px, py, hull_c):
                continue
            wa = ((xc - xb) * (py - yb) - (yc - yb) * (px - xb)) * inv
            wb = ((xa - xc) * (py - yc) - (ya - yc) * (px - xc)) * inv
            wc = 1.0 - wa - wb
            zz = z[r, col]
            if moments:
                o.mom = add_moments(o.mom, wa, wb, wc, zz)
            if sums:
                res = zz - (wa * ha + wb * hb + wc * hc)
                o.sse += res * res
                o.cnt += 1
                if k == a:
                    w = wa
                elif k == b:
                    w = wb
                elif k == c:
                    w = wc
                else:
                    continue
                o.A += w * w
                o.B += w * res
    return o


cdef inline Walk tri_stats_w(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                             const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y,
                             double[::1] h, int64_t a, int64_t b, int64_t c, bint hull_a,
                             bint hull_b, bint hull_c, int64_t k) noexcept nogil:
    return walk(z, valid, bmap, x, y, h, a, b, c, hull_a, hull_b, hull_c, k, True, False)


cdef inline Walk stats_of_w(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                            const uint8_t[:, ::1] bmap, double[::1] x, double[::1] y,
                            double[::1] h, int64_t[:, ::1] tv, int64_t[:, ::1] tn, int64_t t,
                            int64_t k) noexcept nogil:
    return walk(z, valid, bmap, x, y, h, tv[t, 0], tv[t, 1], tv[t, 2], tn[t, 0] < 0,
                tn[t, 1] < 0, tn[t, 2] < 0, k, True, False)
