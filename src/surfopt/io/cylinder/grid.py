"""The (θ, ζ) grid of an unwrap: its size, the angles a scan covers, cells of points."""

from __future__ import annotations

import math

import numpy as np

from ...exceptions import ParameterError

#: Angular bins of the coverage probe (0.5° each for meshes).
PROBE_COLUMNS = 720
PROBE_ROWS = 24
#: A point-cloud grid is too fine when fewer than this share of the cells the scan covers (at a
#: four-times coarser resolution) receive a point.
MIN_FILL = 0.5
#: Default grids hold about this many points per covered cell for point clouds.
POINTS_PER_CELL = 4.0
GRID_MIN_CELLS = 8 * 8
GRID_MAX_CELLS = 512 * 512
GRID_MAX_SIDE = 4096
#: The surface-distance reference keeps at most this many of the scan's points.
MAX_REFERENCE_POINTS = 200_000
#: A point cloud's end rows close the scan when their median radius is below this share of it.
CLOSED_END_RADIUS = 0.5


def parse_grid(grid) -> tuple[int, int] | None:
    """``"256x256"`` (rows x columns), ``"256"``, ``(H, W)`` or None -> (H, W) or None."""
    if grid is None:
        return None
    if isinstance(grid, str):
        parts = grid.lower().replace("*", "x").replace(",", "x").split("x")
    else:
        parts = list(np.ravel(grid))
    try:
        vals = [int(str(p).strip()) for p in parts]
    except ValueError:
        vals = []
    if len(vals) == 1:
        vals = vals * 2
    if len(vals) != 2 or min(vals) < 2 or max(vals) > GRID_MAX_SIDE:
        raise ParameterError(
            f"grid must be ROWSxCOLUMNS, each from 2 to {GRID_MAX_SIDE}, got {grid!r}"
        )
    return vals[0], vals[1]


def angular_span(covered: np.ndarray) -> tuple[float, float, bool]:
    """The angles a scan covers, from a ring of angular bins over [-π, π).

    Parameters
    ----------
    covered : ndarray of shape (B,), bool
        Bin k spans ``[-π + k 2π/B, -π + (k+1) 2π/B)``.

    Returns
    -------
    start : float
        Angle (radians) where the covered span begins.
    span : float
        Its width, ``2π`` for a full turn.
    full_turn : bool
        Every bin covered.
    """
    B = len(covered)
    width = 2 * np.pi / B
    if covered.all():
        return -np.pi, 2 * np.pi, True
    # Roll so the ring starts at an empty bin right after a covered one (no run of empty bins
    # then wraps round the end), and find the longest run of empty bins.
    k0 = int(np.flatnonzero(~covered & np.roll(covered, 1))[0])
    ring = np.roll(covered, -k0)
    best_len, best_start, run_start = 0, 0, None
    for k in range(B + 1):
        empty = k < B and not ring[k]
        if empty and run_start is None:
            run_start = k
        elif not empty and run_start is not None:
            if k - run_start > best_len:
                best_len, best_start = k - run_start, run_start
            run_start = None
    first_covered = (k0 + best_start + best_len) % B
    n_cov = B - best_len
    # One bin of margin on each side: a bin is "covered" when any sample hit it.
    margin = min(1, (best_len - 1) // 2)
    start = -np.pi + (first_covered - margin) * width
    return float(start), float((n_cov + 2 * margin) * width), False


def default_grid(cells: float, aspect: float) -> tuple[int, int]:
    """(H, W) with about ``cells`` cells and ``W / H`` about ``aspect``."""
    cells = float(np.clip(cells, GRID_MIN_CELLS, GRID_MAX_CELLS))
    aspect = float(np.clip(aspect, 1 / 16, 16))
    H = max(8, int(round(math.sqrt(cells / aspect))))
    W = max(8, int(round(cells / H)))
    return min(H, GRID_MAX_SIDE), min(W, GRID_MAX_SIDE)


def to_local(points, center, rotation):
    q = (points - center) @ rotation
    theta = np.arctan2(q[:, 0], q[:, 2])
    rho = np.hypot(q[:, 0], q[:, 2])
    return q, theta, rho


def cells(theta, zeta, start, span, zmax, dz, shape):
    H, W = shape
    rel = np.mod(theta - start, 2 * np.pi)
    c = np.floor(rel / span * W).astype(np.int64)
    r = np.floor((zmax - zeta) / dz * H).astype(np.int64)
    r = np.clip(r, 0, H - 1)  # the topmost and bottommost points sit on the grid's edges
    inside = (c >= 0) & (c < W)
    return r, c, inside
