"""The one place that writes files.

Two guarantees, for every command:

- **No output is an input.** :func:`check_not_inputs` compares each output with each input by
  resolved path, by inode/device (hard links, bind mounts) and by case-folded name in the same
  folder (case-insensitive file systems), before any work.
- **All of a conversion's outputs or none.** :func:`write_outputs` takes every file of one
  result as ``{path: bytes}``, checks every name first, writes each to a temporary name beside
  its target, syncs, and only then renames them all; when anything fails the temporaries are
  removed and the files already renamed are put back as they were.

A reader never sees a partial file: a killed run leaves at most ``.NAME.*.part`` temporaries
(and ``.NAME.*.old.part`` backups), which the next :func:`write_outputs` to ``NAME`` removes
(:func:`clean_leftovers`). Every temporary is held under an exclusive ``flock`` while its
writer lives, so a leftover is told from a live writer's file without reading the clock.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from ..exceptions import InputError, ParameterError


class WriteError(InputError):
    """An output could not be written (disk full, folder gone, name too long); nothing was."""


#: Suffix of the temporary files (batch removes the ones a killed run left).
PART_SUFFIX = ".part"


def name_max(folder: Path) -> int:
    """Longest file name (bytes) ``folder``'s file system allows (255 when it does not say)."""
    try:
        return int(os.pathconf(folder, "PC_NAME_MAX"))
    except (AttributeError, OSError, ValueError):
        return 255


