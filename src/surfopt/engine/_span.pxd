# The rasteriser's primitives, header-only (cimport them; every function is inline so the
# pixel loops of the callers compile as one piece).
#
# Which grid points a triangle owns, row by row, and what they add up to. Every Eq. (1) figure
# in surfopt on grid vertices (the evaluator, greedy insertion, local search, the
# data-dependent flips and the least-squares assembly) walks a triangle's grid points with
# span_start / span_next, so they all count the same points, and interpolates with plane_i.
#
# Ownership rule (the one rule; each valid grid point of a triangulated region counted once):
#
# - a grid point that is a corner of the triangle is owned by no triangle: it belongs to its
#   vertex (its error, z - h_v, does not depend on the triangulation and is added once, apart;
#   it is 0 with the grid's heights);
# - any other point belongs to the triangle containing it strictly, or, on an edge, to the
#   triangle that contains the point nudged by an infinitesimal (eps, eps**2) in (x, y) =
#   (col, row): for an edge traversed counter-clockwise from a to b, the triangle owns the
#   edge's points when dy < 0 or (dy == 0 and dx > 0) (dx, dy = b - a); the two triangles
#   sharing an edge traverse it in opposite directions, so exactly one owns it;
# - a hull edge (no triangle beyond; a border edge of the mesh) is owned whole by its one
#   triangle.
#
# So the rule is order-free: any planar triangulation of a region owns each of the region's
# grid points exactly once, whatever the triangles' order, and re-rasterising only the
# triangles an operation changed gives the exact change of the total.
#
# The column bounds are exact integer arithmetic: each edge's bound is solved once per
# triangle (a float64 floor that is exact on integers, _bound) and then stepped from row to row
# with integer carries, so no point is tested twice or missed, and no row costs a division.
#
# Conventions: x = col, y = row; a triangle's corners (x0, y0), (x1, y1), (x2, y2) run
# counter-clockwise in (x, y) (orient > 0); edge k runs from corner k to corner k + 1, and
# i0, i1, i2 say whether the triangle owns the points on edges 0, 1, 2 (owns_edge_i);
# coordinates are integers (grid points).
#
# Fractional corners (free positions, the model search, any mesh) follow the same rule in its
# symbolic form: inside_edge_f tests a point against an edge's float edge function, computed on
# the edge's canonical direction (lower vertex id first) so the two triangles of an edge see
# bit-identical values of opposite sign, with ties decided by owns_edge_f; the rows are walked
# over a candidate window (row_window_f, the float solution of the same bounds, widened by one
# column) in which the exact test decides.
#
# The numba engine specialised these per argument type; the _i (int64 corners, grid points)
# and _f (float64 corners) variants compute exactly what it computed for each kind of caller.
#
#   owns_edge_i(bint hull, int64 dx, int64 dy) -> bint
#   owns_edge_f(bint hull, double dx, double dy) -> bint
#   edge_value_f(double xa, ya, xb, yb, int64 a, int64 b, double px, py) -> double
#   inside_edge_f(double xa, ya, xb, yb, int64 a, int64 b, double px, py, bint hull) -> bint
#   row_window_f(double x0, y0, x1, y1, x2, y2, double y, int64 W) -> (int64 lo, int64 hi)
#   plane_i(int64 x0, int64 y0, double z0, x1, y1, z1, x2, y2, z2) -> (double gx, double gy)
#   plane_f(double x0, y0, z0, x1, y1, z1, x2, y2, z2) -> (double gx, double gy)
#   span_start(int64 x0, y0, x1, y1, x2, y2, bint i0, i1, i2, int64 H, int64 W) -> Spans
#       (Spans.ylo, Spans.yhi: the rows to visit; pass &spans to span_next row by row)
#   span_next(int64 x0, y0, x1, y1, x2, y2, int64 y, Spans* w) -> (int64 lo, int64 hi)
#   tri_sum(const double[:, ::1] z, const uint8_t[:, ::1] valid, int64 x0, y0, double z0,
#           x1, y1, z1, x2, y2, z2, bint i0, i1, i2, double* resid, bint track) -> TriSum
#       (resid: NULL, or the (H, W) C-contiguous output's data; TriSum: sse, npts, worst,
#       wr, wc; numba returned wc as a float64, the same value)
#   tri_setup(const int64_t[::1] vr, vc, int64 a, b, c, bint h0, h1, h2) -> Corners
#   no_moments() -> Moments;  add_moments(Moments mom, double w0, w1, w2, zp) -> Moments
#   store_block(Moments mom, G (m, 3, 3), bvec (m, 3), t): triangle t's least-squares block
#   tri_sse(z, valid, vr, vc, const double[::1] vz, int64 a, b, c, bint h0, h1, h2)
#       -> (double sse, int64 npts)     (surfopt.engine.fixed's, without its unused vmap)
#   tri_worst(same arguments) -> (double abs_error, int64 row, int64 col)
#
# valid is a uint8 view of the bool mask (pass arr.view(np.uint8) at the Python boundary).
# Integer arithmetic wraps (-fwrapv), as numba's int64 did.

