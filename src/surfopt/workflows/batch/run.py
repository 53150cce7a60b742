"""``run_batch``: walk, plan, skip what the manifest vouches for, convert the rest, summarise."""

from __future__ import annotations

import os
import time
from pathlib import Path

from ...exceptions import InputError, ParameterError
from ...export.files import check_not_inputs
from ...plots.batch import overview_png
from ...processes import available_cores as default_workers
from ...processes import connect
from ..convert import ConvertOptions
from .executors import run_dask, run_local
from .manifest import (
    Manifest,
    _Lock,
    _now,
    clean_stale_parts,
    file_sha256,
    options_record,
    options_sha256,
    output_record,
)
from .plan import (
    MANIFEST_NAME,
    OVERVIEW_NAME,
    RESERVED,
    SUMMARY_NAME,
    Job,
    default_extensions,
    find_inputs,
    output_names,
    parse_formats,
)
from .summary import BatchResult, _row, summary_csv


def run_batch(
    in_dir,
    out_dir,
    options: ConvertOptions,
    *,
    fmt="ply",
    pattern: str | None = None,
    pictures: bool = False,
    color_pattern: str | None = None,
    error_maps: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
    force: bool = False,
    retry_failed: bool = False,
    progress=None,
    warn=None,
) -> BatchResult:
    """Convert every input under ``in_dir`` into ``out_dir``; resume what an earlier run began.

    Parameters
    ----------
    in_dir, out_dir : str or Path
        ``out_dir`` is created; if it lies inside ``in_dir`` it is not walked.
    options : ConvertOptions
        Applied to every input.
    fmt : str or list of str
        Mesh format(s) of every input (:data:`FORMATS`: ply obj stl glb gltf terrain; "ply,glb"
        or a list writes each).
    pattern : str, optional
        See :func:`find_inputs`.
    pictures : bool
        Also write each input's PNG (mesh over heights, error map).
    color_pattern : str, optional
        Each input's colour image (``--color`` of convert), a template relative to the input's
        folder: ``{stem}`` is the input's name without its extension, ``{name}`` its name
        (``"{stem}_rgb.png"``, ``"../color/{name}"``). The files it names are not inputs.
    error_maps : bool
        Also write each input's signed error raster, ``NAME.error.tif`` (georeferenced like a
        GeoTIFF input).
    workers : int, optional
        Local processes (default: the cores available). Not with ``scheduler``.
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler; its workers do the work.
    client : distributed.Client, optional
        An existing client instead of ``scheduler``.
    force : bool
        Convert everything, ignoring the manifest.
    retry_failed : bool
        Retry inputs that failed before with the same bytes and options (by default an input
        error is not retried, while crashes and filesystem errors are).
    progress : object, optional
        ``progress.start(todo, rows_so_far)``, ``progress.update(row)`` per finished input,
        ``progress.close()``.
    warn : callable, optional
        ``warn(message)`` for notes that are not failures.

    Returns
    -------
    BatchResult
    """
    t0 = time.perf_counter()
    if workers is not None and (scheduler is not None or client is not None):
        raise ParameterError("--workers: give --workers or --scheduler, not both")
    if workers is not None and workers < 1:
        raise ParameterError(f"--workers must be at least 1, got {workers}")
    _check_options(options)
    formats = parse_formats(fmt)
    if "terrain" in formats and options.export.solid is not None:
        raise ParameterError("--solid does not apply to .terrain (a terrain tile is a surface)")
    in_root = Path(in_dir)
    if not in_root.exists():
        raise InputError(in_root, "no such folder")
    if not in_root.is_dir():
        raise InputError(in_root, "is not a folder")
    in_root = in_root.resolve()
    out_root = Path(out_dir)
    if out_root.exists() and not out_root.is_dir():
        raise InputError(out_root, "is a file; give a folder")
    out_root = out_root.resolve()
    if out_root == in_root:
        raise ParameterError(f"-o: the output folder must differ from the input folder {in_root}")

    if (in_root / MANIFEST_NAME).exists():
        raise InputError(
            in_root, f"is a surfopt output folder (holds {MANIFEST_NAME}); give the inputs' folder"
        )
    notes: list = []
    paths = find_inputs(in_root, pattern, exclude=[out_root], notes=notes)
    colors = {}
    if color_pattern is not None:
        colors = {p: color_path(p, color_pattern) for p in paths}
        taken = {c.resolve(): p for p, c in colors.items()}
        kept = []
        for p in paths:
            owner = taken.get(p.resolve())
            if owner is not None and owner != p:
                notes.append(f"{p}: skipped, the colour image of {owner} (--color-pattern)")
            else:
                kept.append(p)
        paths = kept
    if warn is not None:
        for note in notes:
            warn(note)
    if not paths:
        exts = " ".join(default_extensions())
        what = f"matches {pattern!r}" if pattern else f"has a known extension ({exts})"
        raise InputError(in_root, f"no file in it {what}")
    try:
        out_root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(out_root, f"cannot be created ({exc.strerror or exc})") from None
    if not os.access(out_root, os.W_OK):
        raise InputError(out_root, "is not writable")
    rels = [p.relative_to(in_root).as_posix() for p in paths]
    names = output_names(rels, formats, pictures, error_maps)
    jobs = [
        Job(rel, p, names[rel], color=colors.get(p)) for rel, p in zip(rels, paths, strict=True)
    ]
    reserved = [out_root / n for n in (MANIFEST_NAME, SUMMARY_NAME, OVERVIEW_NAME)]
    sources = _importer_files(options)
    read = [*paths, *(c for c in colors.values() if c.is_file()), *sources.values()]
    check_not_inputs(
        [out_root / o for job in jobs for o in job.possible_outputs()] + reserved, read
    )

    record = options_record(
        options,
        ",".join(formats),
        pictures,
        color_pattern=color_pattern,
        error_maps=error_maps,
    )
    digest = options_sha256(record)
    result = BatchResult(manifest_path=out_root / MANIFEST_NAME)
    with _Lock(out_root):
        result.removed_parts = clean_stale_parts(out_root)
        manifest = Manifest(out_root, in_root, warn=warn)
        rows: dict[str, dict] = {}
        todo: list[Job] = []
        for job in jobs:
            try:
                job.input_sha256 = file_sha256(job.input)
                job.sources_sha256 = _sources_sha256(job, sources)
            except OSError:
                job.input_sha256 = None  # the conversion will say what is wrong with it
            entry = None if force else manifest.current(job, digest, out_root)
            if entry is not None and entry.get("status") == "failed":
                if retry_failed or not entry.get("deterministic"):
                    entry = None
            if entry is None:
                todo.append(job)
            elif entry["status"] == "done":
                rows[job.rel] = _row(job, "unchanged", entry.get("result", {}), "")
            else:
                rows[job.rel] = _row(job, "failed", {}, entry.get("message", ""))

        # Under-claim: no entry may vouch for outputs about to be rewritten.
        previous = {job.rel: manifest.recorded_outputs(job.rel) for job in todo}
        manifest.invalidate([job.rel for job in todo])
        if progress is not None:
            progress.start(len(todo), [rows[r] for r in sorted(rows)])
        by_input = {str(job.input): job for job in todo}
        taken = {o.casefold() for job in jobs for o in job.possible_outputs()}
        warned: list = []

        def finished(task, outcome):
            job = by_input[task["input"]]
            entry = {
                "status": "done" if outcome["ok"] else "failed",
                "input_sha256": job.input_sha256,
                "sources_sha256": job.sources_sha256,
                "options_sha256": digest,
                "outputs": [],
                "finished_at": _now(),
                "worker": f"{outcome.get('host')}:{outcome.get('pid')}",
            }
            if outcome["ok"]:
                entry["result"] = outcome["result"]
                entry["output_files"] = _recorded(job, outcome, out_root)
                entry["outputs"] = list(entry["output_files"])
                stale = remove_outputs(
                    job, out_root, previous.get(job.rel, ()), keep=entry["outputs"], others=taken
                )
                if stale and warn is not None:
                    warn(f"{job.rel}: removed {', '.join(stale)}, left by an earlier run")
                row = _row(job, "done", outcome["result"], "")
                unseen = [o for o in job.output_list() if not (out_root / o).is_file()]
                if unseen and warn is not None and not warned:
                    warned.append(job.rel)
                    warn(
                        f"{out_root / unseen[0]}, written by worker {outcome.get('host')}, is not "
                        "visible here: is OUT_DIR on a filesystem all machines share?"
                    )
            else:
                message = outcome["message"]
                stale = remove_outputs(job, out_root, previous.get(job.rel, ()), others=taken)
                if stale:
                    message += f" (its earlier outputs were removed: {', '.join(stale)})"
                entry["message"] = message
                entry["deterministic"] = bool(outcome.get("deterministic"))
                row = _row(job, "failed", {}, message)
                row["traceback"] = outcome.get("traceback")
            if job.input_sha256 is not None:
                manifest.record(job.rel, entry, record, digest)
            rows[job.rel] = row
            if progress is not None:
                progress.update(row)

        tasks = [
            {
                "input": str(job.input),
                "mesh": [str(out_root / m) for m in job.outputs["mesh"]],
                "report": str(out_root / job.outputs["report"]),
                "picture": (
                    str(out_root / job.outputs["picture"]) if job.outputs["picture"] else None
                ),
                "options": job_options(options, job, out_root),
            }
            for job in todo
        ]
        try:
            if not tasks:
                pass
            elif client is not None or scheduler is not None:
                own = client is None
                cl = connect(scheduler) if own else client
                try:
                    run_dask(tasks, cl, finished, in_dir=in_root, out_dir=out_root, warn=warn)
                finally:
                    if own:
                        cl.close()
            else:
                run_local(tasks, workers or default_workers(), finished)
        finally:
            if progress is not None:
                progress.close()

        result.rows = [rows[r] for r in sorted(rows)]
        from ...export.files import write_atomic

        result.summary_path = write_atomic(out_root / SUMMARY_NAME, summary_csv(result.rows))
        result.overview_path = write_atomic(
            out_root / OVERVIEW_NAME, overview_png(result.rows, title=str(in_root))
        )
    result.seconds = time.perf_counter() - t0
    return result


