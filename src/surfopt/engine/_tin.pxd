# The TIN engine's state (surfopt.engine._tin): typed buffers and named counters.
#
# A triangulated irregular network over a grid, as flat arrays (see surfopt.engine for the
# layout): half-edge e = 3 t + k of triangle t leaves vertex tv[e] and ends at tv[3 t + (k+1)%3];
# he[e] is its twin (-1 on the hull); tv[3 t] == -1 marks a free slot. The kernels of _tin are
# `cdef ... (TinState s, ...) noexcept nogil`; another module may cimport TinState to read it.

from libc.stdint cimport int32_t, int64_t, uint8_t

# Heap priority: a triangle's largest abs error, or its SSE; MODE_GEOM: an evaluation-only
# build (geometry, no per-triangle accounting).
cdef enum:
    MODE_MAX_ERROR = 0
    MODE_SSE = 1
    MODE_GEOM = 2

# Cocircular ties (TinState.tie): kept as they come; a fixed per-cell perturbation (blind to the
# heights); or each Delaunay cell triangulated to fit the surface (_tin_ties.pxi).
cdef enum:
    TIE_KEEP = 0
    TIE_BLIND = 1
    TIE_SSE = 2
    TIE_MAX_ERROR = 3


cdef class TinState:
    # The surface (shared, never written): heights (NaN where invalid) and the valid mask.
    cdef readonly object z_array
    cdef readonly object valid_array
    cdef const double[:, ::1] z
    cdef const uint8_t[:, ::1] valid
    cdef readonly int64_t H, W
    # The numpy arrays behind the buffers below, by field name (copy, pickling, views).
    cdef dict _arrays

    # vertices: row, column, height, one half-edge leaving each, fixed flag
    cdef int64_t[::1] vr
    cdef int64_t[::1] vc
    cdef double[::1] vz
    cdef int64_t[::1] v_edge
    cdef uint8_t[::1] vfix
    # triangles: corners, twins (3 tcap each)
    cdef int64_t[::1] tv
    cdef int64_t[::1] he
    # per-triangle accounting (empty in MODE_GEOM)
    cdef double[::1] t_sse
    cdef int64_t[::1] t_npts
    cdef int64_t[::1] cand_r
    cdef int64_t[::1] cand_c
    cdef double[::1] t_err
    cdef double[::1] t_key
    # max-heap by t_key, and the optional second one by t_err (MODE_SSE only)
    cdef int64_t[::1] heap
    cdef int64_t[::1] hpos
    cdef int64_t[::1] eheap
    cdef int64_t[::1] epos
    # triangles to re-rasterise, their flags; half-edges to test; recycled slots
    cdef int64_t[::1] pending
    cdef uint8_t[::1] dirty
    cdef int64_t[::1] stack
    cdef int64_t[::1] free
    # vertex id of each grid cell, row-major (-1: none; empty in MODE_GEOM)
    cdef int32_t[::1] vmap
    # scratch for a star and the hole polygon (4 quarters)
    cdef int64_t[::1] ring
    # the trial journal: sorted corners, npts, cand_r, cand_c | t_sse, t_err, t_key
    cdef int64_t[:, ::1] jint
    cdef double[:, ::1] jflt
    # the tie pass: cell marks and the marked triangles; a cell's polygon and DP scratch
    cdef uint8_t[::1] tmark
    cdef int64_t[::1] tlist
    cdef int64_t[::1] cell_i
    cdef double[::1] cell_f
    cdef int64_t tl_n
    # the 4-gon memo (not copied or pickled: a pure cache of the cell decisions, a function of
    # the surface and the cell): keys (sorted grid indices, tie rule), figures, choice
    cdef int64_t[:, ::1] memo_k
    cdef double[:, ::1] memo_f
    cdef int64_t[:, ::1] memo_i
    cdef readonly object memo_arrays
    # triangles the last flush measured: pending[:last_n] (kept until the next operation)
    cdef int64_t last_n

    # counters (the old cnt[...]) and flags, readable from Python; tie and in_place settable
    cdef readonly int64_t nv            # live vertices 0 .. nv-1
    cdef readonly int64_t nt            # triangle slots used
    cdef readonly int64_t heap_n
    cdef readonly int64_t eheap_n
    cdef readonly int64_t pend_n
    cdef readonly int64_t free_n
    cdef readonly int64_t mode          # MODE_MAX_ERROR, MODE_SSE or MODE_GEOM
    cdef readonly int64_t stack_n
    cdef public int64_t tie           # cocircular ties: TIE_KEEP, TIE_BLIND, TIE_SSE, TIE_MAX_ERROR
    cdef public int64_t in_place      # moves inside the star are made in place
    cdef readonly int64_t heaped        # the heaps are kept
    cdef readonly int64_t journal_n     # entries of the trial journal
    cdef readonly int64_t journal_on    # a trial is noting its triangles
    # the old tot[0] (running total of t_sse) and tot[1] (change since last zeroed)
    cdef readonly double total
    cdef readonly double delta

    cdef void _bind(self, dict arrays) except *
