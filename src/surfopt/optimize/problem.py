"""What an optimizer is asked to solve, and what it gives back."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..engine.hull import hull_points
from ..exceptions import ParameterError
from ..grid import GridSurface
from .budget import Stall, Termination

__all__ = ["Problem", "Result", "Stall", "Termination", "hull_points"]


@dataclass(eq=False)
class Problem:
    """Choose ``n`` valid grid points of ``surface``, ``fixed`` among them, to minimise Eq. (1).

    Attributes
    ----------
    surface : GridSurface
    n : int
        Vertex budget, fixed points included.
    fixed : ndarray of shape (k, 2), int64
        Points every solution contains (the hull of the valid points, by default).
    """

    surface: GridSurface
    n: int
    fixed: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self):
        s = self.surface
        if not isinstance(s, GridSurface):
            raise ParameterError(
                f"surface: expected a GridSurface, got {type(s).__name__}; "
                "use GridSurface.from_array"
            )
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)):
            raise ParameterError(f"n must be a whole number, got {self.n!r}")
        self.n = int(self.n)
        if self.n < 3:
            raise ParameterError(f"n must be at least 3, got {self.n}")
        if self.n > s.n_valid:
            raise ParameterError(f"n = {self.n} exceeds the {s.n_valid} valid grid points")
        from ..limits import height_problem

        why = height_problem(s)  # infinite squared errors would stall every optimizer
        if why:
            raise ParameterError(f"surface: {why}")
        if self.fixed is None:
            if s.periodic:  # the cylinder's hull, with a boundary vertex every third of a turn
                from ..engine.periodic import periodic_fixed_points

                self.fixed = periodic_fixed_points(s.valid)
            else:
                self.fixed = hull_points(s.valid)
        self.fixed = np.asarray(self.fixed, dtype=np.int64).reshape(-1, 2)
        if len(self.fixed) > self.n:
            raise ParameterError(
                f"n = {self.n} is below the {len(self.fixed)} hull points needed to cover the "
                "valid region (its convex hull)"
            )

    @property
    def shape(self) -> tuple[int, int]:
        return self.surface.shape

    def fixed_mask(self) -> np.ndarray:
        """(H, W) bool: True at fixed points."""
        m = np.zeros(self.shape, dtype=bool)
        m[self.fixed[:, 0], self.fixed[:, 1]] = True
        return m


@dataclass
class Result:
    """An optimizer's answer.

    Attributes
    ----------
    vertices_rc : ndarray of shape (n, 2), int64
        Selected grid points, row-major sorted.
    triangles : ndarray of shape (m, 3), int64
        Triangulation the error is measured on (indices into ``vertices_rc``).
    sse : float
        Eq. (1) of that triangulation, from :func:`surfopt.evaluation.eq1.evaluate`.
    history : list of (evaluations, seconds, best_sse)
    method : str
    seed : int or None
    evaluations : int
        Fitness evaluations spent (full or incremental).
    seconds : float
    vertices_z : ndarray of shape (n,), float64, or None
        Vertex heights when they are not the grid's.
    info : dict
        Method-specific extras (generations, options, ...), copied into reports.
    """

    vertices_rc: np.ndarray
    triangles: np.ndarray
    sse: float
    history: list = field(default_factory=list)
    method: str = ""
    seed: int | None = None
    evaluations: int = 0
    seconds: float = 0.0
    vertices_z: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices_rc)

    @property
    def free_positions(self) -> bool:
        """Whether the vertices may sit between grid points (``--positions free``): their
        ``vertices_rc`` are then fractional (float) and ``vertices_z`` holds their heights."""
        return np.asarray(self.vertices_rc).dtype.kind == "f"


def non_negative(value, name):
    """``value`` as a non-negative finite float (None stays None); ParameterError naming
    ``name`` otherwise (the options' error bounds)."""
    if value is None:
        return None
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: must be a number, got {value!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise ParameterError(f"{name}: must be a non-negative number, got {value!r}")
    return v
