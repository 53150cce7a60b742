"""Folders of inputs: one mesh and one report per file, on local processes or a Dask cluster.

``run_batch(in_dir, out_dir, options)`` walks ``in_dir``, mirrors its layout in ``out_dir`` and
converts every input with :func:`surfopt.workflows.convert.convert`, each in a worker process (a local
``ProcessPoolExecutor`` with the ``spawn`` start method, or the workers of a Dask scheduler that
see the same shared filesystem). A corrupt input fails alone. A manifest in ``out_dir``, rewritten
atomically after every finished input, records what was done with the hashes of the input's bytes
and of the options that shape its output, so a rerun (also after SIGKILL) redoes only what is
missing or changed. At the end ``summary.csv`` and ``overview.png`` describe the whole batch.

>>> from surfopt.workflows.convert import ConvertOptions
>>> res = run_batch("scans", "meshes", ConvertOptions(n=1000))     # doctest: +SKIP
>>> res.failed, res.done, res.unchanged                            # doctest: +SKIP
(0, 12, 0)
"""

from __future__ import annotations

import csv
import dataclasses
import fnmatch
import hashlib
import io
import json
import os
import socket
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from ..exceptions import InputError, ParameterError, SurfoptError
from .convert import ConvertOptions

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


# --------------------------------------------------------------------------------------------
# Planning: which files, which outputs, what is already done
# --------------------------------------------------------------------------------------------


def default_extensions() -> tuple[str, ...]:
    """Extensions (lower case, with the dot) that some registered importer reads."""
    from .. import io as surf_io

    surf_io._load_builtin()
    return tuple(sorted({e for exts in surf_io.EXTENSIONS.values() for e in exts}))


def find_inputs(in_dir, pattern: str | None = None, exclude=()) -> list[Path]:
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

    Returns
    -------
    list of Path
        Absolute paths. Hidden files and folders (name starting with ``.``) are skipped.
    """
    root = Path(in_dir).resolve()
    excluded = {Path(e).resolve() for e in exclude}
    extensions = None if pattern else set(default_extensions())
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        here = Path(dirpath)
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


def file_sha256(path) -> str:
    """SHA-256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def options_record(options: ConvertOptions, fmt: str, pictures: bool) -> dict:
    """The options that shape an input's outputs, as plain JSON data (the default method named)."""
    from ..optimize import DEFAULT_METHOD

    conv = dataclasses.asdict(options)
    conv["method"] = options.method or DEFAULT_METHOD
    return {"convert": conv, "format": fmt, "pictures": bool(pictures)}


