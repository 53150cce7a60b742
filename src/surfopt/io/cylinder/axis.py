"""The axis a scan is unwrapped around: given, PCA, or through the best-fitting cylinder."""

from __future__ import annotations

import math

import numpy as np

from ...exceptions import ParameterError
from .scan import Scan


def parse_axis(axis):
    """``--axis`` -> (kind, direction or None, point or None).

    Accepted: None / ``"y"`` / ``"x"`` / ``"z"`` (optionally signed, e.g. ``"-y"``),
    ``"pca"``, ``"dx,dy,dz"`` or ``"dx,dy,dz,px,py,pz"`` (direction, and a point on the axis),
    or a sequence of 3 or 6 numbers.
    """
    if axis is None:
        return "given", np.array([0.0, 1.0, 0.0]), None
    if isinstance(axis, str):
        text = axis.strip().lower()
        if text == "pca":
            return "pca", None, None
        names = {"x": 0, "y": 1, "z": 2}
        if text.lstrip("+-") in names and len(text) <= 2:
            d = np.zeros(3)
            d[names[text.lstrip("+-")]] = -1.0 if text.startswith("-") else 1.0
            return "given", d, None
        try:
            vals = [float(v) for v in text.replace(" ", ",").split(",") if v]
        except ValueError:
            vals = []
    else:
        try:
            vals = [float(v) for v in np.ravel(axis)]
        except (TypeError, ValueError):
            vals = []
    if len(vals) not in (3, 6) or not all(math.isfinite(v) for v in vals):
        raise ParameterError(
            f"axis must be y, x, z, pca, DX,DY,DZ or DX,DY,DZ,PX,PY,PZ, got {axis!r}"
        )
    d = np.array(vals[:3])
    norm = float(np.linalg.norm(d))
    if norm == 0:
        raise ParameterError("axis: the direction is the zero vector")
    point = np.array(vals[3:]) if len(vals) == 6 else None
    return "given", d / norm, point


def scan_centroid(scan: Scan) -> np.ndarray:
    """Area-weighted centroid of a mesh's surface, or the mean of a point cloud, (3,)."""
    if scan.is_mesh:
        tri = scan.points[scan.faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        if area.sum() > 0:
            return (tri.mean(axis=1) * area[:, None]).sum(axis=0) / area.sum()
    return scan.points.mean(axis=0)


def fit_circle_center(points, weights, rotation, start) -> np.ndarray | None:
    """Centre of the circle that best fits the scan seen along the axis, or None.

    A geometric least-squares fit (robust soft-L1 loss, so ears and stray fragments pull less)
    of the distances from the axis, over the plane perpendicular to ``rotation[:, 1]``.

    Parameters
    ----------
    points : ndarray of shape (N, 3)
    weights : ndarray of shape (N,)
        Non-negative (surface areas for meshes, ones for point clouds).
    rotation : ndarray of shape (3, 3)
    start : ndarray of shape (3,)
        Where the fit starts (the centroid); the result lies in the plane through it.
    """
    from scipy.optimize import least_squares

    step = max(1, len(points) // 20000)  # a deterministic subsample is plenty for 3 unknowns
    q = (points[::step] - start) @ rotation
    w = np.sqrt(weights[::step] / max(weights[::step].mean(), 1e-300))
    u, v = q[:, 0], q[:, 2]
    r0 = float(np.median(np.hypot(u, v)))
    if not r0 > 0:
        return None

    def resid(p):
        return w * (np.hypot(u - p[0], v - p[1]) - p[2])

    try:
        fit = least_squares(resid, [0.0, 0.0, r0], loss="soft_l1", f_scale=0.05 * r0)
    except (ValueError, np.linalg.LinAlgError):
        return None
    if not (fit.success and np.isfinite(fit.x).all()):
        return None
    return start + fit.x[0] * rotation[:, 0] + fit.x[1] * rotation[:, 2]


def axis_frame(scan: Scan, axis=None, center: str = "fit") -> tuple[np.ndarray, np.ndarray, str]:
    """The axis frame: origin on the axis and rotation whose columns are its x, y (axis), z.

    Parameters
    ----------
    scan : Scan
    axis : str or sequence, optional
        See :func:`parse_axis`.
    center : {"fit", "centroid"}
        Where a direction-only axis passes: through the centre of the best-fitting cylinder of
        that direction (:func:`fit_circle_center`; it falls back to the centroid when the fit
        lands outside the scan's bounding box), or through the centroid.

    Returns
    -------
    origin : ndarray of shape (3,)
    rotation : ndarray of shape (3, 3)
        Columns: local x = y × z, local y = the axis, local z = the θ = 0 direction (the scan's
        +z made perpendicular to the axis; +x when the axis is along z).
    description : str
    """
    if center not in ("fit", "centroid"):
        raise ParameterError(f"axis_center must be fit or centroid, got {center!r}")
    kind, direction, point = parse_axis(axis)
    centroid = scan_centroid(scan)
    if kind == "pca":
        q = scan.points - scan.points.mean(axis=0)
        w, vecs = np.linalg.eigh(q.T @ q)
        direction = vecs[:, np.argmax(w)]
        if direction[1] < 0 or (direction[1] == 0 and direction.sum() < 0):
            direction = -direction  # point "up" (+y), so heads are not unwrapped upside down
    a = np.asarray(direction, dtype=float)
    for ref in (np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])):
        e = ref - a * (ref @ a)
        if np.linalg.norm(e) > 1e-3:
            break
    e = e / np.linalg.norm(e)
    rotation = np.c_[np.cross(a, e), a, e]
    through = "the given point"
    if point is not None:
        origin = np.asarray(point, dtype=float)
    else:
        origin, through = centroid, "the centroid"
        if center == "fit":
            pts, wts = _surface_samples(scan)
            fitted = fit_circle_center(pts, wts, rotation, centroid)
            lo, hi = scan.points.min(axis=0), scan.points.max(axis=0)
            if fitted is not None and line_meets_box(fitted, a, lo, hi):
                origin, through = fitted, "the fitted cylinder's centre"
    desc = (
        f"{'PCA' if kind == 'pca' else 'given'} axis ({a[0]:.4g}, {a[1]:.4g}, {a[2]:.4g}) through "
        f"{through} ({origin[0]:.4g}, {origin[1]:.4g}, {origin[2]:.4g})"
    )
    return origin, rotation, desc


def _surface_samples(scan: Scan):
    """Points standing for the surface, with weights: face centres by area, or the points."""
    if scan.is_mesh:
        tri = scan.points[scan.faces]
        area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
        if area.sum() > 0:
            return tri.mean(axis=1), area
    return scan.points, np.ones(len(scan.points))


def line_meets_box(point, direction, lo, hi) -> bool:
    """Does the infinite line ``point + t direction`` pass through the box [lo, hi]?"""
    t_lo, t_hi = -np.inf, np.inf
    pad = 1e-9 * max(1.0, float(np.max(np.abs(hi - lo))))
    for k in range(3):
        if abs(direction[k]) < 1e-15:
            if point[k] < lo[k] - pad or point[k] > hi[k] + pad:
                return False
            continue
        t1 = (lo[k] - pad - point[k]) / direction[k]
        t2 = (hi[k] + pad - point[k]) / direction[k]
        t_lo, t_hi = max(t_lo, min(t1, t2)), min(t_hi, max(t1, t2))
    return t_lo <= t_hi


# ----------------------------------------------------------------------------------------------