cimport cython
from libc.math cimport ceil, fabs, floor
from libc.stdint cimport int64_t, uint8_t


cdef struct Walker:
    # One edge's column bound x + q, stepped a row at a time: q grows by qs and its remainder
    # r by rs, carrying at m = |dy|.
    int64_t x
    int64_t q
    int64_t r
    int64_t m
    int64_t qs
    int64_t rs


cdef struct Spans:
    # The row walk of span_start: rows ylo..yhi; up / lw bound the span above / below; at row
    # ym (the middle corner's) the side short_up says switches to nxt.
    int64_t ylo
    int64_t yhi
    Walker up
    Walker lw
    Walker nxt
    int64_t ym
    bint short_up
    int64_t W


cdef struct TriSum:
    double sse
    int64_t npts
    double worst
    int64_t wr
    int64_t wc


cdef struct Corners:
    int64_t x0
    int64_t y0
    int64_t x1
    int64_t y1
    int64_t x2
    int64_t y2
    bint i0
    bint i1
    bint i2


cdef struct Moments:
    # The least-squares moments of a triangle: g_ij = sum w_i w_j, b_i = sum w_i z.
    double g00
    double g01
    double g02
    double g11
    double g12
    double g22
    double b0
    double b1
    double b2


cdef inline bint owns_edge_i(bint hull, int64_t dx, int64_t dy) noexcept nogil:
    if hull:
        return True
    return dy < 0 or (dy == 0 and dx > 0)


cdef inline bint owns_edge_f(bint hull, double dx, double dy) noexcept nogil:
    if hull:
        return True
    return dy < 0 or (dy == 0 and dx > 0)


cdef inline double edge_value_f(double xa, double ya, double xb, double yb, int64_t a, int64_t b,
                                double px, double py) noexcept nogil:
    # (xb - xa)(py - ya) - (yb - ya)(px - xa) on the canonical direction (lower id first),
    # negated for the other, so both sides of an edge get exactly opposite numbers.
    if a < b:
        return (xb - xa) * (py - ya) - (yb - ya) * (px - xa)
    return -((xa - xb) * (py - yb) - (ya - yb) * (px - xb))


cdef inline bint inside_edge_f(double xa, double ya, double xb, double yb, int64_t a, int64_t b,
                               double px, double py, bint hull) noexcept nogil:
    cdef double e = edge_value_f(xa, ya, xb, yb, a, b, px, py)
    if e > 0.0:
        return True
    if e < 0.0:
        return False
    return owns_edge_f(hull, xb - xa, yb - ya)


# numba's min / max builtins, Python's algorithm: the first argument unless the second is
# strictly smaller / larger (what a NaN gives matters here).
cdef inline double min_f(double a, double b) noexcept nogil:
    return b if b < a else a


cdef inline double max_f(double a, double b) noexcept nogil:
    return b if b > a else a


