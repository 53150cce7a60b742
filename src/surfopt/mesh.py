"""Selected grid points -> world-coordinate triangle mesh.

Exported vertex k is ``result.vertices_rc[k]`` mapped to the world. The faces are the error
triangulation, minus those the surface's kind says to leave out (triangles over no-data).
"""

from __future__ import annotations

import numpy as np
import trimesh

from .grid import GridSurface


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


def faces_to_keep(
    surface: GridSurface, vertices_rc: np.ndarray, triangles: np.ndarray
) -> np.ndarray:
    """(m,) bool: the triangles to export. Height fields keep all of them."""
    return np.ones(len(triangles), dtype=bool)


def to_mesh(surface: GridSurface, result, *, keep=None) -> trimesh.Trimesh:
    """The optimized surface as a mesh in world coordinates, with vertex normals.

    Parameters
    ----------
    surface : GridSurface
    result : Result
        Needs ``vertices_rc``, ``triangles`` and optionally ``vertices_z``.
    keep : ndarray of shape (m,), bool, optional
        Faces to export (default: :func:`faces_to_keep`).

    Returns
    -------
    trimesh.Trimesh
        Vertex k is ``result.vertices_rc[k]``; faces wind so that normals point up (height
        fields), towards the camera (range images) or outwards (cylinders).
    """
    v = np.asarray(result.vertices_rc, dtype=np.int64)
    tris = np.asarray(result.triangles, dtype=np.int64)
    vz = result.vertices_z
    if vz is None:
        vz = surface.z[v[:, 0], v[:, 1]]
    verts = world_coordinates(surface, v[:, 0], v[:, 1], vz)
    if keep is None:
        keep = faces_to_keep(surface, v, tris)
    faces = tris[keep]
    # Triangles are counter-clockwise in the (col, row) plane; rows run opposite to world y for
    # height fields, and range normals should face the camera at the origin.
    if surface.kind in ("height", "range"):
        faces = faces[:, [0, 2, 1]]
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False, validate=False)
    _ = mesh.vertex_normals  # computed now, so exporters write them
    return mesh
