"""Meshes onto the (θ, ζ) grid: one ray per cell from the axis outwards (Open3D)."""

from __future__ import annotations

import numpy as np

from ..color import hit_colors


def raycast(local_vertices, faces, thetas, zetas, colors=None):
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