@cython.cdivision(True)  # divides only by dy != 0; no % or //
cdef inline (int64_t, int64_t) row_window_f(double x0, double y0, double x1, double y1,
                                            double x2, double y2, double y,
                                            int64_t W) noexcept nogil:
    # The edges' crossings of row y solved in floats, widened by one column (so rounding never
    # loses a point) and clipped to [0, W - 1]; inside_edge_f decides within it.
    cdef double lo_f = -1e300
    cdef double hi_f = 1e300
    cdef double xa, ya, xb, yb, dy, xcut
    cdef int k3
    cdef int64_t lo, hi
    for k3 in range(3):
        if k3 == 0:
            xa = x0; ya = y0; xb = x1; yb = y1
        elif k3 == 1:
            xa = x1; ya = y1; xb = x2; yb = y2
        else:
            xa = x2; ya = y2; xb = x0; yb = y0
        dy = yb - ya
        if dy != 0.0:
            xcut = xa + (xb - xa) * (y - ya) / dy
            if dy > 0:
                hi_f = min_f(hi_f, xcut)
            else:
                lo_f = max_f(lo_f, xcut)
    lo = <int64_t>floor(max_f(lo_f, -1.0)) - 1
    if lo < 0:
        lo = 0
    hi = <int64_t>ceil(min_f(hi_f, <double>W)) + 1
    if hi > W - 1:
        hi = W - 1
    return lo, hi


