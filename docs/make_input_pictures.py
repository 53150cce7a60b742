"""Regenerate the input pictures of the range-image and cylinder pages (docs/img; ~1 minute).

.venv/bin/python docs/make_input_pictures.py
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
IMG = ROOT / "docs" / "img"
SURFOPT = [str(Path(sys.executable).parent / "surfopt")]


def convert(*args):
    subprocess.run([*SURFOPT, "convert", *map(str, args), "-q"], check=True)


def shaded(mesh_path, png, view=(20, -60), title="", y_up=False):
    """A matplotlib shaded rendering of an exported mesh."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import trimesh
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    m = trimesh.load(mesh_path, process=False)
    if y_up:  # matplotlib's vertical axis is z
        m = trimesh.Trimesh(m.vertices[:, [0, 2, 1]], m.faces[:, ::-1], process=False)
    light = np.array([0.3, -0.5, 1.0])
    light /= np.linalg.norm(light)
    shade = np.clip(np.abs(m.face_normals @ light), 0.15, 1.0)
    fig = plt.figure(figsize=(6, 6))
    ax = fig.add_subplot(projection="3d")
    tris = m.vertices[m.faces]
    ax.add_collection3d(
        Poly3DCollection(tris, facecolors=plt.cm.gray(shade), edgecolor="k", linewidths=0.1)
    )
    lo, hi = m.vertices.min(0), m.vertices.max(0)
    c, r = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.view_init(*view)
    ax.set_axis_off()
    ax.set_title(title or f"{len(m.vertices)} vertices, {len(m.faces)} faces")
    fig.savefig(png, dpi=90, bbox_inches="tight")
    plt.close(fig)


def exported_faces(mesh_path, report_path, png):
    """The range image with the exported faces (grey) and the faces left out (red)."""
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import trimesh
    from matplotlib.tri import Triangulation

    rep = json.loads(Path(report_path).read_text())
    v = np.asarray(rep["vertices_rc"])
    faces = np.asarray(trimesh.load(mesh_path, process=False).faces)
    kept = {tuple(sorted(f)) for f in faces}
    tris = np.asarray(rep["triangles"])
    out = np.array([tuple(sorted(t)) not in kept for t in tris])
    fig, ax = plt.subplots(figsize=(10, 7))
    ax.add_collection(
        matplotlib.collections.PolyCollection(
            v[faces][:, :, ::-1], facecolor="0.8", edgecolor="0.3", linewidths=0.2
        )
    )
    if out.any():
        ax.triplot(Triangulation(v[:, 1], v[:, 0], tris[out]), color="crimson", lw=0.3)
    H, W = rep["grid_shape"]
    ax.set_xlim(-0.5, W - 0.5)
    ax.set_ylim(H - 0.5, -0.5)
    ax.set_aspect("equal")
    ax.set_title(
        f"{len(v)} vertices: {len(faces)} faces exported (grey), {out.sum()} left out over "
        "no-data or across depth jumps (red)"
    )
    fig.savefig(png, dpi=80, bbox_inches="tight")
    plt.close(fig)


def main():
    import pymeshlab
    import skimage

    from surfopt.io.pfm import pfm_bytes

    IMG.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp())
    with np.load(Path(skimage.__file__).parent / "data" / "motorcycle_disp.npz") as d:
        (tmp / "motorcycle.pfm").write_bytes(pfm_bytes(d["arr_0"]))
    convert(tmp / "motorcycle.pfm", "-o", tmp / "motorcycle.ply", "-n", 3000, "--method",
            "greedy", "--picture", IMG / "motorcycle.png", "--report", tmp / "m.json")  # fmt: skip
    exported_faces(tmp / "motorcycle.ply", tmp / "m.json", IMG / "motorcycle_faces.png")
    face = Path(pymeshlab.__file__).parent / "tests/sample_meshes/rangemaps/face000.ply"
    convert(face, "--kind", "cylinder", "-o", tmp / "face.ply", "-n", 800, "--method", "greedy",
            "--picture", IMG / "face000.png")  # fmt: skip
    shaded(tmp / "face.ply", IMG / "face000_mesh.png", view=(90, -90))
    spec = importlib.util.spec_from_file_location("rd", ROOT / "data_gen" / "render_depth.py")
    rd = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(rd)
    png, js, _ = rd.write(tmp / "scene", 320, 240, 300.0)
    convert(png, "--intrinsics", js, "-o", tmp / "scene.ply", "-n", 1500, "--method", "greedy",
            "--picture", IMG / "depth_scene.png")  # fmt: skip
    shaded(tmp / "scene.ply", IMG / "depth_scene_mesh.png", view=(-60, -90))
    hm = importlib.util.spec_from_file_location("hm", ROOT / "data_gen" / "head_mesh.py")
    head = importlib.util.module_from_spec(hm)
    hm.loader.exec_module(head)
    head.head_mesh(np.random.default_rng(0)).export(tmp / "head.ply")
    convert(tmp / "head.ply", "-o", tmp / "head_out.ply", "-n", 1000, "--method", "greedy")
    shaded(tmp / "head_out.ply", IMG / "head360_mesh.png", view=(10, 200), y_up=True)
    print("pictures in", IMG)


if __name__ == "__main__":
    main()