def options_sha256(record: dict) -> str:
    """SHA-256 of the canonical JSON of :func:`options_record`."""
    text = json.dumps(record, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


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


class Manifest:
    """What earlier runs finished, kept in ``OUT_DIR/surfopt-manifest.json``.

    The file is rewritten whole through :func:`~surfopt.export.files.write_atomic` after each
    finished input, so a kill at any moment leaves either the old or the new version.
    """

    def __init__(self, out_dir: Path, in_dir: Path, warn=None):
        self.path = Path(out_dir) / MANIFEST_NAME
        self.in_dir = Path(in_dir)
        self.entries: dict[str, dict] = {}
        self.options: dict[str, dict] = {}
        if self.path.exists():
            try:
                data = json.loads(self.path.read_text())
                if data.get("format") != MANIFEST_FORMAT or not isinstance(
                    data.get("entries"), dict
                ):
                    raise ValueError("not a surfopt batch manifest")
                if data.get("version", 0) > MANIFEST_VERSION:
                    raise ValueError(f"written by a newer surfopt (version {data['version']})")
                self.entries = dict(data["entries"])
                self.options = dict(data.get("options", {}))
            except (OSError, ValueError) as exc:
                if warn is not None:
                    warn(f"{self.path}: ignored ({exc}); every input will be converted")

    def current(self, job: Job, digest: str, out_dir: Path) -> dict | None:
        """The entry of ``job`` if it is still valid: same input bytes, same options, outputs
        present (for a finished input). None means: convert it."""
        e = self.entries.get(job.rel)
        if e is None or job.input_sha256 is None:
            return None
        if e.get("input_sha256") != job.input_sha256 or e.get("options_sha256") != digest:
            return None
        if e.get("status") == "done":
            if sorted(e.get("outputs", [])) != sorted(job.output_list()):
                return None
            if not all((out_dir / o).is_file() for o in job.output_list()):
                return None
        return e

    def record(self, rel: str, entry: dict, options: dict, digest: str) -> None:
        """Store ``entry`` for ``rel`` and rewrite the manifest atomically."""
        from .. import __version__
        from ..export.files import write_atomic

        self.entries[rel] = entry
        self.options[digest] = options
        used = {e.get("options_sha256") for e in self.entries.values()}
        data = {
            "format": MANIFEST_FORMAT,
            "version": MANIFEST_VERSION,
            "surfopt_version": __version__,
            "input_dir": str(self.in_dir),
            "updated_at": _now(),
            "options": {k: v for k, v in self.options.items() if k in used},
            "entries": {k: self.entries[k] for k in sorted(self.entries)},
        }
        write_atomic(self.path, (json.dumps(data, indent=1) + "\n").encode())


def clean_stale_parts(out_dir) -> list[Path]:
    """Delete the temporary ``.NAME.*.part`` files a killed run left under ``out_dir``."""
    removed = []
    for dirpath, _dirs, files in os.walk(out_dir):
        for name in files:
            if name.startswith(".") and name.endswith(".part"):
                p = Path(dirpath) / name
                try:
                    p.unlink()
                    removed.append(p)
                except FileNotFoundError:
                    pass
    return removed


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


# --------------------------------------------------------------------------------------------
# The work of one input, run in a worker process (local pool or Dask worker)
# --------------------------------------------------------------------------------------------

# pyplot is not thread-safe; a Dask worker with several threads draws one picture at a time.
_PICTURE_LOCK = threading.Lock()


def convert_task(task: dict) -> dict:
    """Convert one input; never raises for a problem with the input.

    Parameters
    ----------
    task : dict
        ``input``, ``mesh``, ``report``, ``picture`` (absolute paths, picture may be None) and
        ``options`` (:class:`~surfopt.workflows.convert.ConvertOptions`).

    Returns
    -------
    dict
        ``ok``; when ok, ``result`` (kind, grid, n, sse, rmse, max_error, seconds); otherwise
        ``message`` (one line), ``deterministic`` (True when the same input and options will fail
        the same way) and ``traceback`` for unexpected errors. Always ``host``.
    """
    from .convert import convert

    out = {"host": socket.gethostname(), "pid": os.getpid()}
    try:
        for key in ("mesh", "report", "picture"):
            if task.get(key):
                Path(task[key]).parent.mkdir(parents=True, exist_ok=True)
        kwargs = dict(report_path=task["report"], picture_path=task.get("picture"))
        if task.get("picture"):
            with _PICTURE_LOCK:
                report = convert(task["input"], task["mesh"], task["options"], **kwargs)
        else:
            report = convert(task["input"], task["mesh"], task["options"], **kwargs)
    except SurfoptError as exc:
        out.update(ok=False, message=_one_line(str(exc)), deterministic=True)
        return out
    except OSError as exc:  # disk full, permission changed, shared filesystem hiccup
        where = exc.filename or task["input"]
        out.update(ok=False, message=f"{where}: {exc.strerror or exc}", deterministic=False)
        return out
    except Exception as exc:  # a bug: keep going, keep the traceback for --debug
        out.update(
            ok=False,
            message=f"{task['input']}: internal error ({type(exc).__name__}: {_one_line(str(exc))})",
            deterministic=False,
            traceback=traceback.format_exc(),
        )
        return out
    shape = report["grid_shape"]
    out.update(
        ok=True,
        result={
            "kind": report["kind"],
            "grid": f"{shape[0]}x{shape[1]}",
            "n": int(report["n_vertices"]),
            "sse": float(report["sse"]),
            "rmse": float(report["rmse"]),
            "max_error": float(report["max_error"]),
            "seconds": float(report["seconds_total"]),
        },
    )
    return out


def _one_line(text: str) -> str:
    lines = [t.strip() for t in text.strip().splitlines() if t.strip()]
    return lines[0] if lines else "failed"


def _lost(task: dict, why: str) -> dict:
    return {"ok": False, "message": f"{task['input']}: {why}", "deterministic": False}


# --------------------------------------------------------------------------------------------
# Executors
# --------------------------------------------------------------------------------------------


def default_workers() -> int:
    """Cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def run_local(tasks, workers: int, on_result, fn=convert_task) -> None:
    """Run ``fn(task)`` for each task in a pool of ``workers`` spawned processes.

    ``on_result(task, outcome)`` is called in this process as each task ends. At most
    ``workers`` tasks are in flight. When a worker process dies (a decoder crash, the kernel's
    out-of-memory killer) every task in flight is suspect: each is rerun alone in a fresh pool,
    so only the one that kills its worker is reported failed.

    Parameters
    ----------
    tasks : iterable of dict
    workers : int
    on_result : callable
    fn : callable
        A module-level function (it is pickled by name into the workers).
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    pending = deque(tasks)
    if not pending:
        return
    workers = max(1, min(int(workers), len(pending)))
    # numba's threads and OpenBLAS are not fork-safe: start workers fresh.
    ctx = multiprocessing.get_context("spawn")
    suspects: deque = deque()
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    inflight: dict = {}
    try:
        while pending or suspects or inflight:
            if suspects:
                if not inflight:
                    t = suspects.popleft()
                    inflight[pool.submit(fn, t)] = (t, True)
            else:
                while pending and len(inflight) < workers:
                    t = pending.popleft()
                    inflight[pool.submit(fn, t)] = (t, False)
            done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
            broken = False
            for f in done:
                t, alone = inflight.pop(f)
                try:
                    outcome = f.result()
                except BrokenProcessPool:
                    broken = True
                    if alone:
                        on_result(t, _lost(t, "its worker process died (crash or out of memory)"))
                    else:
                        suspects.append(t)
                    continue
                except Exception as exc:  # could not pickle the task or its answer
                    outcome = _lost(t, f"internal error ({type(exc).__name__}: {exc})")
                on_result(t, outcome)
            if broken:
                # The other futures in flight fail the same way at once; rerun them alone.
                for f in wait(list(inflight)).done:
                    t, _ = inflight.pop(f)
                    try:
                        on_result(t, f.result())
                    except Exception:
                        suspects.append(t)
                pool.shutdown(wait=True)
                pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx)
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _worker_check(in_dir: str, out_dir: str) -> dict:
    """Run on each Dask worker: can it see the batch's folders, and which surfopt is it?"""
    from .. import __version__

    return {
        "in_dir": os.path.isdir(in_dir),
        "out_dir": os.path.isdir(out_dir) and os.access(out_dir, os.W_OK),
        "version": __version__,
    }


