"""Cylindrical scans: a head or face mesh or point cloud unwrapped to a (θ, ζ) grid of radii ρ.

The scan is seen from an axis (vertical +y through its centroid by default). In the axis frame
a point is ``(ρ sin θ, ζ, ρ cos θ)``: ζ runs along the axis, θ = 0 faces the scan's +z and θ grows
towards its +x (for the default axis, the frame is the scan's own). Grid row r is the height
``ζ0 + r dζ`` with row 0 at the top (dζ < 0), grid column c the angle ``θ0 + c dθ``, so the
unwrapped image looks like a photograph of the front.

Meshes are sampled by casting one ray per grid cell from the axis outwards with Open3D's
``RaycastingScene`` (first hit = ρ; a miss = no data). Point clouds are binned: a cell's ρ is the
median radius of the points in it; empty cells are no data. The grid spans the angles the scan
covers; when it covers all of them the grid is a full turn and θ is periodic.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import InputError, ParameterError
from ..grid import CylinderFrame, GridSurface
from . import OPTION_KINDS, register_reader
from .color import bin_mean_colors, hit_colors, scan_colors

SCAN_EXTENSIONS = (".ply", ".obj", ".off", ".stl", ".xyz")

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


@dataclass(frozen=True)
class Scan:
    """A loaded scan: points (N, 3) float64, triangles (M, 3) int64 (M = 0: a point cloud) and,
    when the file has them, vertex colours (N, 3) uint8."""

    points: np.ndarray
    faces: np.ndarray
    colors: np.ndarray | None = None

    @property
    def is_mesh(self) -> bool:
        return len(self.faces) > 0


def load_scan(path: Path) -> Scan:
    """Read a mesh or point cloud (PLY, OBJ, OFF, STL with trimesh; XYZ text with NumPy).

    Raises
    ------
    InputError
        Unreadable, or no points.
    """
    ext = path.suffix.lower()
    if ext == ".xyz":
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "input contained no data"
                pts = np.loadtxt(path, comments="#", usecols=(0, 1, 2), ndmin=2, dtype=float)
        except (ValueError, IndexError, UnicodeDecodeError) as exc:
            raise InputError(
                path, f"cannot be read as an XYZ file ({str(exc).splitlines()[0][:100]})"
            ) from None
        faces = np.zeros((0, 3), dtype=np.int64)
        colors = None
    else:
        import trimesh

        try:
            obj = trimesh.load(path, process=False, file_type=ext[1:])
        except Exception as exc:  # trimesh raises many types on malformed files
            msg = (str(exc).strip().splitlines() or [type(exc).__name__])[0][:100]
            raise InputError(path, f"cannot be read as a {ext[1:].upper()} file ({msg})") from None
        if isinstance(obj, trimesh.Scene):
            geoms = list(obj.dump()) if len(obj.geometry) else []
            meshes = [g for g in geoms if isinstance(g, trimesh.Trimesh)]
            if meshes:
                obj = trimesh.util.concatenate(meshes)
            elif geoms:
                obj = geoms[0]
            else:
                raise InputError(path, "has no points or faces")
        pts = np.asarray(getattr(obj, "vertices", np.zeros((0, 3))), dtype=np.float64)
        faces = np.asarray(getattr(obj, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
        colors = scan_colors(obj, len(pts))
    pts = pts.reshape(-1, 3)
    if len(pts) == 0:
        raise InputError(path, "has no points or faces")
    keep = np.isfinite(pts).all(axis=1)
    if not keep.all():
        if len(faces):
            raise InputError(path, f"has {np.count_nonzero(~keep)} vertices that are not finite")
        pts = pts[keep]
        colors = None if colors is None else colors[keep]
    if len(pts) < 3:
        raise InputError(path, f"has only {len(pts)} points; a scan needs many")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(pts)):
        raise InputError(path, "has faces that index missing vertices")
    return Scan(pts, faces, colors)


# ----------------------------------------------------------------------------------------------
# The axis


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
# The grid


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


def _to_local(points, center, rotation):
    q = (points - center) @ rotation
    theta = np.arctan2(q[:, 0], q[:, 2])
    rho = np.hypot(q[:, 0], q[:, 2])
    return q, theta, rho


def _cells(theta, zeta, start, span, zmax, dz, shape):
    H, W = shape
    rel = np.mod(theta - start, 2 * np.pi)
    c = np.floor(rel / span * W).astype(np.int64)
    r = np.floor((zmax - zeta) / dz * H).astype(np.int64)
    r = np.clip(r, 0, H - 1)  # the topmost and bottommost points sit on the grid's edges
    inside = (c >= 0) & (c < W)
    return r, c, inside


def _raycast(local_vertices, faces, thetas, zetas, colors=None):
    """ρ of the first hit of rays from the axis, (len(zetas), len(thetas)); inf = miss.

    With ``colors`` (N, 3): also the colour at each hit, interpolated from the hit triangle's
    vertex colours (:func:`surfopt.io.color.hit_colors`)."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(local_vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(faces, dtype=np.uint32)),
    )
    T, Z = np.meshgrid(thetas, zetas)
    rays = np.zeros(T.shape + (6,), dtype=np.float32)
    rays[..., 1] = Z
    rays[..., 3] = np.sin(T)
    rays[..., 5] = np.cos(T)
    hits = scene.cast_rays(o3d.core.Tensor(rays), nthreads=2)
    t_hit = hits["t_hit"].numpy().astype(np.float64)
    if colors is None:
        return t_hit
    ids = hits["primitive_ids"].numpy().astype(np.int64)
    return t_hit, hit_colors(faces, colors, ids, hits["primitive_uvs"].numpy(), np.isfinite(t_hit))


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
    q, theta, rho_pts = _to_local(scan.points, center, rotation)
    zeta = q[:, 1]
    zmin, zmax = float(zeta.min()), float(zeta.max())
    dz = zmax - zmin
    if not dz > 0:
        raise InputError(where, "is flat along the axis (all points at one height)")
    if scan.is_mesh:
        thetas = -np.pi + (np.arange(PROBE_COLUMNS) + 0.5) * 2 * np.pi / PROBE_COLUMNS
        zetas = zmax - (np.arange(PROBE_ROWS) + 0.5) * dz / PROBE_ROWS
        probe = _raycast(q, scan.faces, thetas, zetas)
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
        rho = _raycast(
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
                *_cells(theta, zeta, start, span, zmax, dz, (H, W)), scan.colors, (H, W)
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


def is_watertight(faces: np.ndarray) -> bool:
    """Every undirected edge of the faces used exactly twice (no boundary, no fin)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(f):
        return False
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool((counts == 2).all())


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


def _coarse_fill(theta, zeta, start, span, zmax, dz, shape=(32, 32)):
    """Share of a coarse grid's cells that hold a point (the scan's footprint, roughly)."""
    r, c, inside = _cells(theta, zeta, start, span, zmax, dz, shape)
    occ = np.zeros(shape, dtype=bool)
    occ[r[inside], c[inside]] = True
    return float(occ.mean())


def _bin_median(theta, zeta, rho, start, span, zmax, dz, shape):
    """(H, W) median radius of the points in each cell, NaN for empty cells."""
    H, W = shape
    r, c, inside = _cells(theta, zeta, start, span, zmax, dz, shape)
    cell = (r * W + c)[inside]
    vals = rho[inside]
    order = np.lexsort((vals, cell))
    cell, vals = cell[order], vals[order]
    counts = np.bincount(cell, minlength=H * W)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    out = np.full(H * W, np.nan)
    has = counts > 0
    lo = starts[has] + (counts[has] - 1) // 2
    hi = starts[has] + counts[has] // 2
    out[has] = 0.5 * (vals[lo] + vals[hi])
    return out.reshape(H, W)


def _check_dense(where, rho, n_points, shape, theta, zeta, start, span, zmax, dz):
    """Refuse grids so fine that most cells the scan covers stay empty."""
    H, W = shape
    filled = np.isfinite(rho)
    f = 4  # footprint at a 4x coarser resolution
    ch, cw = -(-H // f), -(-W // f)
    occupied = np.zeros((ch, cw), dtype=bool)
    rr, cc = np.nonzero(filled)
    occupied[rr // f, cc // f] = True
    foot = np.repeat(np.repeat(occupied, f, axis=0), f, axis=1)[:H, :W]
    share = np.count_nonzero(filled) / max(np.count_nonzero(foot), 1)
    if share < MIN_FILL:
        cells = (
            n_points / POINTS_PER_CELL / max(_coarse_fill(theta, zeta, start, span, zmax, dz), 0.05)
        )
        h, w = default_grid(cells, W / H)
        raise InputError(
            where,
            f"{n_points} points are too sparse for a {H}x{W} grid: only {100 * share:.0f}% of "
            f"the cells the scan covers got a point (at least {100 * MIN_FILL:.0f}% are "
            f"needed); use a coarser --grid, e.g. {h}x{w}",
        )


@register_reader("cylinder", SCAN_EXTENSIONS)
def read_cylinder(
    path: Path, *, axis=None, axis_center: str | None = None, grid=None, **unused
) -> GridSurface:
    """Read a head or face scan and unwrap it to a cylindrical range image.

    Parameters
    ----------
    path : Path
        ``.ply``, ``.obj``, ``.off``, ``.stl`` (mesh or point cloud) or ``.xyz`` (points).
    axis : str or sequence, optional
        ``"y"`` (default: vertical), ``"x"``, ``"z"``, ``"pca"`` (the direction of largest
        spread), ``"dx,dy,dz"``, or ``"dx,dy,dz,px,py,pz"`` (through the given point).
    axis_center : {"fit", "centroid"}, optional
        Where an axis without a point passes (default "fit": the centre of the best-fitting
        cylinder, which for a face scanned from the front lies behind the face).
    grid : str or (int, int), optional
        ``"HxW"``: rows along the axis by columns around it. Chosen from the scan's density
        when omitted.

    Returns
    -------
    GridSurface of kind "cylinder"
        ``z`` holds ρ (scan units); ``cylinder`` maps grid points back to the scan's frame.
    """
    bad = [k for k, v in unused.items() if v is not None]
    if bad:
        raise ParameterError(f"option {bad[0]!r} does not apply to cylindrical scans")
    shape = parse_grid(grid)
    scan = load_scan(path)
    center, rotation, desc = axis_frame(scan, axis, axis_center or "fit")
    lo, hi = scan.points.min(axis=0), scan.points.max(axis=0)
    if not line_meets_box(center, rotation[:, 1], lo, hi):
        raise ParameterError(
            f"axis: the {desc} misses the scan (its bounding box spans "
            f"({lo[0]:.4g}, {lo[1]:.4g}, {lo[2]:.4g}) to ({hi[0]:.4g}, {hi[1]:.4g}, {hi[2]:.4g}))"
        )
    rho, frame, info = unwrap(scan, center, rotation, shape, path=path)
    color = info.pop("color", None)
    sy, sx = abs(frame.dzeta), frame.dtheta * info["median_radius"]
    return GridSurface.from_array(
        rho,
        spacing=(sy, sx if sx > 0 else 1.0),
        kind="cylinder",
        cylinder=frame,
        color=color,
        metadata={"source": str(path), "axis": desc, **info},
    )


OPTION_KINDS.update(dict.fromkeys(("axis", "axis_center", "grid"), "cylinder"))
