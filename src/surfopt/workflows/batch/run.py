"""``run_batch``: walk, plan, skip what the manifest vouches for, convert the rest, summarise."""

from __future__ import annotations

import os
import time
from pathlib import Path

from ...exceptions import InputError, ParameterError
from ...export.files import check_not_inputs
from ...plots.batch import overview_png
from ..convert import ConvertOptions
from .executors import connect, default_workers, run_dask, run_local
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
)
from .summary import BatchResult, _row, summary_csv


def run_batch(
    in_dir,
    out_dir,
    options: ConvertOptions,
    *,
    fmt: str = "ply",
    pattern: str | None = None,
    pictures: bool = False,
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
    fmt : {"ply", "obj"}
    pattern : str, optional
        See :func:`find_inputs`.
    pictures : bool
        Also write each input's PNG (mesh over heights, error map).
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
    names = output_names(rels, fmt, pictures)
    jobs = [Job(rel, p, names[rel]) for rel, p in zip(rels, paths, strict=True)]
    reserved = [out_root / n for n in (MANIFEST_NAME, SUMMARY_NAME, OVERVIEW_NAME)]
    check_not_inputs([out_root / o for job in jobs for o in job.output_list()] + reserved, paths)

    record = options_record(options, fmt, pictures)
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
        warned: list = []

        def finished(task, outcome):
            job = by_input[task["input"]]
            entry = {
                "status": "done" if outcome["ok"] else "failed",
                "input_sha256": job.input_sha256,
                "options_sha256": digest,
                "outputs": job.output_list() if outcome["ok"] else [],
                "finished_at": _now(),
                "worker": f"{outcome.get('host')}:{outcome.get('pid')}",
            }
            if outcome["ok"]:
                entry["result"] = outcome["result"]
                entry["output_files"] = _recorded(job, outcome, out_root)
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
                stale = remove_outputs(job, out_root, previous.get(job.rel, ()))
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
                "mesh": str(out_root / job.outputs["mesh"]),
                "report": str(out_root / job.outputs["report"]),
                "picture": (
                    str(out_root / job.outputs["picture"]) if job.outputs["picture"] else None
                ),
                "options": options,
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


def _check_options(options: ConvertOptions) -> None:
    """Fail before any work on options that would fail every input the same way."""
    from ...optimize import DEFAULT_METHOD, registry

    options.budget(10**9)
    if options.n is not None and options.n < 3:
        raise ParameterError(f"-n must be at least 3, got {options.n}")
    registry.get(options.method or DEFAULT_METHOD)


def _recorded(job: Job, outcome: dict, out_root: Path) -> dict:
    """``{rel: {"size", "sha256"}}`` of a finished job's outputs: as the worker reported them
    (the bytes it committed), else as read here."""
    told = outcome.get("outputs") or {}
    out = {}
    for rel in job.output_list():
        rec = told.get(str(out_root / rel))
        if rec is None:
            try:
                rec = output_record(out_root / rel)
            except OSError:
                continue  # not visible here: the entry will not vouch for it
        out[rel] = rec
    return out


def remove_outputs(job: Job, out_root: Path, earlier=()) -> list[str]:
    """Delete the outputs an earlier run wrote for ``job`` (whose input now fails): those at its
    output names now, and those its old manifest entry listed (a picture of a run with
    ``--pictures``), so OUT_DIR never holds a mesh of an input that no longer converts.

    Returns
    -------
    list of str
        The relative paths removed.
    """
    root = out_root.resolve()
    gone = []
    for rel in dict.fromkeys([*job.output_list(), *earlier]):
        p = (out_root / rel).resolve()
        if root not in p.parents or p.name in RESERVED:
            continue  # a hand-edited manifest must not delete anything outside OUT_DIR
        try:
            p.unlink()
            gone.append(rel)
        except OSError:
            pass
    return gone
