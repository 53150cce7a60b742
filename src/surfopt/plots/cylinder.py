"""Pictures of a cylindrical conversion: the unwrapped range image with the mesh over it, and the
mesh shaded in 3-D from the front and from behind (across the seam, at θ = ±180°)."""

from __future__ import annotations

import numpy as np

from .common import palette_png, png, pyplot


def _unwrapped_segments(vertices_rc, triangles, W):
    """Triangle edges as (k, 2, 2) (col, row) segments, each drawn in its minimal unwrap and
    again one turn over, so the triangles across the seam show on both sides."""
    from ..engine.periodic import unwrap_columns

    v = np.asarray(vertices_rc, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    cols = unwrap_columns(v[t, 1].astype(np.int64), W).astype(np.float64)
    rows = v[t, 0]
    seg = []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        s = np.stack([np.c_[cols[:, a], rows[:, a]], np.c_[cols[:, b], rows[:, b]]], axis=1)
        seg.append(s)
    seg = np.concatenate(seg)
    return np.concatenate([seg + [[shift, 0]] for shift in (-W, 0, W)])


def unwrapped_png(surface, result, *, title: str = "") -> bytes:
    """The ρ image in (θ, ζ) with the mesh's edges over it; PNG bytes."""
    from matplotlib.collections import LineCollection

    plt = pyplot()
    H, W = surface.shape
    f = surface.cylinder
    fig, ax = plt.subplots(figsize=(10, 10 * max(H / W, 0.3) + 0.8), dpi=110)
    im = ax.imshow(np.ma.masked_invalid(surface.z), cmap="viridis", interpolation="nearest")
    seg = _unwrapped_segments(result.vertices_rc, result.triangles, W)
    ax.add_collection(LineCollection(seg, colors="white", linewidths=0.35, alpha=0.9))
    v = np.asarray(result.vertices_rc)
    ax.plot(v[:, 1], v[:, 0], ".", color="red", ms=1.5)
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)
    if f is not None:
        ticks = np.linspace(0, W - 1, 7)
        ax.set_xticks(ticks, [f"{np.degrees(f.theta0 + t * f.dtheta):.0f}°" for t in ticks])
        ax.set_xlabel("θ (the seam is at the left and right edges)" if surface.periodic else "θ")
    ax.set_ylabel("row (ζ down the axis)")
    fig.colorbar(im, ax=ax, shrink=0.7, label="ρ (scan units)")
    ax.set_title(title or f"unwrapped scan, {len(v)} vertices")
    fig.tight_layout()
    return palette_png(fig)


def _shaded(ax, verts, faces, view_dir, up):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-300
    light = view_dir + 0.5 * up
    light /= np.linalg.norm(light)
    shade = np.clip(n @ light, 0, 1) * 0.8 + 0.15
    col = np.c_[shade * 0.85, shade * 0.8, shade * 0.75, np.ones_like(shade)]
    ax.add_collection3d(Poly3DCollection(tri, facecolors=col, edgecolors=(0, 0, 0, 0.12),
                                         linewidths=0.1))  # fmt: skip


def views_png(surface, result, *, title: str = "") -> bytes:
    """The exported mesh shaded, seen from the front (θ = 0) and from behind (θ = 180°, the
    seam); PNG bytes."""
    from ..mesh import to_mesh

    plt = pyplot()
    m = to_mesh(surface, result)
    f = surface.cylinder
    rot = np.asarray(f.rotation)
    local = (np.asarray(m.vertices) - np.asarray(f.center)) @ rot  # (x, ζ, z) of the axis frame
    faces = np.asarray(m.faces)
    fig = plt.figure(figsize=(11, 6), dpi=110)
    span = np.ptp(local, axis=0).max() / 2
    mid = (local.max(axis=0) + local.min(axis=0)) / 2
    for k, (name, theta) in enumerate(
        (("front (θ = 0°)", 0.0), ("behind (θ = 180°, the seam)", np.pi))
    ):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        # Plot axes: x -> local x, y -> local z, z -> ζ (up); a swap of two axes, so the faces
        # are re-wound to keep their normals outwards.
        pts = local[:, [0, 2, 1]]
        view = np.array([np.sin(theta), np.cos(theta), 0.0])
        _shaded(ax, pts, faces[:, [0, 2, 1]], view, np.array([0.0, 0.0, 1.0]))
        ax.view_init(elev=8, azim=np.degrees(np.arctan2(view[1], view[0])))
        c = mid[[0, 2, 1]]
        ax.set_xlim(c[0] - span, c[0] + span)
        ax.set_ylim(c[1] - span, c[1] + span)
        ax.set_zlim(c[2] - span, c[2] + span)
        ax.set_box_aspect((1, 1, 1))
        ax.set_axis_off()
        ax.set_title(name)
    fig.suptitle(title or f"{len(m.vertices)} vertices, {len(faces)} faces"
                 + (", watertight" if m.is_watertight else ""))  # fmt: skip
    fig.tight_layout()
    return png(fig)
