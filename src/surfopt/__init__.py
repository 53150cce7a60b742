"""surfopt: height, range and cylindrical scans to the best triangle mesh a vertex budget allows.

>>> import surfopt
>>> surface = surfopt.read_surface("dem.png")                      # doctest: +SKIP
>>> result = surfopt.optimize(surface, 1000)                       # doctest: +SKIP
>>> surfopt.export(surfopt.to_mesh(surface, result), "dem.ply")    # doctest: +SKIP
"""

from __future__ import annotations

__version__ = "0.1.0"

from .evaluation.eq1 import Evaluation, evaluate, sse
from .exceptions import InputError, ParameterError, SurfoptError
from .export import export  # the subpackage's name would otherwise shadow the function
from .grid import CylinderFrame, GridSurface, Intrinsics
from .optimize import Result, optimize

__all__ = [
    "CylinderFrame",
    "Evaluation",
    "GridSurface",
    "InputError",
    "Intrinsics",
    "ParameterError",
    "Result",
    "SurfoptError",
    "__version__",
    "evaluate",
    "export",
    "optimize",
    "read_surface",
    "sse",
    "to_mesh",
]


def __getattr__(name):
    # Heavy modules (trimesh, imageio, open3d) load only when used.
    if name == "read_surface":
        from .io import read_surface

        return read_surface
    if name == "to_mesh":
        from .mesh import to_mesh

        return to_mesh
    raise AttributeError(f"module 'surfopt' has no attribute {name!r}")