def check_writable(path, extensions=None) -> Path:
    """Fail early, before any work, if ``path`` cannot be written.

    Checks the extension, that ``path`` is not a folder, that its folder exists and is
    writable, and that the name (and the temporary name it is first written under) fits the
    file system's limit.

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
    parent = p.parent if str(p.parent) else Path(".")
    limit = name_max(parent if parent.is_dir() else Path("."))
    # the temporary names add a dot, 8 random characters and ".part" (".old.part": a backup)
    if len(os.fsencode(_part_prefix(p.name))) + 8 + len(".old" + PART_SUFFIX) > limit:
        raise InputError(
            p,
            "cannot be written: file name longer than this file system allows "
            f"({limit} bytes, less room for the temporary name)",
        )
    if p.is_dir():
        raise InputError(p, "is a folder; give a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(p, f"cannot be written: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(p, f"cannot be written: folder {parent} is not writable")
    return p


def _part_prefix(name: str) -> str:
    return f".{name}."


def _keys(path: Path) -> list:
    """What identifies the file at ``path``: its resolved path, its folder and case-folded
    name, and (when it exists) its device and inode."""
    r = path.resolve()
    keys = [("path", str(r)), ("name", str(r.parent), r.name.casefold())]
    try:
        parent = r.parent.stat()
        keys.append(("dirname", parent.st_dev, parent.st_ino, r.name.casefold()))
        st = r.stat()
        keys.append(("inode", st.st_dev, st.st_ino))
    except OSError:
        pass
    return keys


def check_not_inputs(outputs, inputs) -> None:
    """Raise when any output is one of the inputs (or two outputs are one file).

    Compares resolved paths, inode and device (hard links, bind mounts) and case-folded names
    in the same folder (case-insensitive file systems), in time linear in the number of paths.

    Parameters
    ----------
    outputs : iterable of path-like
    inputs : iterable of path-like
        Every file the command reads (the input, an intrinsics file, ...).

    Raises
    ------
    ParameterError
        One line naming both.
    """
    seen: dict = {}
    for i in inputs:
        if i is not None:
            for k in _keys(Path(os.fspath(i))):
                seen.setdefault(k, ("input", Path(os.fspath(i))))
    for o in outputs:
        if o is None:
            continue
        o = Path(os.fspath(o))
        keys = _keys(o)
        for k in keys:
            if k in seen:
                role, other = seen[k]
                if role == "input":
                    raise ParameterError(
                        f"{o}: this output would overwrite the input {other}; choose another name"
                    )
                raise ParameterError(f"{o}: given twice as an output (also as {other})")
        for k in keys:
            seen.setdefault(k, ("output", o))


def _lock(fd: int) -> None:
    """Hold an exclusive ``flock`` on ``fd`` (released when it is closed or the process dies);
    a no-op where there is no ``flock``."""
    try:
        import fcntl

        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except (ImportError, OSError):
        pass


def _write_part(p: Path, data: bytes, held: list) -> str:
    """Write ``data`` to a new temporary beside ``p``; its fd stays open and locked in ``held``
    (closed by the caller when all is done) so that :func:`clean_leftovers` leaves it alone."""
    fd, tmp = tempfile.mkstemp(prefix=_part_prefix(p.name), suffix=PART_SUFFIX, dir=p.parent)
    try:
        _lock(fd)
        held.append(fd)
        view = memoryview(data)
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
        os.chmod(tmp, 0o644)
    except BaseException:
        _unlink(tmp)
        raise
    return tmp


def clean_leftovers(path) -> list[Path]:
    """Remove the temporaries a killed write to ``path`` left beside it: ``.NAME.*.part``
    (unfinished new bytes) and ``.NAME.*.old.part`` (a hard link to a replaced version, kept
    until all outputs were renamed).

    A leftover is removed only when no living process holds it: every writer keeps an
    exclusive ``flock`` on its temporaries until it is done, so a concurrent write to the same
    name keeps its files. Without ``flock`` (some network file systems) nothing is removed.

    Returns
    -------
    list of Path
        The files removed.
    """
    try:
        import fcntl
    except ImportError:
        return []
    p = Path(os.fspath(path))
    folder = p.parent if str(p.parent) else Path(".")
    prefix = _part_prefix(p.name)
    try:
        names = [n for n in os.listdir(folder) if n.startswith(prefix) and n.endswith(PART_SUFFIX)]
    except OSError:
        return []
    removed = []
    for name in names:
        middle = name[len(prefix) : -len(PART_SUFFIX)]
        if middle.endswith(".old"):
            middle = middle[: -len(".old")]
        if len(middle) != 8 or "." in middle:  # not one of mkstemp's names for this target
            continue
        q = folder / name
        try:
            fd = os.open(q, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except OSError:
            continue
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # held by a live writer, or no flock here: keep it
                continue
            os.unlink(q)
            removed.append(q)
        except OSError:
            pass
        finally:
            os.close(fd)
    return removed


def _unlink(path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems cannot sync a folder
        pass
    finally:
        os.close(fd)


def write_outputs(files: dict, *, inputs=()) -> list[Path]:
    """Write every file of one result, all or none.

    Parameters
    ----------
    files : dict
        ``{path: bytes}``: every output of the result (mesh files, report, picture, sidecars).
    inputs : iterable of path-like
        Files the result was made from; no output may be one of them.

    Returns
    -------
    list of Path
        The files written, in the order given.

    Raises
    ------
    InputError
        Naming the file that could not be written; then no output was changed.
    ParameterError
        When an output is an input or a name is given twice.
    """
    items = [(Path(os.fspath(p)), bytes(d)) for p, d in files.items()]
    for p, _ in items:
        check_writable(p)
    check_not_inputs([p for p, _ in items], inputs)
    for p, _ in items:
        clean_leftovers(p)  # of a run killed while writing these names
    parts: dict[Path, str] = {}
    backups: dict[Path, str | None] = {}
    done: list[Path] = []
    held: list[int] = []  # fds of our temporaries, locked until the end (clean_leftovers)
    current = None
    try:
        for p, data in items:
            current = p
            parts[p] = _write_part(p, data, held)
        for p, _ in items:
            current = p
            backups[p] = _backup(p, held)
            os.replace(parts[p], p)
            del parts[p]
            done.append(p)
    except BaseException as exc:
        for tmp in parts.values():
            _unlink(tmp)
        for p in done:
            old = backups.get(p)
            if old is not None:
                try:
                    os.replace(old, p)
                    backups[p] = None
                except OSError:
                    pass
            else:
                _unlink(p)
        for old in backups.values():
            if old is not None:
                _unlink(old)
        if isinstance(exc, OSError):
            why = exc.strerror or str(exc)
            raise WriteError(current, f"cannot be written ({why}); no output was written") from exc
        raise
    finally:
        for fd in held:
            os.close(fd)
    for old in backups.values():
        if old is not None:
            _unlink(old)
    for folder in {p.parent for p, _ in items}:
        _fsync_dir(folder)
    return [p for p, _ in items]


def _backup(p: Path, held: list) -> str | None:
    """A hard link to the file now at ``p`` (to put back if a later rename fails), or None.
    It is opened and locked in ``held`` like the temporaries."""
    if not p.is_file():
        return None
    fd, tmp = tempfile.mkstemp(
        prefix=_part_prefix(p.name), suffix=".old" + PART_SUFFIX, dir=p.parent
    )
    os.close(fd)
    os.unlink(tmp)
    try:
        os.link(p, tmp)
    except OSError:  # no hard links here: the old file cannot be restored, only replaced
        return None
    try:
        fd = os.open(tmp, os.O_RDONLY)
    except OSError:
        return tmp
    _lock(fd)
    held.append(fd)
    return tmp


def write_atomic(path, data: bytes) -> Path:
    """Write one file through :func:`write_outputs` (temporary name, sync, rename).

    Parameters
    ----------
    path : str or os.PathLike
    data : bytes

    Returns
    -------
    Path
    """
    return write_outputs({Path(os.fspath(path)): data})[0]


def export(mesh, path, *, ascii: bool = False, up: str = "z") -> Path:
    """Write ``mesh`` to ``path``, the format chosen by the extension (``MESH_WRITERS``: .ply
    .obj .stl .glb .gltf .terrain), with its companion files, all or none.

    A textured OBJ ``out.obj`` also gets ``out.mtl`` and the texture ``out.png`` beside it;
    the three are committed together by :func:`write_outputs`.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    path : str or os.PathLike
    ascii : bool
        ASCII PLY / STL instead of binary (OBJ is always text).
    up : {"z", "y"}
        The up axis of PLY, OBJ and STL (:func:`surfopt.export.mesh.encode_mesh`); glTF is
        always +Y up.

    Returns
    -------
    Path
        ``path`` (the companions, when any, sit beside it).
    """
    from .mesh import MESH_WRITERS, encode_mesh

    p = check_writable(path, tuple(MESH_WRITERS))
    data = encode_mesh(mesh, p.suffix.lower(), ascii=ascii, name=p.name, up=up)
    if not isinstance(data, dict):
        return write_atomic(p, data)
    files = {p: data.pop(p.name)}
    files.update({p.parent / name: blob for name, blob in data.items()})
    return write_outputs(files)[0]
