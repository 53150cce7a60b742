"""Selected grid points -> world-coordinate triangle mesh.

Exported vertex k is ``result.vertices_rc[k]`` mapped to the world. The faces are the error
triangulation minus the triangles that would invent surface:

- over no-data: a triangle is left out when more than ``max_nodata`` (default
  :data:`DEFAULT_MAX_NODATA`) of the grid points it covers, edges included, are no data. Specks
  of missing data much smaller than a triangle are bridged, as the error triangulation does;
  ``max_nodata=0`` keeps only faces that cover no no-data point at all;
- across a depth jump (range images by default, any kind when ``max_depth_jump`` is given): a
  triangle is left out when the depth jumps along one of its edges, by more than
  ``max_depth_jump`` times the nearer depth per pixel walked (:func:`surfopt.engine._mesh_kernels.
  edges_jump`, MVE's relative test).

A full-turn cylindrical scan is periodic in θ: its triangles already wrap round the seam
(:mod:`surfopt.engine.periodic`; the no-data cut measures them in their unwrap, :func:`faces_to_keep`),
and a closed scan gets a cap on each end (:func:`surfopt.caps.cap_faces`, no new vertex), so the
mesh is watertight.

Both options are arguments of :func:`faces_to_keep` / :func:`to_mesh` (never read from the
surface). :func:`to_mesh` can also subtract a world offset (:func:`world_offset`, so that large
UTM coordinates survive float32 formats), give each vertex the texture coordinate of its pixel
(``texture=``), and close the surface into a watertight print solid (``solid=``,
:func:`close_solid`).
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from .engine import _mesh_kernels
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


def world_coordinates(surface, rows, cols, z) -> np.ndarray:
    """Map grid points with heights to world coordinates: ``surface.frame.world`` (see
    :meth:`surfopt.grid.SurfaceFrame.world`).

    Parameters
    ----------
    surface : GridSurface or SurfaceFrame
    rows, cols : ndarray of shape (k,)
        Grid coordinates (may be fractional).
    z : ndarray of shape (k,)

    Returns
    -------
    ndarray of shape (k, 3), float64
    """
    return surface.frame.world(rows, cols, z)


#: ``--origin`` choices: subtract a point near the data, or write world coordinates as they are.
ORIGIN_MODES = ("auto", "none")


def world_offset(surface, vertices: np.ndarray, mode: str | None = None):
    """The world offset subtracted from exported vertices (exported + offset = world).

    Parameters
    ----------
    surface : GridSurface or SurfaceFrame
    vertices : ndarray of shape (n, 3), float64
        World coordinates.
    mode : {"auto", "none"} or None
        auto: the centre of the vertices' x, y bounding box rounded to a whole unit (z is
        left alone, so heights stay heights); none: no offset. None picks auto for
        georeferenced surfaces (UTM-sized coordinates would lose centimetres in float32)
        and none otherwise (pixel or spacing units, as before).

    Returns
    -------
    ndarray of shape (3,), float64
    """
    if mode is None:
        mode = "auto" if surface.georeferenced else "none"
    if mode not in ORIGIN_MODES:
        raise ParameterError(f"--origin must be auto or none, got {mode!r}")
    if mode == "none" or not len(vertices):
        return np.zeros(3)
    lo, hi = vertices[:, :2].min(axis=0), vertices[:, :2].max(axis=0)
    return np.r_[np.round((lo + hi) / 2), 0.0]


def texture_coordinates(shape, rows, cols) -> np.ndarray:
    """OBJ/glTF-style texture coordinates of grid points: pixel centres of an (H, W) image.

    ``u = (c + 0.5) / W``, ``v = 1 - (r + 0.5) / H`` (v runs up the image, as OBJ and
    trimesh expect; glTF writers flip it).

    Returns
    -------
    ndarray of shape (k, 2), float64
    """
    H, W = shape
    r = np.asarray(rows, dtype=np.float64)
    c = np.asarray(cols, dtype=np.float64)
    return np.c_[(c + 0.5) / W, 1.0 - (r + 0.5) / H]


def _resolve(surface: GridSurface, max_nodata, max_depth_jump):
    if max_nodata is None:
        max_nodata = DEFAULT_MAX_NODATA
    if max_depth_jump is None:
        max_depth_jump = DEFAULT_MAX_DEPTH_JUMP if surface.kind == "range" else math.inf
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

    On a full-turn cylinder (``surface.periodic``) the triangles are periodic: each is measured
    in its minimal unwrap (:func:`surfopt.engine.periodic.unwrap_columns`) on the grid repeated
    twice side by side, so a triangle across the seam counts the grid points it really covers.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), int
    triangles : ndarray of shape (m, 3), int
    max_nodata : float, optional
        Default :data:`DEFAULT_MAX_NODATA`.
    max_depth_jump : float, optional
        Default :data:`DEFAULT_MAX_DEPTH_JUMP` for range images and off (inf) for the other
        kinds.

    Returns
    -------
    ndarray of shape (m,), bool
    """
    max_nodata, tau = _resolve(surface, max_nodata, max_depth_jump)
    v = np.asarray(vertices_rc, dtype=np.int64).reshape(-1, 2)
    if not surface.periodic:
        return _keep(surface.z, surface.valid, v[:, 0], v[:, 1], triangles, max_nodata, tau)
    from .engine.periodic import unwrap_columns

    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if not len(t):
        return np.zeros(0, dtype=bool)
    W = surface.shape[1]
    u = unwrap_columns(v[t, 1], W)
    u -= (u.min(axis=1, keepdims=True) // W) * W  # leftmost corner in [0, W): all in [0, 2W)
    twice = np.r_[np.arange(W), np.arange(W)]
    own = np.arange(3 * len(t)).reshape(-1, 3)  # each triangle its own corners
    return _keep(
        surface.z[:, twice], surface.valid[:, twice], v[t, 0].ravel(), u.ravel(), own,
        max_nodata, tau,
    )  # fmt: skip


def to_mesh(
    surface,
    result,
    *,
    keep=None,
    heights=None,
    max_nodata: float | None = None,
    max_depth_jump: float | None = None,
    offset=None,
    texture: np.ndarray | None = None,
    solid: float | None = None,
) -> trimesh.Trimesh:
    """The optimized surface as a mesh in world coordinates, with vertex normals.

    Parameters
    ----------
    surface : GridSurface or SurfaceFrame
        A frame (no pixels: a tiled raster) needs ``keep`` and the heights (``heights`` or
        ``result.vertices_z``).
    result : Result
        Needs ``vertices_rc``, ``triangles`` and optionally ``vertices_z``.
    keep : ndarray of shape (m,), bool, optional
        Faces to export (default: :func:`faces_to_keep`).
    heights : ndarray of shape (n,), optional
        The vertices' grid heights, when ``result.vertices_z`` is None (default: read from
        ``surface.z``).
    max_nodata, max_depth_jump : optional
        Passed to :func:`faces_to_keep`.
    offset : array_like of shape (3,), optional
        Subtracted from every vertex (:func:`world_offset`); exported + offset = world.
    texture : ndarray of shape (H, W, 3), uint8, optional
        An image aligned with the grid: the mesh gets texture visuals whose coordinate for
        vertex k is the centre of its pixel (:func:`texture_coordinates`).
    solid : float, optional
        Close the surface into a watertight solid whose flat base lies this far below the
        lowest vertex (beyond the farthest one for range images): :func:`close_solid`.

    Returns
    -------
    trimesh.Trimesh
        ``metadata``: ``frame`` (:data:`surfopt.grid.MESH_FRAMES`) and ``solid`` (bool). Vertex k < n is
        ``result.vertices_rc[k]``; faces wind so that normals point up (height
        fields), towards the camera (range images) or outwards (cylinders). Closed full-turn
        cylinders get their two caps (faces only: still n vertices). Solids append the n base vertices
        (vertex n + k below vertex k), then any extra base vertices (:func:`close_solid`).
    """
    rc = np.asarray(result.vertices_rc, dtype=np.float64).reshape(-1, 2)
    v = np.rint(rc).astype(np.int64)
    tris = np.asarray(result.triangles, dtype=np.int64).reshape(-1, 3)
    frame = surface.frame
    vz = vertex_heights(surface, result, heights)
    verts = frame.world(rc[:, 0], rc[:, 1], vz)
    if offset is not None:
        verts = verts - np.asarray(offset, dtype=np.float64).reshape(3)
    opts = {"max_nodata": max_nodata, "max_depth_jump": max_depth_jump}
    if keep is None:
        keep = faces_to_keep(surface, v, tris, **opts)
    faces = tris[np.asarray(keep, dtype=bool)]
    if frame.flips_winding:
        faces = faces[:, [0, 2, 1]]
    if frame.periodic and frame.cylinder.closed and solid is None:
        from .caps import cap_faces

        faces = np.concatenate([faces, cap_faces(verts, faces, frame.cylinder.rotation)])
    source = np.arange(len(verts))
    if solid is not None:
        if frame.kind == "cylinder":
            raise ParameterError("--solid applies to height and range images, not to scans")
        verts, faces, source = close_solid(verts, faces, solid, up=frame.up)
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False, validate=False)
    # the exporters turn each file's axes from this (surfopt.export.orient)
    mesh.metadata.update(frame=frame.mesh_frame, solid=solid is not None)
    if texture is not None:
        mesh.visual = _texture_visuals(frame, texture, rc[source])
    _ = mesh.vertex_normals  # computed now, so exporters write them
    return mesh