@cython.cdivision(True)  # callers pass non-zero-area triangles; no % or //
cdef inline (double, double) plane_i(int64_t x0, int64_t y0, double z0, int64_t x1, int64_t y1,
                                     double z1, int64_t x2, int64_t y2,
                                     double z2) noexcept nogil:
    # Gradient of the plane through three points: its height at (x, y) is
    # z0 + gx (x - x0) + gy (y - y0). The determinant stays int64 until the division.
    cdef double inv = 1.0 / <double>((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
    cdef double gx = ((z1 - z0) * <double>(y2 - y0) - (z2 - z0) * <double>(y1 - y0)) * inv
    cdef double gy = (<double>(x1 - x0) * (z2 - z0) - <double>(x2 - x0) * (z1 - z0)) * inv
    return gx, gy


@cython.cdivision(True)  # callers pass non-zero-area triangles; no % or //
cdef inline (double, double) plane_f(double x0, double y0, double z0, double x1, double y1,
                                     double z1, double x2, double y2, double z2) noexcept nogil:
    cdef double inv = 1.0 / ((x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0))
    cdef double gx = ((z1 - z0) * (y2 - y0) - (z2 - z0) * (y1 - y0)) * inv
    cdef double gy = ((x1 - x0) * (z2 - z0) - (x2 - x0) * (z1 - z0)) * inv
    return gx, gy


@cython.cdivision(True)  # m = |dy| > 0 (only non-horizontal edges); the division is in floats
cdef inline Walker _bound(int64_t xa, int64_t ya, int64_t xb, int64_t yb, bint inc,
                          int64_t y) noexcept nogil:
    # The bound is xa + q with q = floor(k / m), m = |dy|, k = (xb - xa)(y - ya) - (0 if inc
    # else 1) (inside is E >= 0, or E >= 1 on integers when the edge is not owned): an upper
    # bound when dy > 0, a lower one xa - floor(k / m) (kept negated) when dy < 0. The float64
    # division is exact here: for |k| < 2^52 and |dy| < 2^26 a quotient of integers that is not
    # an integer is at least 1/|dy| away from one, so rounding never crosses it.
    cdef int64_t k = (xb - xa) * (y - ya)
    if not inc:
        k -= 1
    cdef int64_t dy = yb - ya
    cdef int64_t dxe = xb - xa
    cdef int64_t m = dy if dy > 0 else -dy
    cdef int64_t q = <int64_t>floor(<double>k / <double>m)
    cdef int64_t qs = <int64_t>floor(<double>dxe / <double>m)
    cdef Walker w
    w.x = xa
    if dy > 0:
        w.q = q
        w.r = k - q * m
        w.qs = qs
        w.rs = dxe - qs * m
    else:
        # x >= xa + ceil(k / dy) = xa - floor(k / m): the same walk, negated (carries down).
        w.q = -q
        w.r = -(k - q * m)
        w.qs = -qs
        w.rs = -(dxe - qs * m)
    w.m = m
    return w


cdef inline Walker _edge_walker(int64_t x0, int64_t y0, int64_t x1, int64_t y1, int64_t x2,
                                int64_t y2, bint i0, bint i1, bint i2, int k3,
                                int64_t y) noexcept nogil:
    if k3 == 0:
        return _bound(x0, y0, x1, y1, i0, y)
    if k3 == 1:
        return _bound(x1, y1, x2, y2, i1, y)
    return _bound(x2, y2, x0, y0, i2, y)


cdef inline void _up(Walker* w) noexcept nogil:
    w.r += w.rs
    cdef int64_t carry = w.r >= w.m  # branch-free: the carries are as good as random
    w.q = w.q + w.qs + carry
    w.r = w.r - carry * w.m


cdef inline void _down(Walker* w) noexcept nogil:
    w.r += w.rs
    cdef int64_t carry = w.r <= -w.m
    w.q = w.q + w.qs - carry
    w.r = w.r + carry * w.m


cdef inline Spans span_start(int64_t x0, int64_t y0, int64_t x1, int64_t y1, int64_t x2,
                             int64_t y2, bint i0, bint i1, bint i2, int64_t H,
                             int64_t W) noexcept nogil:
    # Rows ylo..yhi to visit, clipped to the grid, and the walkers span_next steps; spans are
    # clipped to the columns [0, W - 1]. One edge bounds every row on one side; on the other,
    # the two edges meeting at the middle corner take turns at its row ym (at that row both
    # bounds are the corner, which the span loses anyway), so a row steps two walkers. A
    # triangle with a horizontal edge has one edge a side; a horizontal edge the triangle does
    # not own removes its whole row (its top or bottom).
    cdef Spans s
    cdef int64_t ylo = min(y0, min(y1, y2))
    cdef int64_t yhi = max(y0, max(y1, y2))
    cdef int m, e_in, first, second, ku, kl
    cdef int64_t ym, yp
    cdef bint short_up
    cdef Walker w_one, w_a, w_b
    if y0 == y1 and not i0:
        if y0 == ylo:
            ylo += 1
        else:
            yhi -= 1
    if y1 == y2 and not i1:
        if y1 == ylo:
            ylo += 1
        else:
            yhi -= 1
    if y2 == y0 and not i2:
        if y2 == ylo:
            ylo += 1
        else:
            yhi -= 1
    if ylo < 0:
        ylo = 0
    if yhi > H - 1:
        yhi = H - 1
    s.ylo = ylo
    s.yhi = yhi
    s.W = W
    if y0 != y1 and y1 != y2 and y2 != y0:
        # m: the middle corner; edges m - 1 -> m and m -> m + 1 share a side, the edge
        # m + 1 -> m - 1 (k3 = m + 1) is the other. An edge running down (dy > 0) bounds its
        # rows from above.
        if (y0 - y1) * (y0 - y2) < 0:
            m = 0; ym = y0; yp = y2
        elif (y1 - y0) * (y1 - y2) < 0:
            m = 1; ym = y1; yp = y0
        else:
            m = 2; ym = y2; yp = y1
        e_in = m + 2 if m == 0 else m - 1  # (m + 2) % 3: ends at m, from corner m - 1 (row yp)
        if yp < ym:
            first = e_in; second = m
        else:
            first = m; second = e_in
        short_up = ym > yp  # edge e_in runs down
        w_one = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, 0 if m == 2 else m + 1, ylo)
        if ylo >= ym:
            w_a = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, second, ylo)
            w_b = w_a
            ym = -1
        else:
            w_a = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, first, ylo)
            w_b = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, second, ym)
        if short_up:
            s.up = w_a
            s.lw = w_one
        else:
            s.up = w_one
            s.lw = w_a
        s.nxt = w_b
        s.ym = ym
        s.short_up = short_up
        return s
    # One horizontal edge: the two others, one running down (upper bound), one up.
    if y0 == y1:
        ku = 1 if y2 > y1 else 2
    elif y1 == y2:
        ku = 2 if y0 > y2 else 0
    else:
        ku = 0 if y1 > y0 else 1
    kl = 3 - ku - (0 if y0 == y1 else (1 if y1 == y2 else 2))
    s.up = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, ku, ylo)
    s.lw = _edge_walker(x0, y0, x1, y1, x2, y2, i0, i1, i2, kl, ylo)
    s.nxt = s.up
    s.ym = -1
    s.short_up = True
    return s


