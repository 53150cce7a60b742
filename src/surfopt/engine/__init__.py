"""The engine: a triangulated irregular network over a grid, kept in flat numba arrays.

The TIN is a Delaunay triangulation of selected grid points whose triangles each know their
share of Eq. (1) (the squared errors of the grid points they own) and their worst grid point
(the candidate the next insertion would add). A binary max-heap orders the triangles by
priority, so greedy insertion (Garland & Heckbert 1995; mapbox/delatin, fogleman/hmm) pops the
best candidate in O(log m) and only re-rasterises the triangles an insertion creates.

Every kernel is ``@njit(cache=True, _nrt=False)``: without numba's reference counting, a call
between kernels no longer increfs and decrefs each of the state's ~27 arrays, which made a
call cost ~1.5 us and the whole engine 5-10x slower; no kernel here allocates, so nothing
needs the runtime (scratch space lives in the state, or is passed in).

State layout (:class:`TinState`, a named tuple of arrays so that every kernel is a plain
``@njit`` function with no jitclass to compile):

============  ==================  ============================================================
field         shape, dtype        meaning
============  ==================  ============================================================
z, valid      (H, W) f8 / bool    the surface (NaN where invalid)
vr, vc, vz    (vcap,) i8/i8/f8    vertex row, column and height; vertices 0 .. NV-1 are live
v_edge        (vcap,) i8          one half-edge *leaving* each vertex (``tv[e] == v``), so a
                                  vertex's fan can be walked for removal / moves (issue 5)
tv            (3 tcap,) i8        half-edge ``e = 3 t + k`` leaves vertex ``tv[e]`` and ends at
                                  ``tv[3 t + (k + 1) % 3]``; triangles are counter-clockwise in
                                  (x, y) = (col, row), i.e. ``_orient > 0``; ``tv[3 t] == -1``
                                  marks a free slot
he            (3 tcap,) i8        opposite half-edge, or -1 on the convex hull
t_sse         (tcap,) f8          squared errors of the grid points the triangle owns
t_npts        (tcap,) i8          valid grid points it owns (vertices excluded)
cand_r/c      (tcap,) i8          its candidate: the owned valid point of largest abs error
t_err         (tcap,) f8          that abs error (-1 when it owns no valid point)
t_key         (tcap,) f8          heap priority: ``t_err`` (MODE_MAX_ERROR) or ``t_sse``
heap, hpos    (tcap,) i8          max-heap of triangles by ``t_key`` and each one's slot (-1)
eheap, epos   (tcap,) or (0,) i8  second max-heap by ``t_err`` (only in MODE_SSE, so a
                                  max-error stop is O(1) there too)
pending       (tcap,) i8          triangles changed by the current operation, to re-rasterise
dirty         (tcap,) u1          1 while a triangle is in ``pending``
stack         (3 tcap + 16,) i8   half-edges waiting for the Delaunay test
free          (tcap,) i8          recycled triangle slots (vertex removal frees them)
cnt           (13,) i8            counters and flags, indexed by NV, NT, HEAP_N, EHEAP_N,
                                  PEND_N, FREE_N, MODE, STACK_N, TIE, IN_PLACE (moves
                                  inside the star in place), HEAPED (the heaps are kept),
                                  JOURNAL, JOURNAL_ON (a trial's journal: its entries, on)
tot           (2,) f8             ``tot[0]``: running total of ``t_sse`` (refresh with
                                  :func:`resum`); ``tot[1]``: the change since it was last
                                  zeroed, summed from the touched triangles only, so the delta
                                  of one operation is exact to the rounding of local sums
vmap          (H W,) or (0,) i4   vertex id at each grid cell (row-major), -1 if none (empty in an
                                  evaluation-only build, MODE_GEOM)
vfix          (vcap,) u1          1 for vertices that must not be removed or moved
ring          (4 (vcap + 8),) i8  scratch for a vertex's star and the hole polygon
jint, jflt    (64, 6) i8, (64, 3) f8  the trial journal: sorted corners, point count and
                                  candidate; SSE, max error and key of each noted triangle
============  ==================  ============================================================

Ownership of grid points (each valid point counted exactly once) is the one rule of
:mod:`surfopt.engine.raster`. Insertion keeps the triangulation
Delaunay with exact integer in-circle tests (grid coordinates, so no round-off), flipping
only strictly illegal edges; cocircular ties keep the current diagonal (what greedy, hmm and
delatin do), or, in a *canonical* TIN, are broken by a fixed pseudo-random perturbation of each
grid cell's lifting (a regular triangulation with infinitesimal weights), so the mesh is a
function of the vertex set alone and a rejected move undone by moving back restores exactly
the triangles, and the SSE, from before.

Removal (:func:`remove_vertex`) detaches a vertex and fills the hole of its star by ear
clipping with the Delaunay criterion (an ear is cut only if no other hole vertex lies strictly
inside its circumcircle; Lawson flips on the new diagonals then repair anything a cocircular
tie left), so only the hole's triangles are re-rasterised. Strict corners of the hull cannot
be removed (the domain would shrink); vertices lying on a straight stretch of the hull can, and
their two hull edges merge. A move (:func:`move_vertex`) is a removal plus an insertion that
keeps the vertex id; a move to a cell inside the vertex's star is made in place instead
(the vertex moved, then Lawson flips from the star's edges: the same canonical mesh; clear
``cnt[IN_PLACE]`` to always take the long way). Vertex ids are otherwise stable except that a
permanent removal moves the last vertex into the freed id (so 0 .. NV-1 stay live).
``tot[1]`` carries each operation's exact delta. A trial (:func:`try_move`,
:func:`removal_cost`) notes the triangles it changes in a journal, and once undone gives them
back their noted measurements instead of rasterising them again.

Local-search kernels for optimizers (on a canonical TIN, where undo is exact):
:func:`try_move`, :func:`relocate_pass`, :func:`relocate_queue` (with a work queue, "don't
look" bits, and an undo log), :func:`removal_cost` / :func:`removal_costs`, :func:`exchange_pass`,
:func:`apply_moves`, :func:`ils_batch` (kick, repair, keep or undo) and :func:`set_mode`.

Files by job: ``state`` (layout, allocation), ``predicates`` (exact orientation / in-circle,
the canonical tie-break), ``heap``, ``topology`` (insert, flip, locate, remove, move),
``raster`` (the one rasteriser), ``ops`` (public build / greedy / remove / move kernels),
``search`` (local-search kernels), ``hull``, ``tin`` (:func:`build`, the one triangulation of a
vertex set, and the :class:`Tin` class), ``fixed`` (kernels on any fixed triangulation),
``ddt`` (data-dependent flips), ``raster_mesh`` (meshes with off-grid vertices) and
``export_kernels`` (which triangles of a grid mesh to export), and ``periodic`` (a full-turn
cylinder: its Delaunay triangulation and Eq. (1) with columns wrapping round).
"""