def connect(address: str, timeout: float = 30.0):
    """A ``distributed.Client`` on the scheduler at ``address`` (never starts a cluster)."""
    from distributed import Client

    if "://" not in address:
        raise ParameterError(f"--scheduler must look like tcp://HOST:PORT, got {address!r}")
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ParameterError(
            f"--scheduler {address}: cannot connect ({_one_line(str(exc))})"
        ) from None


def run_dask(tasks, client, on_result, *, in_dir, out_dir, warn=None, fn=convert_task) -> None:
    """Run ``fn(task)`` for each task on the workers of a Dask ``client``.

    The workers read the inputs and write the outputs themselves, so they must see ``in_dir``
    and ``out_dir`` at the same paths (a shared filesystem); this is checked on the workers
    present now. A task whose worker dies repeatedly comes back as Dask's ``KilledWorker`` and
    is reported failed; the others go on.
    """
    from distributed import as_completed

    from .. import __version__

    tasks = list(tasks)
    if not tasks:
        return
    checks = client.run(_worker_check, str(in_dir), str(out_dir))
    blind = [w for w, c in checks.items() if not (c["in_dir"] and c["out_dir"])]
    if blind:
        raise ParameterError(
            f"--scheduler: worker(s) {', '.join(sorted(blind))} cannot see {in_dir} or cannot "
            f"write {out_dir}; the cluster needs a shared filesystem mounted at the same paths"
        )
    if warn is not None:
        if not checks:
            warn("no Dask workers yet; waiting for workers to join the scheduler")
        other = sorted({c["version"] for c in checks.values()} - {__version__})
        if other:
            warn(f"Dask workers run surfopt {', '.join(other)}, this is {__version__}")
    stamp = f"{time.time_ns():x}"
    futures = {}
    for i, t in enumerate(tasks):
        key = f"surfopt-convert-{stamp}-{i}"
        futures[client.submit(fn, t, key=key, pure=False)] = t
    try:
        for f in as_completed(list(futures), loop=client.loop):
            t = futures.pop(f)
            if f.status == "finished":
                outcome = f.result()
            else:
                exc = f.exception() if f.status == "error" else None
                name = type(exc).__name__ if exc is not None else f.status
                if name == "KilledWorker":
                    why = "its Dask worker died each time it ran (crash or out of memory)"
                else:
                    why = f"Dask task {f.status} ({name}: {_one_line(str(exc or ''))})"
                outcome = _lost(t, why)
            f.release()
            on_result(t, outcome)
    finally:
        for f in futures:
            f.cancel()


