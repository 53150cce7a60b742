"""Planning a batch: which files are inputs, and the outputs each one gets."""

from __future__ import annotations

import fnmatch
import os
import stat
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from ...exceptions import ParameterError

MANIFEST_NAME = "surfopt-manifest.json"
SUMMARY_NAME = "summary.csv"
OVERVIEW_NAME = "overview.png"
LOCK_NAME = ".surfopt-batch.lock"
MANIFEST_FORMAT = "surfopt-batch-manifest"
MANIFEST_VERSION = 1
#: Columns of ``summary.csv``, in order.
SUMMARY_COLUMNS = (
    "input",
    "kind",
    "grid",
    "n",
    "sse",
    "rmse",
    "max_error",
    "seconds",
    "status",
    "message",
    "output",
)
#: Mesh formats ``--format`` accepts.
FORMATS = ("ply", "obj")
#: Manifest and summary files at the top of OUT_DIR; an input's outputs never take these names.
RESERVED = (MANIFEST_NAME, SUMMARY_NAME, OVERVIEW_NAME, LOCK_NAME)


def default_extensions() -> tuple[str, ...]:
    """Extensions (lower case, with the dot) that some registered importer reads."""
    from ... import io as surf_io

    surf_io._load_builtin()
    return tuple(sorted({e for exts in surf_io.EXTENSIONS.values() for e in exts}))


def find_inputs(in_dir, pattern: str | None = None, exclude=(), notes=None) -> list[Path]:
    """Files under ``in_dir`` (recursively) to convert, sorted by their relative path.

    Parameters
    ----------
    in_dir : str or Path
    pattern : str, optional
        A glob matched against the path relative to ``in_dir`` (``*.npy``, ``scans/*.png``; a
        pattern without ``/`` matches the file name at any depth). Default: every file whose
        extension an importer reads.
    exclude : iterable of Path
        Folders to leave out (the output folder, when it lies inside ``in_dir``).
    notes : list, optional
        Receives one line per candidate left out for safety: anything but a regular file (a
        FIFO, a link to a device, a socket, a broken link; never opened) and every surfopt
        output folder (a folder holding a surfopt manifest).

    Returns
    -------
    list of Path
        Absolute paths. Hidden files and folders (name starting with ``.``) are skipped.
    """
    root = Path(in_dir).resolve()
    excluded = {Path(e).resolve() for e in exclude}
    extensions = None if pattern else set(default_extensions())
    notes = [] if notes is None else notes
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
        if MANIFEST_NAME in filenames and here != root:
            # another batch's OUT_DIR: its meshes and pictures are not new inputs
            notes.append(f"{here}: skipped, a surfopt output folder (holds {MANIFEST_NAME})")
            dirnames[:] = []
            continue
        dirnames[:] = sorted(
            d for d in dirnames if not d.startswith(".") and (here / d).resolve() not in excluded
        )
        for name in filenames:
            if name.startswith("."):
                continue
            path = here / name
            rel = path.relative_to(root).as_posix()
            if extensions is not None:
                if path.suffix.lower() not in extensions:
                    continue
            elif not (PurePosixPath(rel).match(pattern) or fnmatch.fnmatchcase(rel, pattern)):
                continue
            try:
                regular = stat.S_ISREG(os.stat(path).st_mode)  # follows links, opens nothing
            except OSError:
                regular = False
            if not regular:
                notes.append(
                    f"{path}: skipped, not a regular file (pipe, device, socket or broken link)"
                )
                continue
            found.append(path)
    return sorted(found, key=lambda p: p.relative_to(root).as_posix())


def output_names(rels, fmt: str = "ply", pictures: bool = False) -> dict[str, dict]:
    """Output paths (relative to OUT_DIR) for each input path (relative to IN_DIR).

    ``a/scan.png`` -> ``a/scan.ply``, ``a/scan.json`` (and ``a/scan.png`` with ``pictures``).
    Inputs that would share a name (``scan.npy`` beside ``scan.png``) or take a reserved name at
    the top (``summary.npy`` -> ``summary.csv`` is fine, ``overview.npy`` + pictures is not) keep
    their extension instead: ``scan.npy.ply``.

    Returns
    -------
    dict
        rel -> {"mesh": str, "report": str, "picture": str or None}.
    """
    if fmt not in FORMATS:
        raise ParameterError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    rels = list(rels)

    def names(base: str) -> dict:
        return {
            "mesh": f"{base}.{fmt}",
            "report": f"{base}.json",
            "picture": f"{base}.png" if pictures else None,
        }

    def stem(rel: str) -> str:
        p = PurePosixPath(rel)
        return str(p.with_suffix("")) if p.suffix else rel

    by_stem: dict[str, list[str]] = {}
    for rel in rels:
        by_stem.setdefault(stem(rel).casefold(), []).append(rel)
    reserved = {r.casefold() for r in RESERVED}
    out = {}
    for rel in rels:
        chosen = names(stem(rel))
        clash = len(by_stem[stem(rel).casefold()]) > 1 or any(
            v is not None and v.casefold() in reserved for v in chosen.values()
        )
        out[rel] = names(rel) if clash else chosen
    seen: dict[str, str] = {}
    for rel, outs in out.items():
        for v in outs.values():
            if v is None:
                continue
            if v.casefold() in seen or v.casefold() in reserved:
                other = seen.get(v.casefold(), "surfopt's own files")
                raise ParameterError(
                    f"inputs {other} and {rel} would both write {v}; rename one or use --pattern"
                )
            seen[v.casefold()] = rel
    return out


@dataclass
class Job:
    """One input of a batch.

    Attributes
    ----------
    rel : str
        Path relative to IN_DIR, ``/``-separated; the manifest key and the summary's ``input``.
    input : Path
        Absolute path.
    outputs : dict
        ``{"mesh", "report", "picture"}`` paths relative to OUT_DIR (picture may be None).
    input_sha256 : str or None
        None when the file could not be read for hashing (the conversion then reports why).
    """

    rel: str
    input: Path
    outputs: dict
    input_sha256: str | None = None

    def output_list(self) -> list[str]:
        return [v for v in self.outputs.values() if v is not None]
