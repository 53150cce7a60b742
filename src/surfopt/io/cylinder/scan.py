"""Loading a scan: a mesh or point cloud from PLY, OBJ, OFF, STL or XYZ."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...exceptions import InputError
from ..color import scan_colors

SCAN_EXTENSIONS = (".ply", ".obj", ".off", ".stl", ".xyz")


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


def is_watertight(faces: np.ndarray) -> bool:
    """Every undirected edge of the faces used exactly twice (no boundary, no fin)."""
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not len(f):
        return False
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    return bool((counts == 2).all())