# --------------------------------------------------------------------------------------------
# The batch
# --------------------------------------------------------------------------------------------


@dataclass
class BatchResult:
    """What :func:`run_batch` did.

    ``rows`` has one dict per input (keys :data:`SUMMARY_COLUMNS`), sorted by input; ``status``
    is ``done`` (converted now), ``unchanged`` (finished by an earlier run, kept) or ``failed``.
    """

    rows: list = field(default_factory=list)
    summary_path: Path | None = None
    overview_path: Path | None = None
    manifest_path: Path | None = None
    removed_parts: list = field(default_factory=list)
    seconds: float = 0.0

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)

    @property
    def done(self) -> int:
        return self.count("done")

    @property
    def unchanged(self) -> int:
        return self.count("unchanged")

    @property
    def failed(self) -> int:
        return self.count("failed")


class _Lock:
    """An exclusive ``flock`` on OUT_DIR's lock file: one batch writes a folder at a time.

    The kernel drops it when the process dies, SIGKILL included.
    """

    def __init__(self, out_dir: Path):
        self.path = out_dir / LOCK_NAME
        self.fd = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock
            return self
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self.fd)
            self.fd = None
            raise InputError(
                self.path.parent, "another surfopt batch is writing this folder"
            ) from None
        except OSError:  # filesystems without flock (some NFS set-ups): go on unlocked
            pass
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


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

    paths = find_inputs(in_root, pattern, exclude=[out_root])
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
    inputs = {str(p) for p in paths}
    for job in jobs:
        for o in job.output_list():
            if str(out_root / o) in inputs:
                raise ParameterError(f"-o: output {out_root / o} would overwrite an input")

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
                row = _row(job, "done", outcome["result"], "")
                unseen = [o for o in job.output_list() if not (out_root / o).is_file()]
                if unseen and warn is not None and not warned:
                    warned.append(job.rel)
                    warn(
                        f"{out_root / unseen[0]}, written by worker {outcome.get('host')}, is not "
                        "visible here: is OUT_DIR on a filesystem all machines share?"
                    )
            else:
                entry["message"] = outcome["message"]
                entry["deterministic"] = bool(outcome.get("deterministic"))
                row = _row(job, "failed", {}, outcome["message"])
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
        from ..export.files import write_atomic

        result.summary_path = write_atomic(out_root / SUMMARY_NAME, summary_csv(result.rows))
        result.overview_path = write_atomic(
            out_root / OVERVIEW_NAME, overview_png(result.rows, title=str(in_root))
        )
    result.seconds = time.perf_counter() - t0
    return result


def _check_options(options: ConvertOptions) -> None:
    """Fail before any work on options that would fail every input the same way."""
    from ..optimize import DEFAULT_METHOD, registry

    options.budget(10**9)
    if options.n is not None and options.n < 3:
        raise ParameterError(f"-n must be at least 3, got {options.n}")
    registry.get(options.method or DEFAULT_METHOD)


def _row(job: Job, status: str, result: dict, message: str) -> dict:
    row = {c: "" for c in SUMMARY_COLUMNS}
    row.update({k: v for k, v in result.items() if k in row})
    mesh = "" if status == "failed" else job.outputs["mesh"]
    row.update(input=job.rel, status=status, message=message, output=mesh)
    row["path"] = str(job.input)
    return row


# --------------------------------------------------------------------------------------------
# Summary table and overview picture
# --------------------------------------------------------------------------------------------


