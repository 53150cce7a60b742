"""The comparison's files: ``compare.md``, ``compare.csv``, the pictures, committed together."""

from __future__ import annotations

from pathlib import Path

from ...exceptions import InputError
from ...grid import GridSurface
from ...plots.compare import errors_png, meshes_png, sweep_png
from .runs import COLUMNS
from .tables import csv_text, markdown_report, table_rows


def prepare_output_dir(path) -> Path:
    """Check (before any work) that ``path`` is or can become a writable folder."""
    import os

    p = Path(os.fspath(path))
    if p.exists() and not p.is_dir():
        raise InputError(p, "exists and is not a folder")
    parent = p if p.exists() else (p.parent if str(p.parent) else Path("."))
    if not parent.is_dir():
        raise InputError(p, f"cannot be created: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(p, f"cannot be written: folder {parent} is not writable")
    return p


def write_outputs(
    out_dir,
    surface: GridSurface,
    runs,
    *,
    sweep_rows=None,
    input_name: str = "",
    command: str | None = None,
    settings: dict | None = None,
    pictures: bool = True,
    inputs=(),
) -> list[Path]:
    """Write ``compare.md``, ``compare.csv`` and the pictures into ``out_dir``, all or none.

    ``inputs``: the files the comparison read; none of the outputs may be one of them.

    Returns
    -------
    list of Path
        The files written.
    """
    from ...export import check_not_inputs, write_outputs

    out = prepare_output_dir(out_dir)
    check_not_inputs(output_files(out, pictures=pictures, sweep=bool(sweep_rows)), inputs)
    files = _render(surface, runs, sweep_rows, input_name, command, settings, pictures)
    created = not out.exists()
    out.mkdir(exist_ok=True)
    try:
        return write_outputs({out / name: data for name, data in files.items()}, inputs=inputs)
    except BaseException:
        if created:  # nothing written on failure: not even the folder made for the files
            try:
                out.rmdir()
            except OSError:
                pass  # not empty (another writer put a file there) or gone: leave it
        raise


def _render(surface, runs, sweep_rows, input_name, command, settings, pictures) -> dict:
    """The comparison's files as ``{name: bytes}`` (see :func:`write_outputs`)."""
    files: dict[str, bytes] = {}
    label = input_name or "surface"
    if pictures:
        files["meshes.png"] = meshes_png(surface, runs, title=f"{label}: meshes")
        files["errors.png"] = errors_png(surface, runs, title=f"{label}: error maps")
        if sweep_rows:
            files["sweep.png"] = sweep_png(sweep_rows, title=f"{label}: error against n")
    if sweep_rows:
        files["sweep.csv"] = csv_text(sweep_rows, ("fraction", *COLUMNS)).encode()
    files["compare.csv"] = csv_text(table_rows(runs)).encode()
    pics = [name for name in files if name.endswith(".png")]
    files["compare.md"] = markdown_report(
        surface, runs, input_name=input_name, command=command, settings=settings, pictures=pics
    ).encode()
    return files


def output_files(out_dir, *, pictures: bool = True, sweep: bool = False) -> list[Path]:
    """The files :func:`write_outputs` writes into ``out_dir``."""
    names = ["compare.csv", "compare.md"]
    if pictures:
        names += ["meshes.png", "errors.png"] + (["sweep.png"] if sweep else [])
    if sweep:
        names.append("sweep.csv")
    return [Path(out_dir) / n for n in names]
