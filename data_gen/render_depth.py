"""Render a 16-bit millimetre depth PNG of a few primitives, with its intrinsics, via Open3D.

The camera sits at the origin looking down +z (OpenCV: x right, y down). The scene: a sphere,
a box and a floor plane below the camera; rays above the horizon hit nothing and get depth 0
(no data), as an RGB-D camera reports them. Pixel (row, col) has its centre at (u, v) =
(col, row), so ``x = (col - cx) z / fx`` and ``y = (row - cy) z / fy``.

    python data_gen/render_depth.py -o scene   # writes scene.png and scene.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

#: The primitives, in metres (camera frame).
SPHERE = {"center": (-0.25, 0.05, 1.5), "radius": 0.3}
BOX = {"min": (0.15, -0.1, 1.8), "max": (0.55, 0.3, 2.2)}
FLOOR_Y = 0.5  # the plane y = 0.5 (0.5 m below the camera, y pointing down)
FLOOR = {"min": (-4.0, FLOOR_Y, 0.3), "max": (4.0, FLOOR_Y + 0.01, 4.0)}
NAMES = ("sphere", "box", "floor")


def scene_meshes():
    """Open3D tensor meshes of the sphere, the box and the floor, in that order."""
    import open3d as o3d

    sphere = o3d.geometry.TriangleMesh.create_sphere(SPHERE["radius"], resolution=120)
    sphere.translate(SPHERE["center"])
    out = [sphere]
    for b in (BOX, FLOOR):
        lo, hi = np.asarray(b["min"]), np.asarray(b["max"])
        box = o3d.geometry.TriangleMesh.create_box(*(hi - lo))
        box.translate(lo)
        out.append(box)
    return [o3d.t.geometry.TriangleMesh.from_legacy(m) for m in out]


def render(width: int = 160, height: int = 120, f: float = 150.0):
    """Cast one ray per pixel centre.

    Returns
    -------
    depth : ndarray of shape (height, width), float64
        z in metres, 0 where the ray hits nothing.
    labels : ndarray of shape (height, width), int
        Index into :data:`NAMES`, -1 for a miss.
    intrinsics : dict
        ``fx fy cx cy width height depth_scale``.
    """
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    ids = [scene.add_triangles(m) for m in scene_meshes()]
    cx, cy = (width - 1) / 2, (height - 1) / 2
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    rays = np.zeros((height, width, 6), dtype=np.float32)
    rays[..., 3] = (u - cx) / f
    rays[..., 4] = (v - cy) / f
    rays[..., 5] = 1.0  # unit z: the hit distance is the depth z
    hit = scene.cast_rays(o3d.core.Tensor(rays), nthreads=2)
    t = hit["t_hit"].numpy().astype(np.float64)
    gid = hit["geometry_ids"].numpy()
    labels = np.full(t.shape, -1, dtype=np.int64)
    for k, i in enumerate(ids):
        labels[gid == i] = k
    depth = np.where(np.isfinite(t), t, 0.0)
    intr = {"fx": f, "fy": f, "cx": cx, "cy": cy, "width": width, "height": height}
    intr["depth_scale"] = 0.001
    return depth, labels, intr


def write(stem, width: int = 160, height: int = 120, f: float = 150.0):
    """Write ``stem.png`` (uint16 millimetres, 0 = no data) and ``stem.json``; returns both."""
    import imageio.v3 as iio

    depth, labels, intr = render(width, height, f)
    mm = np.round(depth * 1000.0)
    if mm.max() > 65535:
        raise ValueError("depth exceeds the 16-bit millimetre range")
    stem = Path(stem)
    png, js = stem.with_suffix(".png"), stem.with_suffix(".json")
    iio.imwrite(png, mm.astype(np.uint16))
    js.write_text(json.dumps(intr, indent=1))
    return png, js, labels


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="scene", help="output stem")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--focal", type=float, default=525.0)
    a = ap.parse_args(argv)
    png, js, labels = write(a.output, a.width, a.height, a.focal)
    print(f"{png}, {js}: {np.count_nonzero(labels >= 0)} of {labels.size} pixels hit")


if __name__ == "__main__":
    main()
