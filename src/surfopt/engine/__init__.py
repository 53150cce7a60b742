"""The engine: a triangulated irregular network over a grid, kept in typed buffers.

The TIN is a Delaunay triangulation of selected grid points whose triangles each know their
share of Eq. (1) (the squared errors of the grid points they own) and their worst grid point
(the candidate the next insertion would add). A binary max-heap orders the triangles by
priority, so greedy insertion (Garland & Heckbert 1995; mapbox/delatin, fogleman/hmm) pops the
best candidate in O(log m) and only re-rasterises the triangles an insertion creates.

The kernels are compiled ahead of time (Cython, :mod:`surfopt.engine._tin`): ``cdef``
functions on a :class:`TinState` that run without the GIL, so worker threads on separate
states run side by side. No kernel allocates: scratch space lives in the state, or is passed
in.

State layout (:class:`TinState`, a ``cdef class`` of typed buffers and named counters; the
buffers read from Python as numpy arrays of the same names, read-only but ``vz`` and
``vfix``):

============  ==================  ============================================================
field         shape, dtype        meaning
============  ==================  ============================================================
z, valid      (H, W) f8 / bool    the surface (NaN where invalid): ``z_array``, ``valid_array``
vr, vc, vz    (vcap,) i8/i8/f8    vertex row, column and height; vertices 0 .. nv-1 are live
v_edge        (vcap,) i8          one half-edge *leaving* each vertex (``tv[e] == v``), so a
                                  vertex's fan can be walked for removal / moves (issue 5)
tv            (3 tcap,) i8        half-edge ``e = 3 t + k`` leaves vertex ``tv[e]`` and ends at
                                  ``tv[3 t + (k + 1) % 3]``; triangles are counter-clockwise in
                                  (x, y) = (col, row), i.e. ``orient > 0``; ``tv[3 t] == -1``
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
vmap          (H W,) or (0,) i4   vertex id at each grid cell (row-major), -1 if none (empty in an
                                  evaluation-only build, MODE_GEOM)
vfix          (vcap,) u1          1 for vertices that must not be removed or moved
ring          (4 (vcap + 8),) i8  scratch for a vertex's star and the hole polygon
jint, jflt    (64, 6) i8, (64, 3) f8  the trial journal: sorted corners, point count and
                                  candidate; SSE, max error and key of each noted triangle
============  ==================  ============================================================

Counters and flags (named fields): ``nv``, ``nt`` (triangle slots used), ``heap_n``,
``eheap_n``, ``pend_n``, ``free_n``, ``stack_n``, ``journal_n``; ``mode``, ``tie`` (canonical
ties), ``in_place`` (moves inside the star in place), ``heaped`` (the heaps are kept),
``journal_on`` (a trial's journal is on); ``total``, the running total of ``t_sse`` (refresh
with :func:`resum`), and ``delta``, the change since it was last zeroed, summed from the
touched triangles only, so the delta of one operation is exact to the rounding of local sums.

Ownership of grid points (each valid point counted exactly once) is the one rule of
the rasteriser (``_span.pxd``). Insertion keeps the triangulation
Delaunay with exact integer in-circle tests (grid coordinates, so no round-off), flipping
only strictly illegal edges; cocircular ties keep the current diagonal (what greedy, hmm and
delatin do), or, in a *canonical* TIN, are broken by the data (``tie`` TIE_SSE or
TIE_MAX_ERROR, ``_tin_ties.pxi``): after every operation each Delaunay cell of four or more
cocircular vertices that holds a changed triangle is re-cut to the triangulation of least SSE
(or least max error, then SSE) over its grid points, found by a dynamic programme over the
cell's polygon and reached by rewriting the cell's slots (journaled); 4-gon decisions are
memoised. TIE_BLIND (geometry only, no surface) uses a fixed pseudo-random perturbation of
each grid cell's lifting instead. Either way the mesh is a function of the vertex set (and the
surface) alone, and a rejected move undone by moving back restores exactly the triangles, and
the SSE, from before.

Removal (:func:`remove_vertex`) detaches a vertex and fills the hole of its star by ear
clipping with the Delaunay criterion (an ear is cut only if no other hole vertex lies strictly
inside its circumcircle; Lawson flips on the new diagonals then repair anything a cocircular
tie left), so only the hole's triangles are re-rasterised. Strict corners of the hull cannot
be removed (the domain would shrink); vertices lying on a straight stretch of the hull can, and
their two hull edges merge. A move (:func:`move_vertex`) is a removal plus an insertion that
keeps the vertex id; a move to a cell inside the vertex's star is made in place instead
(the vertex moved, then Lawson flips from the star's edges: the same canonical mesh; clear
``in_place`` to always take the long way). Vertex ids are otherwise stable except that a
permanent removal moves the last vertex into the freed id (so 0 .. nv-1 stay live).
``delta`` carries each operation's exact delta. A trial (:func:`try_move`,
:func:`removal_cost`) notes the triangles it changes in a journal, and once undone gives them
back their noted measurements instead of rasterising them again.

Local-search kernels for optimizers (on a canonical TIN, where undo is exact):
:func:`try_move`, :func:`relocate_pass`, :func:`relocate_queue` (with a work queue, "don't
look" bits, and an undo log), :func:`removal_cost` / :func:`removal_costs`, :func:`exchange_pass`,
:func:`apply_moves`, :func:`ils_batch` (kick, repair, keep or undo) and :func:`set_mode`.

Files by job: ``_tin`` (the compiled state and kernels; its sources ``_tin_heap``,
``_tin_topology`` (insert, flip, locate, remove, move), ``_tin_ties`` (cocircular cells
fitted to the data), ``_tin_ops`` (rasterising, build,
greedy, remove, move), ``_tin_search`` (local-search kernels), ``_tin_hull``, ``_tin_state``,
``_tin_api``), ``_predicates.pxd`` (exact orientation / in-circle, the canonical tie-break),
``_span.pxd`` (the rasteriser's primitives), ``hull``, ``tin`` (:func:`build`, the one
triangulation of a vertex set, and the :class:`Tin` class), ``_raster`` (Eq. (1) and the
least-squares blocks of a grid triangulation), ``_fixed`` (kernels on any fixed
triangulation), ``ddt`` (data-dependent flips), ``_mesh_kernels`` (meshes with off-grid
vertices; which triangles of a grid mesh to export), and ``periodic`` (a full-turn cylinder:
its Delaunay triangulation and Eq. (1) with columns wrapping round).
"""

