"""Exporters: pure functions that return bytes, and one function that touches the file system.

>>> data = ply_bytes(mesh)              # doctest: +SKIP
>>> export(mesh, "out.ply")             # doctest: +SKIP  (by extension, atomic)
"""

from __future__ import annotations

from .files import check_not_inputs, check_writable, export, write_atomic, write_outputs
from .mesh import MESH_WRITERS, obj_bytes, ply_bytes
from .report import build_report, report_bytes

__all__ = [
    "MESH_WRITERS",
    "build_report",
    "check_writable",
    "export",
    "obj_bytes",
    "ply_bytes",
    "report_bytes",
    "write_atomic",
    "write_outputs",
    "check_not_inputs",
]
