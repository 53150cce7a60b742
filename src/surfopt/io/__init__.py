"""Importers: each turns one kind of source into a :class:`~surfopt.grid.GridSurface`.

``read_surface(path, kind="auto", **options)`` checks the path, picks the importer for the kind
(guessed from the file when ``kind="auto"``) and wraps whatever goes wrong into one
:class:`~surfopt.exceptions.InputError` line that names the file.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..exceptions import InputError, ParameterError, SurfoptError
from ..grid import GridSurface

#: kind -> reader(path, **options) -> GridSurface. Importer modules add themselves here.
READERS: dict = {}
#: Extensions each kind can read (lower case, with the dot), for ``kind="auto"`` and messages.
EXTENSIONS: dict = {}
#: Functions ``guess(path) -> kind or None`` tried in order for ``kind="auto"``.
GUESSERS: list = []
#: Importer options that only one kind takes: giving one settles ``kind="auto"``.
OPTION_KINDS: dict = {}
#: Options of the exporter (``surfopt.mesh.to_mesh``), not of an importer: refused here, so
#: that they travel as arguments to the exporter instead of riding on the surface.
MESH_OPTIONS = ("max_nodata", "max_depth_jump")


def register_reader(kind: str, extensions):
    """Decorator: ``fn(path, **options) -> GridSurface`` reads ``kind`` files."""

    def deco(fn):
        READERS[kind] = fn
        EXTENSIONS[kind] = tuple(extensions)
        return fn

    return deco


def _load_builtin():
    # Importing an importer module registers it; done lazily so `import surfopt` stays light.
    import importlib

    for name in ("height", "range", "cylinder"):  # height also registers GeoTIFF/GDAL rasters
        importlib.import_module(f"{__name__}.{name}")


def guess_kind(path: Path) -> str:
    """The kind of a file for ``kind="auto"``: asked of each guesser, then by extension."""
    _load_builtin()
    for guess in GUESSERS:
        kind = guess(path)
        if kind:
            return kind
    ext = path.suffix.lower()
    for kind in ("height", "range", "cylinder"):
        if ext in EXTENSIONS.get(kind, ()):
            return kind
    known = sorted({e for exts in EXTENSIONS.values() for e in exts})
    raise InputError(
        path, f"unknown file type {ext or '(none)'!r}; surfopt reads {' '.join(known)}"
    )


def read_surface(path, kind: str = "auto", **options) -> GridSurface:
    """Read a height image, range image or scan into a grid surface.

    Parameters
    ----------
    path : str or os.PathLike
    kind : {"auto", "height", "range", "cylinder"}
    **options
        Importer options, for example ``z_scale``, ``spacing``, ``invalid_value`` (height);
        ``depth_scale``, ``intrinsics`` (range); ``grid``, ``axis`` (cylinder).

    Returns
    -------
    GridSurface

    Raises
    ------
    InputError
        One line naming the file and the problem.
    """
    _load_builtin()
    p = Path(os.fspath(path))
    if not p.exists():
        raise InputError(p, "no such file")
    if p.is_dir():
        raise InputError(p, "is a folder, not a file")
    if not stat.S_ISREG(p.stat().st_mode):
        # a FIFO or a link to /dev/zero would block or never end: never open one
        raise InputError(p, "is not a regular file (a pipe, device or socket); give a file")
    if not os.access(p, os.R_OK):
        raise InputError(p, "cannot be read (permission denied)")
    if p.stat().st_size == 0:
        raise InputError(p, "is empty")
    for k in MESH_OPTIONS:
        if options.get(k) is not None:
            raise ParameterError(
                f"{k} is an export option: pass it to surfopt.to_mesh, not to read_surface"
            )
        options.pop(k, None)
    if kind == "auto":
        hinted = {
            OPTION_KINDS[k] for k, v in options.items() if v is not None and k in OPTION_KINDS
        }
        if len(hinted) == 1 and p.suffix.lower() in EXTENSIONS.get(next(iter(hinted)), ()):
            kind = hinted.pop()
        else:
            kind = guess_kind(p)
    if kind not in READERS:
        raise ParameterError(
            f"kind must be auto or one of {', '.join(sorted(READERS))}, got {kind!r}"
        )
    ext = p.suffix.lower()
    if ext not in EXTENSIONS.get(kind, ()):
        others = [k for k in ("height", "range", "cylinder") if ext in EXTENSIONS.get(k, ())]
        hint = f"; it is read as {' or '.join(others)}" if others else ""
        raise InputError(
            p,
            f"kind {kind} reads {' '.join(EXTENSIONS[kind])} files, not {ext or '(no extension)'}"
            + hint,
        )
    try:
        surface = READERS[kind](p, **options)
    except InputError:
        raise
    except SurfoptError as exc:
        raise InputError(p, str(exc)) from exc
    from ..limits import surface_problem

    why = surface_problem(surface) or _shape_problem(surface)
    if why:
        raise InputError(p, why)
    if "source" not in surface.metadata:
        surface = surface.with_metadata(source=str(p))
    return surface


def _shape_problem(surface: GridSurface) -> str | None:
    """Why the valid points cannot carry a triangle mesh (fewer than 3, or all on one line)."""
    import numpy as np

    if np.count_nonzero(surface.valid) > max(surface.shape):
        return None  # a line meets at most max(H, W) grid points
    r, c = np.nonzero(surface.valid)
    if len(r) < 3:
        return f"has {len(r)} valid points; a mesh needs at least 3 that are not on one line"
    p = np.c_[r, c].astype(np.int64) - np.array([r[0], c[0]], dtype=np.int64)
    far = p[np.argmax(np.abs(p).sum(axis=1))]
    if not np.any(p[:, 0] * far[1] - p[:, 1] * far[0]):
        return (
            f"its {len(r)} valid points all lie on one line; a mesh needs points that span an area"
        )
    return None
