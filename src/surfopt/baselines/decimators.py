"""Wrappers around the quadric edge-collapse decimators users compare us with.

A decimator is given the full-resolution grid mesh (every valid pixel a vertex, two triangles
per grid cell, a triangle kept when its three corners are valid; x = col, y = row in grid
units, z = height) and a target triangle count. Neither ``fast_simplification`` nor Open3D takes
a vertex count, so :func:`decimate_to` calibrates the target until the decimated mesh has
within ``rtol`` (1 %) of ``n`` vertices, and records the count it reached.

Before decimating, the mesh is moved to its centroid and scaled uniformly so that its (x, y)
extent is 1, and its heights are multiplied by ``z_scale``; the result is mapped back. A uniform
scale changes nothing geometric; it keeps ``fast_simplification``'s absolute collapse thresholds
meaningful. ``z_scale`` does change the problem: a quadric decimator minimises 3-D distance,
which on steep ground is below the vertical error scored here, while on a flattened mesh
``fast_simplification``'s threshold schedule lets it collapse almost any edge early, in no
useful order. ``"auto"`` (the default) decimates the mesh as it is (``z_scale`` 1: grid units,
z = height) and only when the decimator stalls above its target (``fast_simplification`` on
steep terrain such as jacksboro in pixel units) retries with the heights divided by 10, up to
three times. What other scales measured is in the README ("How surfopt compares").
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ParameterError
from ..grid import GridSurface

#: Height multiplier before decimation: a number, or "auto" (1, divided by 10 on each stall).
DEFAULT_Z_SCALE = "auto"
AUTO_SCALES = (1.0, 0.1, 0.01, 0.001)


@dataclass
class Decimation:
    """A decimated mesh and how it was obtained.

    Attributes
    ----------
    vertices : ndarray of shape (k, 3), float64
        ``(col, row, z)`` in grid units and height units.
    triangles : ndarray of shape (m, 3), int64
    backend : str
    target_faces : int
        The target of the run kept.
    n_requested : int
    seconds : float
        Wall time of the kept run alone (what a user who knew the target would pay).
    calibration_seconds : float
        Wall time of all runs, the kept one included.
    runs : list of (target_faces, vertices, z_scale)
    within_tolerance : bool
        Whether the kept run is within ``rtol`` of ``n_requested`` vertices.
    z_scale : float
        Height multiplier used in the normalised frame.
    stalled : bool
        The decimator stopped well above its target face count, so no target reaches ``n``.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    backend: str
    target_faces: int
    n_requested: int
    seconds: float
    calibration_seconds: float
    runs: list = field(default_factory=list)
    within_tolerance: bool = True
    z_scale: float = 1.0
    stalled: bool = False

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)


def grid_mesh(surface: GridSurface) -> tuple[np.ndarray, np.ndarray]:
    """The full-resolution mesh of a grid: what a decimator starts from.

    Every grid cell is split along its (r, c)-(r+1, c+1) diagonal; each of its two triangles is
    kept when its three corners are valid. Valid pixels no kept triangle uses are left out.

    Parameters
    ----------
    surface : GridSurface

    Returns
    -------
    vertices : ndarray of shape (k, 3), float64
        ``(col, row, z)``, row-major.
    triangles : ndarray of shape (m, 3), int64
        Counter-clockwise in (col, row).
    """
    H, W = surface.shape
    valid = surface.valid
    idx = np.arange(H * W, dtype=np.int64).reshape(H, W)
    a, b = idx[:-1, :-1], idx[:-1, 1:]  # (r, c), (r, c+1)
    c, d = idx[1:, :-1], idx[1:, 1:]  # (r+1, c), (r+1, c+1)
    va, vb, vc, vd = valid[:-1, :-1], valid[:-1, 1:], valid[1:, :-1], valid[1:, 1:]
    # Counter-clockwise in (col, row): a -> b -> d (upper right), a -> d -> c (lower left).
    # Splitting 3-valid cells along the other diagonal would cover a few more border pixels,
    # but made fast_simplification stall above its target on the motorcycle map.
    up, low = va & vb & vd, va & vd & vc
    parts = [np.c_[a[up], b[up], d[up]], np.c_[a[low], d[low], c[low]]]
    tris = np.concatenate(parts)
    used = np.unique(tris)
    remap = np.full(H * W, -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    rows, cols = used // W, used % W
    verts = np.c_[cols.astype(np.float64), rows.astype(np.float64), surface.z[rows, cols]]
    return verts, remap[tris]


def _fast_simplification(vertices, triangles, target_faces):
    import fast_simplification

    v, f = fast_simplification.simplify(
        vertices, triangles.astype(np.int64), target_count=target_faces
    )
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def _open3d(vertices, triangles, target_faces):
    import open3d as o3d

    mesh = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(triangles.astype(np.int32))
    )
    out = mesh.simplify_quadric_decimation(int(target_faces))
    return np.asarray(out.vertices, dtype=np.float64), np.asarray(out.triangles, dtype=np.int64)


