"""Error on the surface: how far a scan's points lie from a mesh, in the scan's units.

Eq. (1) measures the error in ρ on the grid; a person comparing a cylindrical conversion to a
decimator wants the distance from the scan itself to the mesh. This is that: the unsigned
distance from each reference point (the scan's vertices, or its points) to the nearest point of
the mesh's triangles (Open3D's ``RaycastingScene.compute_distance``, float32).
"""

from __future__ import annotations

import numpy as np


def point_distances(points, vertices, faces) -> np.ndarray:
    """(N,) float64 unsigned distance from each point (N, 3) to the mesh (vertices, faces)."""
    import open3d as o3d

    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not len(f) or not len(p):
        return np.full(len(p), np.inf)
    # Distances in float32 about a local origin, so large coordinates keep their precision.
    o = np.asarray(vertices, dtype=np.float64).mean(axis=0)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(np.asarray(vertices) - o, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(f, dtype=np.uint32)),
    )
    q = o3d.core.Tensor(np.ascontiguousarray(p - o, dtype=np.float32))
    return scene.compute_distance(q, nthreads=2).numpy().astype(np.float64)


def surface_distance(points, vertices, faces) -> dict:
    """Mean, RMS and largest distance from the points to the mesh.

    Parameters
    ----------
    points : array_like of shape (N, 3)
        The reference (for a cylindrical scan, ``surface.cylinder.scan_points``).
    vertices : array_like of shape (n, 3)
    faces : array_like of shape (m, 3), int

    Returns
    -------
    dict
        ``{"mean", "rms", "max", "points"}`` (distances in the points' units).
    """
    d = point_distances(points, vertices, faces)
    return {
        "mean": float(d.mean()),
        "rms": float(np.sqrt(np.mean(d * d))),
        "max": float(d.max()),
        "points": int(len(d)),
    }