cdef inline (int64_t, int64_t) span_next(int64_t x0, int64_t y0, int64_t x1, int64_t y1,
                                         int64_t x2, int64_t y2, int64_t y,
                                         Spans* w) noexcept nogil:
    # Columns [lo, hi] the triangle owns on row y (lo > hi: none); steps w to row y + 1. Rows
    # must be visited in order from span_start's ylo. The corners, which their vertices own,
    # are cut off the span ends (a corner is an extreme point of the triangle, so it can only
    # end its row's span).
    cdef int64_t lo, hi
    cdef int it
    if y == w.ym:
        if w.short_up:
            w.up = w.nxt
        else:
            w.lw = w.nxt
    hi = min(w.up.x + w.up.q, w.W - 1)
    lo = max(w.lw.x + w.lw.q, 0)
    _up(&w.up)
    _down(&w.lw)
    if lo <= hi and (y == y0 or y == y1 or y == y2):
        for it in range(2):  # twice: two corners can end one row (a horizontal edge)
            if y == y0:
                if lo == x0:
                    lo += 1
                elif hi == x0:
                    hi -= 1
            if y == y1:
                if lo == x1:
                    lo += 1
                elif hi == x1:
                    hi -= 1
            if y == y2:
                if lo == x2:
                    lo += 1
                elif hi == x2:
                    hi -= 1
    return lo, hi


cdef inline TriSum tri_sum(const double[:, ::1] z, const uint8_t[:, ::1] valid, int64_t x0,
                           int64_t y0, double z0, int64_t x1, int64_t y1, double z1, int64_t x2,
                           int64_t y2, double z2, bint i0, bint i1, bint i2, double* resid,
                           bint track) noexcept nogil:
    # Squared residuals of the valid grid points a counter-clockwise triangle owns (corners
    # (col, row, height), owned edges i0..i2), and with track its worst point (else worst, wr,
    # wc stay -1). resid: NULL, or the (H, W) C-contiguous array that gets z - plane at every
    # owned valid point.
    cdef Py_ssize_t H = z.shape[0]
    cdef Py_ssize_t W = z.shape[1]
    cdef double gx, gy, base, d, ad
    gx, gy = plane_i(x0, y0, z0, x1, y1, z1, x2, y2, z2)
    cdef Spans w = span_start(x0, y0, x1, y1, x2, y2, i0, i1, i2, H, W)
    cdef TriSum out
    cdef double ssum = 0.0
    cdef int64_t npts = 0
    cdef double best = -1.0
    cdef int64_t br = -1
    cdef int64_t bc = -1
    cdef int64_t y, lo, hi
    cdef Py_ssize_t x
    for y in range(w.ylo, w.yhi + 1):
        lo, hi = span_next(x0, y0, x1, y1, x2, y2, y, &w)
        if lo > hi:
            continue
        base = z0 + gy * <double>(y - y0) - gx * <double>x0
        for x in range(lo, hi + 1):
            if valid[y, x]:
                d = z[y, x] - (base + gx * <double>x)
                ssum += d * d
                npts += 1
                if resid != NULL:
                    resid[y * W + x] = d
                if track:
                    ad = fabs(d)
                    if ad > best:
                        best = ad
                        br = y
                        bc = x
    out.sse = ssum
    out.npts = npts
    out.worst = best
    out.wr = br
    out.wc = bc
    return out


cdef inline Corners tri_setup(const int64_t[::1] vr, const int64_t[::1] vc, int64_t a, int64_t b,
                              int64_t c, bint h0, bint h1, bint h2) noexcept nogil:
    # Corners (col, row) of counter-clockwise triangle (a, b, c) and the edges it owns; h0, h1,
    # h2: whether its edges a -> b, b -> c, c -> a are on the hull (or the mesh border).
    cdef Corners t
    t.x0 = vc[a]
    t.y0 = vr[a]
    t.x1 = vc[b]
    t.y1 = vr[b]
    t.x2 = vc[c]
    t.y2 = vr[c]
    t.i0 = owns_edge_i(h0, t.x1 - t.x0, t.y1 - t.y0)
    t.i1 = owns_edge_i(h1, t.x2 - t.x1, t.y2 - t.y1)
    t.i2 = owns_edge_i(h2, t.x0 - t.x2, t.y0 - t.y2)
    return t


