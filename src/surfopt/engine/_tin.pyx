"""The incremental TIN engine, compiled: its state (:class:`TinState`) and kernels.

One compilation unit, so the topology, rasterising and search kernels inline into each other;
the source is split by job into included files: ``_tin_heap.pxi`` (max-heaps),
``_tin_topology.pxi`` (insert, flip, locate, remove, move), ``_tin_ties.pxi`` (cocircular
cells triangulated to fit the surface), ``_tin_ops.pxi`` (rasterising,
the journal, build, greedy, totals), ``_tin_search.pxi`` (local-search kernels),
``_tin_hull.pxi`` (convex hull) and ``_tin_api.pxi`` (the Python entry points). The exact
predicates are ``_predicates.pxd``, the rasteriser's primitives ``_span.pxd``. See
:mod:`surfopt.engine` for the layout and the algorithms.
"""

cimport cython
from libc.math cimport INFINITY, fabs
from libc.stdint cimport int32_t, int64_t, uint8_t, uint64_t

import numpy as np

from surfopt.engine._predicates cimport _cell_weight, _incircle, _orient, incircle_ids, pick_ear
from surfopt.engine._span cimport (Corners, Spans, TriSum, span_next, span_start, tri_setup,
                                   tri_sum)

cdef extern from *:
    """
    #ifndef SURFOPT_DEBUG_CHECKS
    #define SURFOPT_DEBUG_CHECKS 0
    #endif
    """
    int SURFOPT_DEBUG_CHECKS

#: Whether this build checks every index (meson's ``-Ddebug-checks=true``): then an index out
#: of range raises (in a ``noexcept`` kernel: reported through ``sys.unraisablehook``) instead
#: of reading or writing past an array.
DEBUG_CHECKS = bool(SURFOPT_DEBUG_CHECKS)

#: Triangles a trial's journal holds (a one-cell move changes about 15).
JOURNAL_CAP = 64
# The modes as Python ints, under the C enum's names (_tin.pxd).
globals().update(MODE_MAX_ERROR=int(MODE_MAX_ERROR), MODE_SSE=int(MODE_SSE),
                 MODE_GEOM=int(MODE_GEOM), TIE_KEEP=int(TIE_KEEP), TIE_BLIND=int(TIE_BLIND),
                 TIE_SSE=int(TIE_SSE), TIE_MAX_ERROR=int(TIE_MAX_ERROR))

include "_tin_heap.pxi"
include "_tin_topology.pxi"
include "_tin_ties.pxi"
include "_tin_ops.pxi"
include "_tin_search.pxi"
include "_tin_ruin.pxi"
include "_tin_hull.pxi"
include "_tin_state.pxi"
include "_tin_api.pxi"