def color_path(input_path: Path, pattern: str) -> Path:
    """The colour image ``--color-pattern`` names for ``input_path`` (see :func:`run_batch`)."""
    try:
        name = pattern.format(stem=input_path.stem, name=input_path.name)
    except (KeyError, IndexError, ValueError) as exc:
        raise ParameterError(
            f"--color-pattern {pattern!r}: use {{stem}} and {{name}} only ({exc})"
        ) from None
    return input_path.parent / name


def job_options(options: ConvertOptions, job: Job, out_root: Path) -> ConvertOptions:
    """``options`` with this input's colour image and error map."""
    import dataclasses

    emap = job.outputs.get("error_map")
    export = dataclasses.replace(
        options.export,
        color=None if job.color is None else str(job.color),
        error_map=None if emap is None else str(out_root / emap),
    )
    return dataclasses.replace(options, export=export)


def _importer_files(options: ConvertOptions) -> dict:
    """``{option: Path}`` of the importer options naming a file (``intrinsics``)."""
    return {
        k: Path(os.fspath(v))
        for k, v in sorted(options.importer.items())
        if isinstance(v, (str, os.PathLike)) and os.path.isfile(v)
    }


def _sources_sha256(job: Job, sources: dict) -> dict:
    """SHA-256 of the files besides the input that this conversion reads (missing: none)."""
    out = {k: file_sha256(p) for k, p in sources.items()}
    if job.color is not None and job.color.is_file():
        out["color"] = file_sha256(job.color)
    return out