cdef inline Moments no_moments() noexcept nogil:
    cdef Moments m
    m.g00 = 0.0
    m.g01 = 0.0
    m.g02 = 0.0
    m.g11 = 0.0
    m.g12 = 0.0
    m.g22 = 0.0
    m.b0 = 0.0
    m.b1 = 0.0
    m.b2 = 0.0
    return m


cdef inline Moments add_moments(Moments mom, double w0, double w1, double w2,
                                double zp) noexcept nogil:
    # Plus one point with barycentric weights (w0, w1, w2) and height zp: g_ij += w_i w_j
    # (upper triangle), b_i += w_i zp.
    mom.g00 = mom.g00 + w0 * w0
    mom.g01 = mom.g01 + w0 * w1
    mom.g02 = mom.g02 + w0 * w2
    mom.g11 = mom.g11 + w1 * w1
    mom.g12 = mom.g12 + w1 * w2
    mom.g22 = mom.g22 + w2 * w2
    mom.b0 = mom.b0 + w0 * zp
    mom.b1 = mom.b1 + w1 * zp
    mom.b2 = mom.b2 + w2 * zp
    return mom


cdef inline void store_block(Moments mom, double[:, :, ::1] G, double[:, ::1] bvec,
                             Py_ssize_t t) noexcept nogil:
    # Triangle t's block of the least-squares normal equations: G[t] (symmetric) and bvec[t].
    G[t, 0, 0] = mom.g00
    G[t, 1, 1] = mom.g11
    G[t, 2, 2] = mom.g22
    G[t, 0, 1] = mom.g01
    G[t, 1, 0] = mom.g01
    G[t, 0, 2] = mom.g02
    G[t, 2, 0] = mom.g02
    G[t, 1, 2] = mom.g12
    G[t, 2, 1] = mom.g12
    bvec[t, 0] = mom.b0
    bvec[t, 1] = mom.b1
    bvec[t, 2] = mom.b2


cdef inline (double, int64_t) tri_sse(const double[:, ::1] z, const uint8_t[:, ::1] valid,
                                      const int64_t[::1] vr, const int64_t[::1] vc,
                                      const double[::1] vz, int64_t a, int64_t b, int64_t c,
                                      bint h0, bint h1, bint h2) noexcept nogil:
    # SSE and count of the valid grid points counter-clockwise triangle (a, b, c) owns (its
    # corners excluded); h0, h1, h2: whether the edge opposite corner a, b, c is on the hull
    # (the convention of surfopt.engine.fixed).
    cdef Corners t = tri_setup(vr, vc, a, b, c, h2, h0, h1)
    if (t.x1 - t.x0) * (t.y2 - t.y0) - (t.x2 - t.x0) * (t.y1 - t.y0) <= 0:
        return 0.0, 0
    cdef TriSum s = tri_sum(z, valid, t.x0, t.y0, vz[a], t.x1, t.y1, vz[b], t.x2, t.y2, vz[c],
                            t.i0, t.i1, t.i2, NULL, False)
    return s.sse, s.npts


cdef inline (double, int64_t, int64_t) tri_worst(const double[:, ::1] z,
                                                 const uint8_t[:, ::1] valid,
                                                 const int64_t[::1] vr, const int64_t[::1] vc,
                                                 const double[::1] vz, int64_t a, int64_t b,
                                                 int64_t c, bint h0, bint h1,
                                                 bint h2) noexcept nogil:
    # The owned valid point of (a, b, c) with the largest abs error, as tri_sse owns them:
    # (abs_error, row, col), (-1.0, -1, -1) when it owns none.
    cdef Corners t = tri_setup(vr, vc, a, b, c, h2, h0, h1)
    if (t.x1 - t.x0) * (t.y2 - t.y0) - (t.x2 - t.x0) * (t.y1 - t.y0) <= 0:
        return -1.0, -1, -1
    cdef TriSum s = tri_sum(z, valid, t.x0, t.y0, vz[a], t.x1, t.y1, vz[b], t.x2, t.y2, vz[c],
                            t.i0, t.i1, t.i2, NULL, True)
    return s.worst, s.wr, s.wc