def _texture_visuals(surface, texture: np.ndarray, rc: np.ndarray):
    from PIL import Image

    img = np.ascontiguousarray(texture, dtype=np.uint8)
    if img.ndim != 3 or img.shape[:2] != surface.shape or img.shape[2] != 3:
        raise ParameterError(
            f"the colour image must be (H, W, 3) = {(*surface.shape, 3)}, got {img.shape}"
        )
    uv = texture_coordinates(surface.shape, rc[:, 0], rc[:, 1])
    material = trimesh.visual.material.SimpleMaterial(image=Image.fromarray(img))
    return trimesh.visual.TextureVisuals(uv=uv, material=material)


def vertex_heights(surface, result, heights=None) -> np.ndarray:
    """The heights of ``result``'s vertices: ``result.vertices_z`` (least squares, free
    positions), else ``heights``, else the grid's at the (rounded) vertices.

    Returns
    -------
    ndarray of shape (n,), float64
    """
    if result.vertices_z is not None:
        return result.vertices_z
    if heights is not None:
        return heights
    v = np.rint(np.asarray(result.vertices_rc, dtype=np.float64)).astype(np.int64).reshape(-1, 2)
    return surface.z[v[:, 0], v[:, 1]]


def close_solid(vertices: np.ndarray, faces: np.ndarray, base: float, *, up: float = 1.0):
    """Close a height-field mesh into a watertight solid: walls down to a flat base, a bottom.

    The bottom is the top's triangulation again, flattened onto the base plane and wound the
    other way; each boundary edge of the top gets a wall of two triangles. Where the kept faces
    only touch at a vertex (two boundary loops through it), each fan of faces there gets its own
    base vertex, so that every edge of the solid has exactly two faces; the top keeps every
    face and vertex.

    Parameters
    ----------
    vertices : ndarray of shape (n, 3), float64
    faces : ndarray of shape (m, 3), int
        Wound so that normals point along ``up`` (out of the solid's top).
    base : float
        Distance (> 0) from the lowest vertex (along ``up``) to the base plane.
    up : {1.0, -1.0}
        The world z direction of the top: +1 for height fields, -1 for range images (the top
        faces the camera, the base lies beyond the farthest point).

    Returns
    -------
    vertices : ndarray of shape (2n + k, 3)
        The n top vertices unchanged, their n copies on the base plane, then k more base copies
        of vertices where fans touch.
    faces : ndarray of shape (2m + 2b, 3), int64
        The top faces first (unchanged), the bottom, then the walls of the b boundary edges.
    source : ndarray of shape (2n + k,), int64
        The top vertex each vertex stands for (itself, or the one it lies under).
    """
    base = float(base)
    if not (np.isfinite(base) and base > 0):
        raise ParameterError(f"--solid: the base must be a positive distance, got {base!r}")
    vertices = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(faces):
        raise ParameterError("--solid: no faces are left to close into a solid")
    n = len(vertices)
    used = np.unique(faces)
    lowest = (vertices[used, 2] * up).min() * up
    bottom = vertices.copy()
    bottom[:, 2] = lowest - up * base
    # Directed edges (corner j -> j+1 of face i); a boundary edge has no reverse twin.
    start, end = faces.reshape(-1), faces[:, [1, 2, 0]].reshape(-1)
    key, twin = start * n + end, end * n + start
    rim = np.flatnonzero(~np.isin(key, twin))
    below = faces + n  # the base vertex of each face corner
    extra = []
    out_count = np.bincount(start[rim], minlength=n)
    pinched = np.flatnonzero(out_count > 1)
    # faces around each vertex, once: corner k of the flattened faces belongs to face k // 3
    by_vertex = np.argsort(start, kind="stable")
    first = np.searchsorted(start[by_vertex], pinched)
    last = np.searchsorted(start[by_vertex], pinched, side="right")
    for a, i, j in zip(pinched.tolist(), first.tolist(), last.tolist(), strict=True):
        around = by_vertex[i:j] // 3
        for fan in sorted(_fans(faces, a, around), key=len)[:-1]:
            idx = n + n + len(extra)
            extra.append(int(a))
            sel = np.asarray(fan)
            below[sel] = np.where(faces[sel] == a, idx, below[sel])
    flat_below = below.reshape(-1)
    u, w = start[rim], end[rim]
    face_of, corner = rim // 3, rim % 3
    u_b = flat_below[face_of * 3 + corner]
    w_b = flat_below[face_of * 3 + (corner + 1) % 3]
    walls = np.concatenate([np.c_[w, u, u_b], np.c_[w, u_b, w_b]])
    out = np.concatenate([faces, below[:, [0, 2, 1]], walls])
    extra = np.asarray(extra, dtype=np.int64)
    verts = np.concatenate([vertices, bottom, bottom[extra]])
    return verts, out, np.concatenate([np.arange(n), np.arange(n), extra])


def _fans(faces: np.ndarray, a: int, idx: np.ndarray) -> list:
    """The faces ``idx`` around vertex ``a`` grouped into fans (joined through edges at ``a``)."""
    parent: dict = {}

    def find(x):
        while parent.setdefault(x, x) != x:
            x = parent[x]
        return x

    for f in idx:
        others = [int(x) for x in faces[f] if x != a]
        parent[find(others[0])] = find(others[1])
    groups: dict = {}
    for f in idx:
        groups.setdefault(find(int(next(x for x in faces[f] if x != a))), []).append(int(f))
    return list(groups.values())


def result_surface_distance(surface: GridSurface, result) -> dict | None:
    """Distance from a cylindrical scan's points to a result's world mesh (mean, RMS, max).

    :func:`surfopt.evaluation.surface.surface_distance` against ``surface.cylinder.
    scan_points``; None for other kinds."""
    f = surface.cylinder
    if surface.kind != "cylinder" or f is None or f.scan_points is None:
        return None
    from .evaluation.surface import surface_distance

    m = to_mesh(surface, result)
    return surface_distance(f.scan_points, m.vertices, m.faces)
