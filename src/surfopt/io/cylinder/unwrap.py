"""Unwrapping a scan around its axis to a (θ, ζ) grid of radii ρ."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...exceptions import InputError
from ...grid import CylinderFrame
from ..color import bin_mean_colors
from .cloud import _bin_median, _check_dense, _coarse_fill
from .grid import (
    CLOSED_END_RADIUS,
    MAX_REFERENCE_POINTS,
    POINTS_PER_CELL,
    PROBE_COLUMNS,
    PROBE_ROWS,
    angular_span,
    default_grid,
    to_local,
)
from .rays import raycast
from .scan import Scan, is_watertight


def unwrap(scan: Scan, center, rotation, grid=None, *, path: Path | None = None):
    """Unwrap a scan around an axis.

    Parameters
    ----------
    scan : Scan
    center : ndarray of shape (3,)
    rotation : ndarray of shape (3, 3)
        From :func:`axis_frame`.
    grid : (int, int), optional
        (H, W); chosen from the point density when None.

    Returns
    -------
    rho : ndarray of shape (H, W), float64
        Radii; NaN where there is no data.
    frame : CylinderFrame
    info : dict
        How the grid was chosen (for the metadata); ``info["color"]`` is the (H, W, 3) uint8
        colour of each cell when the scan has vertex colours.
    """
    where = path if path is not None else "scan"
    q, theta, rho_pts = to_local(scan.points, center, rotation)
    zeta = q[:, 1]
    zmin, zmax = float(zeta.min()), float(zeta.max())
    dz = zmax - zmin
    if not dz > 0:
        raise InputError(where, "is flat along the axis (all points at one height)")
    if scan.is_mesh:
        thetas = -np.pi + (np.arange(PROBE_COLUMNS) + 0.5) * 2 * np.pi / PROBE_COLUMNS
        zetas = zmax - (np.arange(PROBE_ROWS) + 0.5) * dz / PROBE_ROWS
        probe = raycast(q, scan.faces, thetas, zetas)
        hit = np.isfinite(probe)
        # Two rows at least: a stray fragment at the back is not coverage.
        covered = hit.sum(axis=0) >= 2
        if not covered.any():
            raise InputError(where, "is not hit by any ray from the axis (the axis misses it)")
        rho_typ = float(np.median(probe[hit]))
    else:
        bins = int(np.clip(len(rho_pts) // 20, 36, PROBE_COLUMNS))
        k = np.floor((theta + np.pi) / (2 * np.pi) * bins).astype(np.int64) % bins
        covered = np.bincount(k, minlength=bins) > 0
        rho_typ = float(np.median(rho_pts))
    start, span, full = angular_span(covered)
    if grid is None:
        if scan.is_mesh:
            fill = float(hit[:, _span_mask(thetas, start, span)].mean())
            cells = len(scan.points) / max(fill, 0.05)
        else:
            fill = _coarse_fill(theta, zeta, start, span, zmax, dz)
            cells = len(scan.points) / POINTS_PER_CELL / max(fill, 0.05)
        grid = default_grid(cells, span * max(rho_typ, 1e-12) / dz)
        chosen = "from the scan's density"
    else:
        chosen = "given"
    H, W = grid
    dtheta, dzeta = span / W, -dz / H
    frame_theta0, frame_zeta0 = start + 0.5 * dtheta, zmax + 0.5 * dzeta
    color = None
    if scan.is_mesh:
        rho = raycast(
            q,
            scan.faces,
            frame_theta0 + np.arange(W) * dtheta,
            frame_zeta0 + np.arange(H) * dzeta,
            colors=scan.colors,
        )
        if scan.colors is not None:
            rho, color = rho
        rho[~np.isfinite(rho)] = np.nan
    else:
        rho = _bin_median(theta, zeta, rho_pts, start, span, zmax, dz, (H, W))
        _check_dense(where, rho, len(rho_pts), (H, W), theta, zeta, start, span, zmax, dz)
        if scan.colors is not None:
            color = bin_mean_colors(
                *cells(theta, zeta, start, span, zmax, dz, (H, W)), scan.colors, (H, W)
            )
    n_valid = int(np.count_nonzero(np.isfinite(rho)))
    if n_valid < 3:
        raise InputError(
            where, f"gives only {n_valid} grid cells with data around the axis; check --axis"
        )
    closed = bool(full) and _closed_ends(scan, rho, rho_typ)
    step = max(1, -(-len(scan.points) // MAX_REFERENCE_POINTS))
    frame = CylinderFrame(
        closed=closed,
        scan_points=np.ascontiguousarray(scan.points[::step], dtype=np.float64),
        center=tuple(float(v) for v in center),
        rotation=tuple(tuple(float(v) for v in row) for row in rotation),
        theta0=float(frame_theta0),
        dtheta=float(dtheta),
        zeta0=float(frame_zeta0),
        dzeta=float(dzeta),
        full_turn=bool(full),
    )
    info = {
        "grid": [H, W],
        "grid_chosen": chosen,
        "theta_span_degrees": float(np.degrees(span)),
        "full_turn": bool(full),
        "closed": closed,
        "median_radius": rho_typ,
        "scan_points": int(len(scan.points)),
        "scan_faces": int(len(scan.faces)),
    }
    if color is not None:
        info["color"] = color
    return rho, frame, info


def _closed_ends(scan: Scan, rho: np.ndarray, rho_typ: float) -> bool:
    """A full-turn scan is closed when its end rows are complete and it is watertight (meshes)
    or curls in towards the axis at both ends (point clouds: the end rows' median radius is
    under :data:`CLOSED_END_RADIUS` of the scan's)."""
    ends = rho[[0, -1]]
    if not np.isfinite(ends).all():
        return False
    if scan.is_mesh:
        return is_watertight(scan.faces)
    return bool((np.median(ends, axis=1) < CLOSED_END_RADIUS * rho_typ).all())


def _span_mask(thetas, start, span):
    return np.mod(thetas - start, 2 * np.pi) < span