#: backend name -> fn(vertices (k, 3), triangles (m, 3), target_faces) -> (vertices, triangles)
DECIMATORS = {"fast-simplification": _fast_simplification, "open3d": _open3d}


def available(backend: str) -> str | None:
    """None when ``backend`` can run here, else why not (one line)."""
    if backend not in DECIMATORS:
        return f"unknown decimator {backend!r}; choose from {', '.join(DECIMATORS)}"
    module = {"fast-simplification": "fast_simplification", "open3d": "open3d"}[backend]
    try:
        __import__(module)
    except Exception as exc:  # a missing package, or open3d's missing libusb
        return f"{module} cannot be imported ({str(exc).splitlines()[0][:100]})"
    return None


def compact(vertices: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop degenerate triangles (repeated index) and unused vertices; merge equal vertices."""
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    verts = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    uniq, inverse = np.unique(verts, axis=0, return_inverse=True)
    tris = inverse.reshape(-1)[tris]
    keep = (tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])
    tris = tris[keep]
    used = np.unique(tris)
    remap = np.full(len(uniq), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return uniq[used], remap[tris]


def resolve_z_scale(z_scale) -> float | str:
    """A validated ``z_scale``: a positive float, or ``"auto"``."""
    if isinstance(z_scale, str) and z_scale == "auto":
        return "auto"
    try:
        s = float(z_scale)
    except (TypeError, ValueError):
        raise ParameterError(
            f"z_scale: must be a positive number or 'auto', got {z_scale!r}"
        ) from None
    if not (np.isfinite(s) and s > 0):
        raise ParameterError(f"z_scale: must be a positive number or 'auto', got {z_scale!r}")
    return s


def decimate(backend: str, vertices, triangles, target_faces: int, *, z_scale=1.0):
    """One decimation run in the normalised frame, mapped back; compacted.

    Parameters
    ----------
    backend : {"fast-simplification", "open3d"}
    vertices : ndarray of shape (k, 3), float64
    triangles : ndarray of shape (m, 3), int64
    target_faces : int
    z_scale : float or "auto"
        ``"auto"`` is 1 here (the retries on stalls are :func:`decimate_to`'s).

    Returns
    -------
    vertices : ndarray of shape (k', 3), float64
    triangles : ndarray of shape (m', 3), int64
    """
    if backend not in DECIMATORS:
        raise ParameterError(
            f"backend: unknown decimator {backend!r}; choose from {', '.join(DECIMATORS)}"
        )
    v = np.asarray(vertices, dtype=np.float64)
    s = resolve_z_scale(z_scale)
    s = 1.0 if s == "auto" else s
    center = v.mean(axis=0)
    ext = float(np.ptp(v[:, :2], axis=0).max()) or 1.0
    scale = np.array([1.0 / ext, 1.0 / ext, s / ext])
    out_v, out_f = DECIMATORS[backend](
        (v - center) * scale, np.asarray(triangles), int(target_faces)
    )
    return compact(out_v / scale + center, out_f)


def decimate_to(
    surface: GridSurface,
    n: int,
    backend: str,
    *,
    rtol: float = 0.01,
    max_runs: int = 12,
    z_scale=DEFAULT_Z_SCALE,
    mesh=None,
) -> Decimation:
    """Decimate the grid mesh of ``surface`` to about ``n`` vertices.

    The target face count starts at ``2 n`` (a disc-like mesh has about twice as many faces as
    vertices) and is corrected from each run's vertex count (a proportional step after the first
    run, then secant steps through the two runs nearest ``n``, bisection when a step leaves the
    bracket), until a run lands within ``rtol`` of
    ``n`` or ``max_runs`` runs are spent; the run closest to ``n`` is kept.

    Parameters
    ----------
    surface : GridSurface
    n : int
        Vertices wanted.
    backend : {"fast-simplification", "open3d"}
    rtol : float
        Relative tolerance on the vertex count.
    max_runs : int
    z_scale : float or "auto"
        See the module docstring; with ``"auto"`` a stalled run is retried at the next of
        :data:`AUTO_SCALES`.
    mesh : (vertices, triangles), optional
        The grid mesh, when already built.

    Returns
    -------
    Decimation
    """
    verts, tris = grid_mesh(surface) if mesh is None else mesh
    n = int(n)
    if n < 3:
        raise ParameterError(f"n: must be at least 3, got {n}")
    if n >= len(verts):
        raise ParameterError(f"n = {n} is not below the {len(verts)} vertices of the grid mesh")
    zs = resolve_z_scale(z_scale)
    scales = AUTO_SCALES if zs == "auto" else (zs,)
    t_all = time.perf_counter()
    runs: list[tuple[int, int, float]] = []
    for s in scales:
        d = _calibrate(backend, verts, tris, n, s, rtol, max_runs, runs)
        if not d.stalled:
            break
    d.calibration_seconds = float(time.perf_counter() - t_all)
    d.runs = runs
    return d


def _calibrate(backend, verts, tris, n, s, rtol, max_runs, runs) -> Decimation:
    """Search the target face count at one height scale (appends to ``runs``)."""
    m_full = len(tris)
    mine: list[tuple[int, int]] = []
    best = None
    stalled = False
    target = min(max(2 * n, 1), m_full - 1)
    lo_t, hi_t = 1, m_full - 1  # bracket of targets: lo gives <= n vertices, hi >= n
    for _ in range(max_runs):
        t0 = time.perf_counter()
        v, f = decimate(backend, verts, tris, target, z_scale=s)
        secs = time.perf_counter() - t0
        k = len(v)
        mine.append((int(target), int(k)))
        runs.append((int(target), int(k), float(s)))
        if best is None or abs(k - n) < abs(best[1] - n):
            best = (v, k, f, target, secs)
        if abs(k - n) <= rtol * n:
            break
        if k > n and len(f) > 1.1 * target:
            # The decimator stopped short of its target (fast_simplification does so when every
            # remaining collapse is refused); asking for fewer faces would not help.
            stalled = True
            break
        if k < n:
            lo_t = max(lo_t, target + 1)
        else:
            hi_t = min(hi_t, target - 1)
        if lo_t > hi_t:
            break
        nxt = _next_target(mine, n, lo_t, hi_t)
        if any(t == nxt for t, _ in mine):
            break
        target = nxt
    v, k, f, target, secs = best
    return Decimation(
        vertices=v,
        triangles=f,
        backend=backend,
        target_faces=int(target),
        n_requested=n,
        seconds=float(secs),
        calibration_seconds=0.0,
        runs=[],
        within_tolerance=abs(k - n) <= rtol * n,
        z_scale=float(s),
        stalled=stalled,
    )


def _next_target(runs, n, lo_t, hi_t) -> int:
    """The next target face count: a secant step through the two runs nearest ``n``, or a
    proportional step after the first run."""
    pts = sorted(runs, key=lambda r: abs(r[1] - n))[:2]
    (t1, k1) = pts[0]
    if len(pts) == 2 and pts[1][1] != k1:
        t2, k2 = pts[1]
        guess = t1 + (n - k1) * (t2 - t1) / (k2 - k1)
    else:
        guess = t1 * n / max(k1, 1)  # vertices roughly proportional to faces
    guess = int(round(guess))
    if not (lo_t <= guess <= hi_t):
        guess = (lo_t + hi_t) // 2
    return guess
