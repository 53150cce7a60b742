"""Planning a batch: which files are inputs, and the outputs each one gets."""

from __future__ import annotations

import fnmatch
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from ...exceptions import ParameterError

MANIFEST_NAME = "surfopt-manifest.json"
SUMMARY_NAME = "summary.csv"
OVERVIEW_NAME = "overview.png"
LOCK_NAME = ".surfopt-batch.lock"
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
#: Mesh formats ``--format`` accepts: every extension ``convert -o`` writes.
FORMATS = ("ply", "obj", "stl", "glb", "gltf", "terrain")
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


def parse_formats(fmt) -> list[str]:
    """``"ply"``, ``"ply,glb"`` or ``["ply", "obj"]`` -> ``["ply", "glb"]`` (lower case,
    duplicates dropped, order kept), checked against :data:`FORMATS`."""
    items = [fmt] if isinstance(fmt, str) else list(fmt)
    out: list[str] = []
    for item in items:
        for f in str(item).split(","):
            f = f.strip().lower().lstrip(".")
            if f not in FORMATS:
                raise ParameterError(f"--format must be among {', '.join(FORMATS)}, got {f!r}")
            if f not in out:
                out.append(f)
    if not out:
        raise ParameterError(f"--format: give one or more of {', '.join(FORMATS)}")
    return out


def output_names(rels, fmt="ply", pictures: bool = False, error_maps: bool = False) -> dict:
    """Output paths (relative to OUT_DIR) for each input path (relative to IN_DIR).

    ``a/scan.png`` -> ``a/scan.ply``, ``a/scan.json`` (and ``a/scan.png`` with ``pictures``,
    ``a/scan.error.tif`` with ``error_maps``). Inputs that would share a name (``scan.npy``
    beside ``scan.png``) or take a reserved name at the top (``summary.npy`` -> ``summary.csv``
    is fine, ``overview.npy`` + pictures is not) keep their extension instead: ``scan.npy.ply``.

    ``companions`` are the files the export may add, depending on the input: ``scan.prj``
    (a georeferenced input) and, for OBJ, ``scan.mtl`` and the texture ``scan.png`` (with
    ``--color-pattern``, or a scan's own colours). With OBJ the picture is therefore
    ``scan.picture.png``.

    Parameters
    ----------
    rels : iterable of str
    fmt : str or list of str
        See :func:`parse_formats`.
    pictures, error_maps : bool

    Returns
    -------
    dict
        rel -> {"mesh": [str, ...], "report": str, "picture": str or None,
        "error_map": str or None, "companions": [str, ...]}.
    """
    formats = parse_formats(fmt)
    rels = list(rels)

    def names(base: str) -> dict:
        companions = []
        if any(f != "terrain" for f in formats):
            companions.append(f"{base}.prj")
        if "obj" in formats:
            companions += [f"{base}.mtl", f"{base}.png"]
        return {
            "mesh": [f"{base}.{f}" for f in formats],
            "report": f"{base}.json",
            "picture": (f"{base}.picture.png" if "obj" in formats else f"{base}.png")
            if pictures
            else None,
            "error_map": f"{base}.error.tif" if error_maps else None,
            "companions": companions,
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
            v.casefold() in reserved for v in all_names(chosen)
        )
        out[rel] = names(rel) if clash else chosen
    seen: dict[str, str] = {}
    for rel, outs in out.items():
        for v in all_names(outs):
            if v.casefold() in seen or v.casefold() in reserved:
                other = seen.get(v.casefold(), "surfopt's own files")
                raise ParameterError(
                    f"inputs {other} and {rel} would both write {v}; rename one or use --pattern"
                )
            seen[v.casefold()] = rel
    return out


def required_names(outputs: dict) -> list[str]:
    """The outputs every successful conversion writes (meshes, report, picture, error map)."""
    extra = [outputs.get(k) for k in ("report", "picture", "error_map")]
    return [*outputs["mesh"], *(v for v in extra if v is not None)]


def all_names(outputs: dict) -> list[str]:
    """Every name a conversion of this input may write: :func:`required_names` and the
    companions."""
    return [*required_names(outputs), *outputs.get("companions", ())]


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
        From :func:`output_names`: paths relative to OUT_DIR.
    input_sha256 : str or None
        None when the file could not be read for hashing (the conversion then reports why).
    color : Path or None
        The input's colour image (``--color-pattern``).
    sources_sha256 : dict
        ``{what: sha256}`` of the other files the conversion reads (``color``, an importer's
        file option such as ``intrinsics``); a change in any of them redoes the input.
    """

    rel: str
    input: Path
    outputs: dict
    input_sha256: str | None = None
    color: Path | None = None
    sources_sha256: dict = field(default_factory=dict)

    def output_list(self) -> list[str]:
        """The outputs a successful conversion always writes."""
        return required_names(self.outputs)

    def possible_outputs(self) -> list[str]:
        """Every output a conversion may write (companions included)."""
        return all_names(self.outputs)