def summary_csv(rows) -> bytes:
    """``summary.csv``: one line per input, columns :data:`SUMMARY_COLUMNS`."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(SUMMARY_COLUMNS)
    for r in rows:
        w.writerow([_cell(r.get(c, "")) for c in SUMMARY_COLUMNS])
    return buf.getvalue().encode()


def _cell(v) -> str:
    if isinstance(v, float):
        return f"{v:.10g}"
    return "" if v is None else str(v)


def read_summary(path) -> list[dict]:
    """Rows of a ``summary.csv`` as dicts of strings."""
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


#: Above this many inputs the overview shows distributions instead of one bar per input.
MAX_BARS = 60


def overview_png(rows, *, title: str = "", dpi: int = 100) -> bytes:
    """PNG bytes: how well and how fast each input converted, failures in red.

    Up to :data:`MAX_BARS` inputs: one bar per input of RMSE (max error as a tick) and one of
    seconds. More: a histogram of RMSE and the worst inputs by RMSE.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    rows = list(rows)
    ok = [r for r in rows if r["status"] != "failed" and r.get("rmse") not in ("", None)]
    n_failed = sum(r["status"] == "failed" for r in rows)
    head = (
        f"{len(rows)} inputs: {sum(r['status'] == 'done' for r in rows)} converted, "
        f"{sum(r['status'] == 'unchanged' for r in rows)} unchanged, {n_failed} failed"
    )
    rmse = np.array([float(r["rmse"]) for r in ok])
    log = len(rmse) > 0 and rmse.min() > 0 and rmse.max() / rmse.min() > 50

    if len(rows) <= MAX_BARS:
        height = 1.6 + 0.26 * max(len(rows), 3)
        fig, (a1, a2) = plt.subplots(
            1, 2, figsize=(11, height), sharey=True, width_ratios=(3, 1), constrained_layout=True
        )
        y = np.arange(len(rows))
        for i, r in enumerate(rows):
            if r["status"] == "failed":
                a1.text(
                    0.01,
                    i,
                    "failed: " + _shorten(_problem(r), 80),
                    color="crimson",
                    va="center",
                    fontsize=7,
                    transform=a1.get_yaxis_transform(),
                )
                continue
            colour = "steelblue" if r["status"] == "done" else "lightsteelblue"
            a1.barh(i, float(r["rmse"]), color=colour)
            a1.plot(float(r["max_error"]), i, "|", color="k", ms=8)
            a2.barh(i, float(r["seconds"]), color=colour)
        a1.set_yticks(y, [_shorten(r["input"], 40, left=True) for r in rows], fontsize=7)
        a1.set_ylim(len(rows) - 0.5, -0.5)
        if log:
            a1.set_xscale("log")
        a1.set_xlabel("RMSE (bar) and max error (tick), height units")
        a2.set_xlabel("seconds")
        a1.grid(axis="x", alpha=0.3)
        a2.grid(axis="x", alpha=0.3)
    else:
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 5), constrained_layout=True)
        if len(rmse):
            bins = np.geomspace(rmse.min(), rmse.max(), 30) if log else 30
            a1.hist(rmse, bins=bins, color="steelblue")
            if log:
                a1.set_xscale("log")
        a1.set_xlabel("RMSE, height units")
        a1.set_ylabel("inputs")
        worst = sorted(ok, key=lambda r: -float(r["rmse"]))[:20]
        lines = [f"{float(r['rmse']):10.4g}  {_shorten(r['input'], 50, left=True)}" for r in worst]
        failed = [r for r in rows if r["status"] == "failed"][:10]
        lines += ["", f"{n_failed} failed:"] + [_shorten(r["input"], 60, left=True) for r in failed]
        a2.axis("off")
        a2.text(0, 1, "largest RMSE\n" + "\n".join(lines), va="top", family="monospace", fontsize=7)
    fig.suptitle(f"{title}\n{head}" if title else head, fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def _problem(row: dict) -> str:
    # The message starts with the input's path, which the y axis already shows.
    msg, path = str(row.get("message", "")), str(row.get("path", ""))
    return msg[len(path) + 2 :] if path and msg.startswith(path + ": ") else msg


def _shorten(text: str, width: int, left: bool = False) -> str:
    text = str(text)
    if len(text) <= width:
        return text
    return "..." + text[-(width - 3) :] if left else text[: width - 3] + "..."