from __future__ import annotations

from ._tin import (
    MODE_GEOM,
    MODE_MAX_ERROR,
    MODE_SSE,
    TinState,
    add_vertices,
    apply_moves,
    exchange_pass,
    greedy_run,
    heaps_off,
    heaps_on,
    hilbert_keys,
    ils_batch,
    ils_mixed,
    init_fan,
    insert_at,
    insert_points,
    legalize_all,
    mark_owned,
    move_vertex,
    relocate_pass,
    relocate_queue,
    removal_cost,
    removal_costs,
    remove_vertex,
    resum,
    set_mode,
    sse_all,
    try_move,
)
from .hull import convex_hull, hull_points
from .tin import TIES, Tin, build, build_into, check_points, state_hull, state_triangles, tie_code

#: The compiled extension modules (meson.build beside this file).
MODULES = tuple(
    f"surfopt.engine.{m}"
    for m in ("_tin", "_raster", "_fixed", "_mesh_kernels", "_ddt", "_model", "_periodic_raster")
)


def build_info() -> dict:
    """How the kernels were built.

    Returns
    -------
    dict
        ``debug_checks``: whether every array index is checked (a debug build, ``meson
        -Ddebug-checks=true``); ``modules``: the compiled extension modules.
    """
    from . import _tin

    return {"debug_checks": bool(_tin.DEBUG_CHECKS), "modules": list(MODULES)}


__all__ = [
    "MODE_GEOM", "MODE_MAX_ERROR", "MODE_SSE", "MODULES", "TIES", "Tin", "TinState", "add_vertices",
    "apply_moves", "build", "build_info", "build_into", "check_points", "convex_hull", "exchange_pass",
    "greedy_run", "heaps_off", "heaps_on", "hilbert_keys", "hull_points", "ils_batch",
    "ils_mixed", "init_fan", "insert_at", "insert_points", "legalize_all", "mark_owned",
    "move_vertex", "relocate_pass", "relocate_queue", "removal_cost", "removal_costs",
    "remove_vertex", "resum", "set_mode", "sse_all", "state_hull", "state_triangles",
    "tie_code", "try_move",
]  # fmt: skip
