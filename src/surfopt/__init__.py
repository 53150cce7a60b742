"""surfopt: height, range and cylindrical scans to the best triangle mesh a vertex budget allows.

>>> import surfopt
>>> surface = surfopt.read_surface("dem.png")                      # doctest: +SKIP
>>> result = surfopt.optimize(surface, 1000)                       # doctest: +SKIP
>>> surfopt.export(surfopt.to_mesh(surface, result), "dem.ply")    # doctest: +SKIP
>>> surfopt.convert("dem.png", "dem.ply", n=1000, report="dem.json")  # doctest: +SKIP
"""

from __future__ import annotations

import sys
import types

from .version import __version__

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
    "convert",
    "evaluate",
    "export",
    "optimize",
    "read_surface",
    "sse",
    "to_mesh",
]

#: Where each public name lives: loaded on first use, so that ``import surfopt`` (and
#: ``surfopt --help``) does not pay for numpy, scipy, trimesh or the engine until they are needed.
_LAZY = {
    "CylinderFrame": "grid",
    "Evaluation": "evaluation.eq1",
    "GridSurface": "grid",
    "InputError": "exceptions",
    "Intrinsics": "grid",
    "ParameterError": "exceptions",
    "Result": "optimize",
    "SurfoptError": "exceptions",
    "convert": "workflows.api",
    "evaluate": "evaluation.eq1",
    "export": "export",
    "optimize": "optimize",
    "read_surface": "io",
    "sse": "evaluation.eq1",
    "to_mesh": "mesh",
}


class _Package(types.ModuleType):
    """``surfopt`` itself: ``surfopt.export`` and ``surfopt.optimize`` are the functions, even
    after their subpackages of the same names are imported (the import system then binds each
    subpackage to its name here, which would shadow the function)."""

    def __setattr__(self, name, value):
        if name in ("export", "optimize") and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package


def __getattr__(name):
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module 'surfopt' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{where}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
