"""Which way is up in an exported file, in which units, and prints scaled to a slicer's bed.

A mesh from :func:`surfopt.mesh.to_mesh` names its coordinate frame in
``mesh.metadata["frame"]`` (:data:`FRAMES`); a mesh without one is taken to be Z-up:

- ``"z_up"``: height images (x east / along the columns, y north / against the rows, z up),
  right-handed; the GIS and 3-D printing convention;
- ``"camera"``: range images, OpenCV camera coordinates (x right, y down, z forward);
- ``"scan"``: cylindrical scans, in the scan file's own coordinates (surfopt cannot know its up);
- ``"y_up"``: x right, y up, z towards the viewer, right-handed: glTF's frame, and what Blender's
  OBJ importer, three.js and most game engines expect.

Every change of frame here is a rotation (determinant +1), so faces keep their winding and
normals stay outward. ``mesh.metadata["metres_per_unit"]`` says how long one unit is when it is
known (a projected CRS, a print in millimetres); glTF, whose unit is the metre, is scaled by it.
"""

from __future__ import annotations

import math

import numpy as np

from ..exceptions import ParameterError

#: The frames a mesh can name in ``metadata["frame"]``.
FRAMES = ("z_up", "camera", "scan", "y_up")
#: ``--up`` choices.
UP_AXES = ("z", "y")

_I = np.eye(3)
#: Z-up -> Y-up: (x, y, z) -> (x, z, -y). North (+y) goes to -Z, away from a viewer at +Z.
Z_TO_Y = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])
#: OpenCV camera -> Y-up (OpenGL / glTF camera): (x, y, z) -> (x, -y, -z), the view as the
#: camera saw it; for a range solid also its relief frame (top, towards the camera, along +z).
CAMERA_FLIP = np.diag([1.0, -1.0, -1.0])

#: (frame, up) -> (rotation, frame after it). ``up="z"`` keeps surfopt's own coordinates for
#: every kind (range images stay in the camera's frame, as Open3D and OpenCV expect).
_ROTATIONS = {
    ("z_up", "z"): (_I, "z_up"),
    ("z_up", "y"): (Z_TO_Y, "y_up"),
    ("camera", "z"): (_I, "camera"),
    ("camera", "y"): (CAMERA_FLIP, "y_up"),
    ("scan", "z"): (_I, "scan"),
    ("scan", "y"): (_I, "scan"),
    ("y_up", "y"): (_I, "y_up"),
    ("y_up", "z"): (Z_TO_Y.T, "z_up"),
}


def frame_of(mesh) -> str:
    """The frame a mesh names (``"z_up"`` when it names none)."""
    frame = (getattr(mesh, "metadata", None) or {}).get("frame", "z_up")
    if frame not in FRAMES:
        raise ParameterError(f"mesh frame must be one of {', '.join(FRAMES)}, got {frame!r}")
    return frame


def check_up(up: str) -> str:
    """Validate an ``--up`` value."""
    if up not in UP_AXES:
        raise ParameterError(f"--up must be z or y, got {up!r}")
    return up


def up_rotation(frame: str, up: str) -> tuple[np.ndarray, str]:
    """The rotation taking a mesh in ``frame`` to one whose up axis is ``up``.

    Returns
    -------
    rotation : ndarray of shape (3, 3)
        Exported = ``rotation @ v`` for each vertex v.
    frame : str
        The frame of the rotated mesh.
    """
    return _ROTATIONS[(frame, check_up(up))]


def oriented(mesh, up: str):
    """``mesh`` rotated so that ``up`` is its up axis (the same object when nothing turns).

    Vertex order, faces and visuals are kept; normals are rotated with the vertices.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    up : {"z", "y"}

    Returns
    -------
    trimesh.Trimesh
    """
    rot, frame = up_rotation(frame_of(mesh), up)
    if rot is _I:
        return mesh
    return _transformed(mesh, rot, np.zeros(3), 1.0, frame=frame)


def _transformed(mesh, rot, shift, scale, **metadata):
    """A copy with vertices ``(rot @ v - shift) * scale`` and normals ``rot @ n``."""
    import trimesh

    v = (np.asarray(mesh.vertices, dtype=np.float64) @ rot.T - shift) * scale
    out = trimesh.Trimesh(
        vertices=v, faces=mesh.faces, visual=mesh.visual.copy(), process=False, validate=False
    )
    out.metadata.update({**mesh.metadata, **metadata})
    if len(mesh.vertices):
        # set, not recomputed: the rotation keeps them, and so keeps what exporters write
        out.vertex_normals = np.asarray(mesh.vertex_normals, dtype=np.float64) @ rot.T
    return out


#: Metres in the linear units a CRS may name (:attr:`surfopt.grid.CRSInfo.units`).
_UNIT_METRES = {"metre": 1.0, "meter": 1.0, "foot": 0.3048, "us survey foot": 1200 / 3937}


def metres_per_unit(crs) -> float | None:
    """Metres in one unit of a projected CRS's x and y (None: unknown, or degrees)."""
    if crs is None or crs.geographic or not crs.units:
        return None
    known = _UNIT_METRES.get(crs.units.strip().lower())
    if known is not None:
        return known
    try:
        import pyproj

        factor = pyproj.CRS.from_wkt(crs.wkt).axis_info[0].unit_conversion_factor
    except Exception:  # an unusual WKT: then the units are simply not converted
        return None
    return float(factor) if factor and math.isfinite(factor) else None


def print_frame(mesh):
    """The rotation to a print solid's relief frame (its top along +z): identity for height
    images (and scans), :data:`CAMERA_FLIP` for range images (their top faces the camera)."""
    return CAMERA_FLIP if frame_of(mesh) == "camera" else _I


def print_scale(vertices: np.ndarray, frame: str, size_mm: float) -> float:
    """Millimetres per world unit that make the longer horizontal side ``size_mm`` long.

    Parameters
    ----------
    vertices : ndarray of shape (n, 3)
        The vertices the faces use (the top of the solid: the base adds nothing sideways).
    frame : str
        Their frame (:data:`FRAMES`); x and y are horizontal in the relief frame of each.
    size_mm : float
    """
    v = np.asarray(vertices, dtype=np.float64)
    rot = CAMERA_FLIP if frame == "camera" else _I
    side = float(np.ptp(v @ rot.T, axis=0)[:2].max()) if len(v) else 0.0
    if not side > 0:
        raise ParameterError("--print-size: the mesh has no horizontal extent to scale")
    return float(size_mm) / side


def to_print(mesh, scale: float):
    """A solid scaled for a slicer: millimetres, its top up (+z), standing on z = 0 with its
    corner at the origin of the bed.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        A closed solid (``--solid``) in world units.
    scale : float
        Millimetres per world unit (:func:`print_scale`).

    Returns
    -------
    mesh : trimesh.Trimesh
        Frame ``"z_up"``, ``metres_per_unit`` 0.001.
    rotation : ndarray of shape (3, 3)
    corner : ndarray of shape (3,)
        In the rotated world units: exported = ``(rotation @ v - corner) * scale``.
    """
    rot = print_frame(mesh)
    v = np.asarray(mesh.vertices, dtype=np.float64) @ rot.T
    used = np.unique(np.asarray(mesh.faces, dtype=np.int64))
    corner = v[used].min(axis=0) if len(used) else np.zeros(3)
    out = _transformed(mesh, rot, corner, scale, frame="z_up", metres_per_unit=0.001)
    return out, rot, corner