def _check_options(options: ConvertOptions) -> None:
    """Fail before any work on options that would fail every input the same way."""
    from ...optimize import DEFAULT_METHOD, registry

    if options.export.color is not None:
        raise ParameterError(
            "batch: --color names one image for every input; give --color-pattern "
            "(e.g. '{stem}_rgb.png') for each input's own"
        )
    if options.export.error_map is not None:
        raise ParameterError(
            "batch: --error-map names one file for every input; give --error-maps "
            "(NAME.error.tif beside each mesh)"
        )
    options.vertex_count(10**9)
    if options.n is not None and options.n < 3:
        raise ParameterError(f"-n must be at least 3, got {options.n}")
    registry.get(options.method or DEFAULT_METHOD)


def _recorded(job: Job, outcome: dict, out_root: Path) -> dict:
    """``{rel: {"size", "sha256"}}`` of every file a finished job wrote (companions included):
    as the worker reported them (the bytes it committed), else, for the outputs every
    conversion writes, as read here."""
    told = outcome.get("outputs") or {}
    possible = {o.casefold(): o for o in job.possible_outputs()}
    out = {}
    for path, rec in told.items():
        try:
            rel = Path(path).relative_to(out_root).as_posix()
        except ValueError:
            continue
        if isinstance(rec, dict):  # one not among the names planned makes the entry not vouch
            out[possible.get(rel.casefold(), rel)] = rec
    for rel in job.output_list():
        if rel not in out:
            try:
                out[rel] = output_record(out_root / rel)
            except OSError:
                continue  # not visible here: the entry will not vouch for it
    return out


def remove_outputs(job: Job, out_root: Path, earlier=(), keep=(), others=()) -> list[str]:
    """Delete the files an earlier run wrote for ``job`` that this run did not: every name the
    input's outputs may take (meshes, ``.prj``, ``.mtl`` + texture, error map, report,
    picture) and those its old manifest entry listed (a picture of a run with ``--pictures``),
    except ``keep`` (what this run just wrote) and ``others`` (names other inputs may write
    now; an old entry may list one). For an input that now fails ``keep`` is empty,
    so OUT_DIR never holds a mesh of an input that no longer converts; after a success it
    drops the companions of other options (an ``.mtl`` of an earlier ``--format obj``).

    Returns
    -------
    list of str
        The relative paths removed.
    """
    root = out_root.resolve()
    kept = {k.casefold() for k in keep}
    own = {o.casefold() for o in job.possible_outputs()}
    gone = []
    for rel in dict.fromkeys([*job.possible_outputs(), *earlier]):
        if rel.casefold() in kept or (rel.casefold() not in own and rel.casefold() in others):
            continue
        p = (out_root / rel).resolve()
        if root not in p.parents or p.name in RESERVED:
            continue  # a hand-edited manifest must not delete anything outside OUT_DIR
        try:
            p.unlink()
            gone.append(rel)
        except OSError:
            pass
    return gone