from __future__ import annotations

# First, so that every kernel below caches in the package (importing it installs the locator).
from . import jit_cache  # noqa: F401
from .hull import convex_hull
from .ops import (
    add_vertex_raw,
    greedy_run,
    heaps_off,
    heaps_on,
    hilbert_keys,
    init_fan,
    insert_at,
    insert_points,
    legalize_all,
    mark_owned,
    move_vertex,
    remove_vertex,
    resum,
    set_mode,
    sse_all,
)
from .predicates import _cell_weight, _incircle, _orient
from .search import (
    apply_moves,
    exchange_pass,
    ils_batch,
    relocate_pass,
    relocate_queue,
    removal_cost,
    removal_costs,
    try_move,
)
from .state import (
    EHEAP_N,
    FREE_N,
    HEAP_N,
    HEAPED,
    IN_PLACE,
    MODE,
    MODE_GEOM,
    MODE_MAX_ERROR,
    MODE_SSE,
    NT,
    NV,
    PEND_N,
    STACK_N,
    TIE,
    TinState,
    allocate,
)
from .tin import Tin, build, build_into, check_points, state_hull, state_triangles

__all__ = [
    "EHEAP_N", "FREE_N", "HEAP_N", "HEAPED", "IN_PLACE", "MODE", "MODE_GEOM", "MODE_MAX_ERROR",
    "MODE_SSE", "NT", "NV", "PEND_N", "STACK_N", "TIE", "Tin", "TinState", "_cell_weight",
    "_incircle", "_orient", "add_vertex_raw", "allocate", "apply_moves", "build", "build_into",
    "check_points", "convex_hull", "exchange_pass", "greedy_run", "heaps_off", "heaps_on",
    "hilbert_keys", "ils_batch", "init_fan", "insert_at", "insert_points", "legalize_all",
    "mark_owned", "move_vertex", "relocate_pass", "relocate_queue", "removal_cost",
    "removal_costs", "remove_vertex", "resum", "set_mode", "sse_all", "state_hull",
    "state_triangles", "try_move",
]  # fmt: skip
