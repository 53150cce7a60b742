"""Selected grid points -> world-coordinate triangle mesh.

Exported vertex k is ``result.vertices_rc[k]`` mapped to the world. The faces are the error
triangulation minus the triangles that would invent surface:

- over no-data: a triangle is left out when more than ``max_nodata`` (default
  :data:`DEFAULT_MAX_NODATA`) of the grid points it covers, edges included, are no data. Specks
  of missing data much smaller than a triangle are bridged, as the error triangulation does;
  ``max_nodata=0`` keeps only faces that cover no no-data point at all;
- across a depth jump (range images by default, any kind when ``max_depth_jump`` is given): a
  triangle is left out when the depth jumps along one of its edges, by more than
  ``max_depth_jump`` times the nearer depth per pixel walked (:func:`surfopt.engine.export_kernels.
  edges_jump`, MVE's relative test).

A full-turn cylindrical scan is periodic in θ: a strip of triangles zips the selected vertices of
the last column to those of the first, so the exported mesh has no crack at the seam.

Both options live in ``surface.metadata`` (``read_surface`` puts ``max_nodata`` and
``max_depth_jump`` there) or are passed to :func:`faces_to_keep` / :func:`to_mesh`.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from .engine import export_kernels as _mesh_kernels
from .exceptions import ParameterError
from .grid import GridSurface

#: Share of a face's grid points that may be no data before the face is left out.
DEFAULT_MAX_NODATA = 0.1
#: Relative depth change per pixel above which a range-image edge crosses a discontinuity.
DEFAULT_MAX_DEPTH_JUMP = 0.1


def mesh_options(max_nodata=None, max_depth_jump=None) -> dict:
    """Validate the export options; returns only those given.

    Parameters
    ----------
    max_nodata : float, optional
        In [0, 1] (0: no face covers any no-data point; 1: keep every face).
    max_depth_jump : float, optional
        Non-negative; ``inf`` disables the depth-jump cut.
    """
    out: dict = {}
    if max_nodata is not None:
        v = float(max_nodata)
        if not 0 <= v <= 1:
            raise ParameterError(f"max_nodata must be in [0, 1], got {max_nodata!r}")
        out["max_nodata"] = v
    if max_depth_jump is not None:
        v = float(max_depth_jump)
        if math.isnan(v) or v < 0:
            raise ParameterError(f"max_depth_jump must be >= 0 (inf: off), got {max_depth_jump!r}")
        out["max_depth_jump"] = v
    return out


def world_coordinates(surface: GridSurface, rows, cols, z) -> np.ndarray:
    """Map grid points with heights to world coordinates.

    Parameters
    ----------
    surface : GridSurface
    rows, cols : ndarray of shape (k,)
        Grid coordinates (may be fractional).
    z : ndarray of shape (k,)
        Heights in the surface's units (depth for range images, radius for cylinders).

    Returns
    -------
    ndarray of shape (k, 3), float64
        height: ``(x0 + c*sx, y0 - r*sy, z)``;
        range with intrinsics: OpenCV camera coordinates ``((c-cx) z/fx, (r-cy) z/fy, z)``;
        range without intrinsics: pixel coordinates ``(c, r, z)``;
        cylinder: ``center + R @ (ρ sin θ, ζ, ρ cos θ)``.
    """
    r = np.asarray(rows, dtype=np.float64)
    c = np.asarray(cols, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    if surface.kind == "range":
        k = surface.intrinsics
        if k is None:
            return np.c_[c, r, z]
        return np.c_[(c - k.cx) * z / k.fx, (r - k.cy) * z / k.fy, z]
    if surface.kind == "cylinder":
        f = surface.cylinder
        if f is None:
            raise ValueError("a cylinder surface needs its CylinderFrame")
        theta = f.theta0 + c * f.dtheta
        zeta = f.zeta0 + r * f.dzeta
        local = np.c_[z * np.sin(theta), zeta, z * np.cos(theta)]
        return np.asarray(f.center) + local @ np.asarray(f.rotation).T
    sy, sx = surface.spacing
    y0, x0 = surface.origin
    return np.c_[x0 + c * sx, y0 - r * sy, z]


def _resolve(surface: GridSurface, max_nodata, max_depth_jump):
    md = surface.metadata
    if max_nodata is None:
        max_nodata = md.get("max_nodata", DEFAULT_MAX_NODATA)
    if max_depth_jump is None:
        default = DEFAULT_MAX_DEPTH_JUMP if surface.kind == "range" else math.inf
        max_depth_jump = md.get("max_depth_jump", default)
    opts = mesh_options(max_nodata, max_depth_jump)
    return opts["max_nodata"], opts["max_depth_jump"]


def _keep(z, valid, rows, cols, tris, max_nodata, tau) -> np.ndarray:
    """Kernel driver: (m,) bool, False for triangles over no-data or across depth jumps."""
    if not len(tris):
        return np.zeros(0, dtype=bool)
    rows = np.ascontiguousarray(rows, dtype=np.int64)
    cols = np.ascontiguousarray(cols, dtype=np.int64)
    tris = np.ascontiguousarray(tris, dtype=np.int64)
    counts = _mesh_kernels.triangle_counts(~valid, rows, cols, tris)
    keep = counts[:, 1] <= max_nodata * counts[:, 0]
    if math.isfinite(tau):
        edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
        uniq, inverse = np.unique(edges, axis=0, return_inverse=True)
        # Walk each edge once, from its lower-indexed end, so shared edges agree.
        jumps = _mesh_kernels.edges_jump(
            z, valid, rows[uniq[:, 0]], cols[uniq[:, 0]], rows[uniq[:, 1]], cols[uniq[:, 1]], tau
        )
        keep &= ~jumps[inverse.reshape(-1)].reshape(3, -1).any(axis=0)
    return keep


def faces_to_keep(
    surface: GridSurface,
    vertices_rc: np.ndarray,
    triangles: np.ndarray,
    *,
    max_nodata: float | None = None,
    max_depth_jump: float | None = None,
) -> np.ndarray:
    """Which triangles of the error triangulation to export.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int
    triangles : ndarray of shape (m, 3), int
    max_nodata : float, optional
        Default: ``surface.metadata["max_nodata"]`` or :data:`DEFAULT_MAX_NODATA`.
    max_depth_jump : float, optional
        Default: ``surface.metadata["max_depth_jump"]``, else :data:`DEFAULT_MAX_DEPTH_JUMP`
        for range images and off (inf) for the other kinds.

    Returns
    -------
    ndarray of shape (m,), bool
    """
    max_nodata, tau = _resolve(surface, max_nodata, max_depth_jump)
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    return _keep(surface.z, surface.valid, v[:, 0], v[:, 1], triangles, max_nodata, tau)


def seam_triangles(surface: GridSurface, vertices_rc: np.ndarray) -> np.ndarray:
    """The strip that closes a full-turn cylinder between its last and first columns.

    The selected vertices of column W-1 and of column 0 (seen at column W, one step further
    round) are zipped in order of row: each triangle takes the next vertex from the chain
    whose next row comes first.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int

    Returns
    -------
    ndarray of shape (k, 3), int64
        Indices into ``vertices_rc``, counter-clockwise in the (col, row) plane once the
        column-0 vertices are placed at column W. Empty unless ``surface.periodic``.
    """
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    if not surface.periodic:
        return np.zeros((0, 3), dtype=np.int64)
    W = surface.shape[1]
    left = np.flatnonzero(v[:, 1] == W - 1)
    left = left[np.argsort(v[left, 0], kind="stable")]
    right = np.flatnonzero(v[:, 1] == 0)
    right = right[np.argsort(v[right, 0], kind="stable")]
    if len(left) + len(right) < 3 or not len(left) or not len(right):
        return np.zeros((0, 3), dtype=np.int64)
    out = []
    i = j = 0
    while i < len(left) - 1 or j < len(right) - 1:
        step_left = j == len(right) - 1 or (
            i < len(left) - 1 and v[left[i + 1], 0] <= v[right[j + 1], 0]
        )
        if step_left:
            out.append((left[i], right[j], left[i + 1]))
            i += 1
        else:
            out.append((left[i], right[j], right[j + 1]))
            j += 1
    return np.asarray(out, dtype=np.int64)


def seam_keep(
    surface: GridSurface,
    vertices_rc: np.ndarray,
    seam: np.ndarray,
    *,
    max_nodata: float | None = None,
    max_depth_jump: float | None = None,
) -> np.ndarray:
    """:func:`faces_to_keep` for seam triangles, on the grid extended by column 0 at column W."""
    if not len(seam):
        return np.zeros(0, dtype=bool)
    max_nodata, tau = _resolve(surface, max_nodata, max_depth_jump)
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    W = surface.shape[1]
    ext = lambda a: np.concatenate([a, a[:, :1]], axis=1)  # noqa: E731
    cols = v[:, 1].copy()
    cols[cols == 0] = W  # only seam triangles are measured here: column 0 sits past W-1
    return _keep(ext(surface.z), ext(surface.valid), v[:, 0], cols, seam, max_nodata, tau)


def to_mesh(
    surface: GridSurface,
    result,
    *,
    keep=None,
    max_nodata: float | None = None,
    max_depth_jump: float | None = None,
) -> trimesh.Trimesh:
    """The optimized surface as a mesh in world coordinates, with vertex normals.

    Parameters
    ----------
    surface : GridSurface
    result : Result
        Needs ``vertices_rc``, ``triangles`` and optionally ``vertices_z``.
    keep : ndarray of shape (m,), bool, optional
        Faces to export (default: :func:`faces_to_keep`).
    max_nodata, max_depth_jump : optional
        Passed to :func:`faces_to_keep`.

    Returns
    -------
    trimesh.Trimesh
        Vertex k is ``result.vertices_rc[k]``; faces wind so that normals point up (height
        fields), towards the camera (range images) or outwards (cylinders). Full-turn cylinders
        get the seam strip (:func:`seam_triangles`).
    """
    v = np.asarray(result.vertices_rc, dtype=np.int64)
    tris = np.asarray(result.triangles, dtype=np.int64).reshape(-1, 3)
    vz = result.vertices_z
    if vz is None:
        vz = surface.z[v[:, 0], v[:, 1]]
    verts = world_coordinates(surface, v[:, 0], v[:, 1], vz)
    opts = {"max_nodata": max_nodata, "max_depth_jump": max_depth_jump}
    if keep is None:
        keep = faces_to_keep(surface, v, tris, **opts)
    faces = tris[np.asarray(keep, dtype=bool)]
    seam = seam_triangles(surface, v)
    if len(seam):
        faces = np.concatenate([faces, seam[seam_keep(surface, v, seam, **opts)]])
    # Triangles are counter-clockwise in the (col, row) plane, whose normal is d(col) x d(row)
    # mapped to the world: down for height fields (rows run against world y), away from the
    # camera for range images, and along dθ·dζ for cylinders (outwards when positive).
    flip = surface.kind in ("height", "range")
    if surface.kind == "cylinder" and surface.cylinder is not None:
        flip = surface.cylinder.dtheta * surface.cylinder.dzeta < 0
    if flip:
        faces = faces[:, [0, 2, 1]]
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False, validate=False)
    _ = mesh.vertex_normals  # computed now, so exporters write them
    return mesh
