"""The one place that writes files: atomically, so a reader never sees a partial file."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..exceptions import InputError, ParameterError


def check_writable(path, extensions=None) -> Path:
    """Fail early, before any work, if ``path`` cannot be written.

    Parameters
    ----------
    path : str or os.PathLike
    extensions : iterable of str, optional
        Allowed suffixes (lower case, with the dot).

    Returns
    -------
    Path
    """
    p = Path(os.fspath(path))
    if extensions is not None and p.suffix.lower() not in extensions:
        raise ParameterError(
            f"{p}: unsupported output type {p.suffix or '(none)'!r}; use {' or '.join(extensions)}"
        )
    if p.is_dir():
        raise InputError(p, "is a folder; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(p, f"cannot be written: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(p, f"cannot be written: folder {parent} is not writable")
    return p


def write_atomic(path, data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path``, then rename it over ``path``.

    Parameters
    ----------
    path : str or os.PathLike
    data : bytes

    Returns
    -------
    Path
    """
    p = check_writable(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return p


def export(mesh, path, *, ascii: bool = False) -> Path:
    """Write ``mesh`` to ``path``, the format chosen by the extension (.ply or .obj), atomically.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    path : str or os.PathLike
    ascii : bool
        ASCII PLY instead of binary (OBJ is always text).
    """
    from .mesh import MESH_WRITERS

    p = check_writable(path, tuple(MESH_WRITERS))
    return write_atomic(p, MESH_WRITERS[p.suffix.lower()](mesh, ascii=ascii))
