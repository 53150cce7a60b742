"""Exporters: pure functions that return bytes, and one function that touches the file system.

>>> data = ply_bytes(mesh)              # doctest: +SKIP
>>> export(mesh, "out.ply")             # doctest: +SKIP  (by extension, atomic)
"""

from __future__ import annotations

from .bundle import Bundle, ExportOptions, bundle, companion_paths
from .files import check_not_inputs, check_writable, export, write_atomic, write_outputs
from .mesh import (
    MESH_WRITERS,
    glb_bytes,
    gltf_bytes,
    obj_bytes,
    ply_bytes,
    stl_bytes,
    terrain_bytes,
)
from .report import build_report, error_statistics, report_bytes

__all__ = [
    "MESH_WRITERS",
    "Bundle",
    "ExportOptions",
    "build_report",
    "bundle",
    "check_writable",
    "companion_paths",
    "error_statistics",
    "export",
    "glb_bytes",
    "gltf_bytes",
    "obj_bytes",
    "ply_bytes",
    "report_bytes",
    "stl_bytes",
    "terrain_bytes",
    "write_atomic",
    "write_outputs",
    "check_not_inputs",
]
