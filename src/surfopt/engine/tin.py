"""Building a Delaunay triangulation of grid points, and the :class:`Tin` Python face.

:func:`build` is the one triangulation of a vertex set in surfopt: the incremental engine
(hull corners as a fan, then the rest in Hilbert order, exact predicates), canonical by
default, so the triangles depend on the vertex set alone. :func:`surfopt.evaluation.eq1.delaunay`,
the evaluator, every method's reported mesh and the optimizers' states all come from it.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import ParameterError
from . import _tin as ops
from ._tin import (
    MODE_GEOM,
    MODE_MAX_ERROR,
    MODE_SSE,
    TIE_BLIND,
    TIE_KEEP,
    TIE_MAX_ERROR,
    TIE_SSE,
    TinState,
)
from .hull import convex_hull

#: Names of the cocircular tie rules (``canonical=`` of :func:`build` and :class:`Tin`).
TIES = {"keep": TIE_KEEP, "blind": TIE_BLIND, "sse": TIE_SSE, "max_error": TIE_MAX_ERROR}


def tie_code(canonical) -> int:
    """The engine's tie rule for ``canonical``: a bool (False: ties kept as they come; True:
    "sse"), a name of :data:`TIES` or a ``TIE_*`` code."""
    if isinstance(canonical, str):
        if canonical not in TIES:
            raise ParameterError(f"ties: must be one of {', '.join(TIES)}, got {canonical!r}")
        return TIES[canonical]
    if isinstance(canonical, (bool, np.bool_)) or canonical is None:
        return TIE_SSE if canonical else TIE_KEEP
    return int(canonical)


def check_points(shape, points_rc, valid=None, name="points_rc") -> np.ndarray:
    """Validate grid points for a triangulation: (n >= 3, 2) integers, in the grid, on valid
    cells (when ``valid`` is given). Returns them as (n, 2) int64.

    Repeated and collinear points are caught by :func:`build_into` (the insertion sees them at
    no extra cost). Raises ParameterError naming ``name``.
    """
    v = np.asarray(points_rc)
    if v.ndim != 2 or v.shape[1] != 2 or v.shape[0] < 3:
        raise ParameterError(f"{name}: must have shape (n >= 3, 2), got {v.shape}")
    if not np.issubdtype(v.dtype, np.integer):
        if not np.issubdtype(v.dtype, np.number) or not np.all(v == np.round(v)):
            raise ParameterError(f"{name}: must hold integer grid coordinates")
    v = v.astype(np.int64)
    H, W = shape
    r, c = v[:, 0], v[:, 1]
    if r.min() < 0 or r.max() >= H or c.min() < 0 or c.max() >= W:
        raise ParameterError(f"{name}: points outside the {H}x{W} grid")
    if valid is not None and not valid[r, c].all():
        raise ParameterError(f"{name}: points on no-data cells")
    return v


def build_into(s, pts, name="points_rc"):
    """Triangulate grid points ``pts`` (n, 2) int64 into the empty state ``s``.

    Returns (order, h): state vertex i is ``pts[order[i]]``; the first h are the hull's strict
    corners. Raises ParameterError when the points lie on one line or repeat.
    """
    rows = np.ascontiguousarray(pts[:, 0])
    cols = np.ascontiguousarray(pts[:, 1])
    hull = convex_hull(rows, cols)
    h = len(hull)
    if h < 3:
        raise ParameterError(f"{name}: the points lie on one line")
    n = len(pts)
    keys = np.empty(n, np.int64)
    # Along a Hilbert curve: each point lands next to the last one, and the mesh stays well
    # shaped on the way (fewer flips than row-major order); deterministic.
    ops.hilbert_keys(rows, cols, keys)
    keys[hull] = -1  # the corners sort first, and are dropped: they go in hull order
    # Distinct points have distinct keys (only the corners' -1s tie, and they are dropped).
    order = np.concatenate((hull, np.argsort(keys)[h:]))
    r_in = rows[order]
    c_in = cols[order]
    ops.add_vertices(s, r_in[:h], c_in[:h])
    ops.init_fan(s, np.arange(h, dtype=np.int64))
    got = ops.insert_points(s, r_in[h:], c_in[h:])
    if got < 0:  # the point is already a vertex (every point is inside its own hull)
        raise ParameterError(
            f"{name}: repeated grid points, e.g. {pts[order[h - got - 1]].tolist()}"
        )
    return order, h


def build(surface, points_rc, *, canonical=True, name="points_rc", checked=False):
    """The Delaunay triangulation of grid points in an evaluation-only state (MODE_GEOM).

    Parameters
    ----------
    surface : GridSurface
    points_rc : array_like of shape (n, 2), int
        Distinct (row, col) grid points, not all on one line (no-data cells allowed: only the
        geometry is built).
    canonical : bool or str
        How cocircular ties are broken (:func:`tie_code`): True (the default, "sse") gives
        each cell of cocircular vertices the triangulation of least SSE on ``surface``,
        "max_error" the least max abs error (then SSE), "blind" a fixed perturbation; all
        three make the mesh a function of the vertex set (and the surface). A stand-in surface
        without a valid mask of the grid's shape gets "blind".
    checked : bool
        ``points_rc`` is already an (n, 2) int64 array that :func:`check_points` accepted.

    Returns
    -------
    state : TinState
    order : ndarray of shape (n,), int64
        State vertex i is input point ``order[i]``.
    """
    pts = points_rc if checked else check_points(surface.shape, points_rc, None, name)
    s = TinState(surface.z, surface.valid, len(pts), MODE_GEOM, tie_code(canonical))
    order, _ = build_into(s, pts, name)
    return s, order


def state_triangles(s: TinState) -> np.ndarray:
    """(m, 3) int64 live triangles of a state, as vertex ids, counter-clockwise in (col, row)."""
    return s.triangles()


def state_hull(s: TinState) -> np.ndarray:
    """(m, 3) bool aligned with :func:`state_triangles`: edge k (corner k -> k + 1) of the
    triangle is on the hull."""
    return s.hull_edges()


# --------------------------------------------------------------------------- Python face


class Tin:
    """A Delaunay TIN of grid points with per-triangle SSE and candidates (see module doc).

    Parameters
    ----------
    surface : GridSurface
    points_rc : array_like of shape (k, 2), int
        Initial vertices: distinct valid grid points, not all on one line. Their convex hull is
        the domain for ever after (greedy passes the hull of the valid points).
    capacity : int, optional
        Most vertices the TIN will hold (default ``k``); inserting past it fails.
    variant : {"max_error", "sse"}
        Heap priority: a triangle's largest abs error, or its SSE.
    fixed : array_like of shape (j, 2), int, optional
        Points among ``points_rc`` that :meth:`remove` and :meth:`move` must refuse (the strict
        corners of the hull are refused in any case).
    canonical : bool or str
        Break cocircular ties canonically (:func:`tie_code`; True: each Delaunay cell of four
        or more cocircular vertices triangulated to the least SSE over its grid points), so
        the mesh depends only on the vertex set and the surface (optimizers); the default
        keeps the current diagonal, as greedy insertion does.
    error_heap : bool
        With ``variant="sse"``, keep the second heap (by max error) that :meth:`run`'s
        ``max_error`` stop needs; False (the optimizers' TINs) saves its upkeep on every move.
    heaps : bool
        Keep the heaps from the start; False (the optimizers' TINs) keeps none until
        :meth:`run` or an exchange pass needs them (:func:`surfopt.engine.heaps_on`), so
        the trial moves of a local search skip their upkeep.

    Examples
    --------
    >>> import numpy as np
    >>> from surfopt.grid import GridSurface
    >>> s = GridSurface.from_array(np.add.outer(np.arange(5.0) ** 2, np.arange(6.0)))
    >>> tin = Tin(s, [[0, 0], [0, 5], [4, 0], [4, 5]], capacity=10)
    >>> tin.n_vertices, tin.n_triangles
    (4, 2)
    """

    def __init__(
        self,
        surface,
        points_rc,
        capacity=None,
        variant="max_error",
        fixed=None,
        canonical=False,
        error_heap=True,
        heaps=True,
    ):
        if variant not in ("max_error", "sse"):
            raise ParameterError(f"variant: must be 'max_error' or 'sse', got {variant!r}")
        pts = check_points(surface.shape, points_rc, surface.valid)
        capacity = len(pts) if capacity is None else max(int(capacity), len(pts))
        self.surface = surface
        self.variant = variant
        mode = MODE_SSE if variant == "sse" else MODE_MAX_ERROR
        self.state = s = TinState(
            surface.z, surface.valid, capacity, mode, tie_code(canonical), error_heap, heaps
        )
        _, h = build_into(s, pts)
        s.vfix[:h] = 1
        if fixed is not None:
            W = surface.shape[1]
            f = np.asarray(fixed, dtype=np.int64).reshape(-1, 2)
            ids = s.vmap[f[:, 0] * W + f[:, 1]]
            if (ids < 0).any():
                raise ParameterError("fixed: points that are not among points_rc")
            self.fix(ids)

    def canonicalize(self, ties="sse") -> None:
        """Break every cocircular tie canonically from now on (re-triangulating the cells of
        the ties kept so far), so the mesh becomes the one :func:`build` gives the vertex set
        with the same ``ties`` ("sse": least SSE, the evaluator's; "max_error": least max
        abs error, then SSE; see :func:`tie_code`)."""
        s = self.state
        s.tie = tie_code(ties)
        ops.legalize_all(s)

    def copy(self) -> Tin:
        """An independent copy (the surface arrays are shared, read-only)."""
        new = object.__new__(Tin)
        new.surface = self.surface
        new.variant = self.variant
        new.state = self.state.copy()
        return new

    def copy_from(self, other: Tin) -> None:
        """Make this TIN a copy of ``other`` in place (a copy of the same TIN: same surface
        and capacity)."""
        self.state.copy_from(other.state)

    # -- sizes and arrays
    @property
    def n_vertices(self) -> int:
        return self.state.nv

    @property
    def n_triangles(self) -> int:
        return int(np.count_nonzero(self.state.alive()))

    @property
    def capacity(self) -> int:
        """Most vertices the TIN can hold."""
        return self.state.capacity

    def vertices_rc(self) -> np.ndarray:
        """(n, 2) int64 (row, col) of the vertices, in insertion order."""
        s = self.state
        nv = s.nv
        return np.c_[s.vr[:nv], s.vc[:nv]]

    def triangles(self) -> np.ndarray:
        """(m, 3) int64 vertex ids, counter-clockwise in (col, row)."""
        return self.state.triangles()

    def per_triangle_sse(self) -> np.ndarray:
        """(m,) float64, aligned with :meth:`triangles`."""
        return self.state.per_triangle("t_sse")

    def owned_points(self) -> np.ndarray:
        """(m,) int64 valid points each triangle owns, aligned with :meth:`triangles`."""
        return self.state.per_triangle("t_npts")

    def sse(self) -> float:
        """Eq. (1) of the current mesh, summed afresh over the triangles."""
        return float(ops.resum(self.state))

    def max_error(self) -> float:
        """Largest abs error over the valid grid points (0 when all are vertices)."""
        e = self.state.per_triangle("t_err")
        return float(max(e.max(), 0.0)) if len(e) else 0.0

    def owner_counts(self) -> np.ndarray:
        """(H, W) int64: how many triangles own each grid point (vertices: 0). For tests."""
        counts = np.zeros(self.surface.shape, dtype=np.int64)
        ops.mark_owned(self.state, counts)
        return counts

    def vertex_at(self, r: int, c: int) -> int:
        """Vertex id at grid point (r, c), or -1."""
        return self.state.vertex_at(int(r), int(c))

    def is_fixed(self) -> np.ndarray:
        """(n,) bool: vertices :meth:`remove` and :meth:`move` refuse."""
        s = self.state
        return s.vfix[: s.nv].astype(bool)

    def fix(self, ids, fixed: bool = True) -> None:
        """Mark vertices ``ids`` as fixed (or movable again with ``fixed=False``); the strict
        corners of the hull are refused by the geometry in any case."""
        self.state.vfix[np.asarray(ids, dtype=np.int64)] = int(bool(fixed))

    def set_fixed(self, other: Tin) -> None:
        """Give this TIN ``other``'s fixed flags (a copy of the same TIN)."""
        self.state.vfix[:] = other.state.vfix

    def check(self) -> None:
        """Raise AssertionError unless the mesh's topology, heaps, queues and vertex map are
        consistent (for tests)."""
        self.state.check()

    @property
    def last_delta(self) -> float:
        """Exact change of the total SSE made by the last :meth:`remove` or :meth:`move`."""
        return self.state.delta

    # -- operations
    def remove(self, v: int) -> float:
        """Remove vertex v (the last vertex takes its id); returns the SSE change."""
        self._check_vertex(v)
        code = int(ops.remove_vertex(self.state, int(v)))
        if code == -1:
            raise ParameterError(f"vertex {v} is a corner of the hull and cannot be removed")
        if code == -2:
            raise ParameterError(f"vertex {v} is fixed")
        return self.last_delta

    def move(self, v: int, r: int, c: int) -> float:
        """Move vertex v to grid point (r, c), keeping its id; returns the SSE change."""
        self._check_vertex(v)
        if not (0 <= r < self.surface.shape[0] and 0 <= c < self.surface.shape[1]):
            raise ParameterError(f"point ({r}, {c}) is outside the grid")
        code = int(ops.move_vertex(self.state, int(v), int(r), int(c)))
        why = {
            -1: f"point ({r}, {c}) is already a vertex",
            -2: f"vertex {v} is fixed",
            -3: f"vertex {v} is a corner of the hull and cannot move",
            -4: f"point ({r}, {c}) is outside the hull or a no-data cell",
        }
        if code < 0:
            raise ParameterError(why[code])
        return self.last_delta

    def _check_vertex(self, v):
        if not (0 <= int(v) < self.n_vertices):
            raise ParameterError(f"vertex {v} does not exist ({self.n_vertices} vertices)")

    def insert(self, r: int, c: int) -> int:
        """Insert grid point (r, c) (any valid point inside the hull); returns its vertex id."""
        if not (0 <= r < self.surface.shape[0] and 0 <= c < self.surface.shape[1]):
            raise ParameterError(f"point ({r}, {c}) is outside the grid")
        if not self.surface.valid[r, c]:
            raise ParameterError(f"point ({r}, {c}) is a no-data cell")
        v = int(ops.insert_at(self.state, int(r), int(c)))
        if v < 0:
            why = {-1: "is already a vertex", -3: "exceeds the capacity", -4: "is outside the hull"}
            raise ParameterError(f"point ({r}, {c}) {why.get(v, 'cannot be inserted')}")
        return v

    def run(self, n: int, max_error: float | None = None) -> int:
        """Greedy insertion until ``n`` vertices (or ``max_error`` reached); returns the count."""
        s = self.state
        if max_error is not None and self.variant == "sse" and not s.has_error_heap:
            raise ParameterError("max_error: this TIN was built with error_heap=False")
        stop = -1.0 if max_error is None else float(max_error)
        return int(ops.greedy_run(s, int(min(n, s.capacity)), stop))
