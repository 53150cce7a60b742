"""Where a batch's conversions run: a local pool of spawned processes, or a Dask cluster."""

from __future__ import annotations

import os
import socket
import threading
import time
import traceback
from collections import deque
from pathlib import Path

from ...exceptions import ParameterError, SurfoptError
from ...export.files import WriteError
from ...processes import die_with_parent
from .manifest import bytes_record

# pyplot is not thread-safe; a Dask worker with several threads draws one picture at a time.
_PICTURE_LOCK = threading.Lock()


def convert_task(task: dict) -> dict:
    """Convert one input; never raises for a problem with the input.

    Parameters
    ----------
    task : dict
        ``input``, ``mesh`` (an absolute path or a list of them), ``report``, ``picture``
        (absolute paths, picture may be None) and ``options``
        (:class:`~surfopt.workflows.convert.ConvertOptions`, with this input's colour image
        and error map).

    Returns
    -------
    dict
        ``ok``; when ok, ``result`` (kind, grid, n, sse, rmse, max_error, seconds) and
        ``outputs``, ``{absolute path: {"size", "sha256"}}`` of every file committed (the
        meshes, their companions, the error map, picture and report); otherwise
        ``message`` (one line), ``deterministic`` (True when the same input and options will fail
        the same way) and ``traceback`` for unexpected errors. Always ``host``.
    """
    from ...export.files import write_outputs
    from ..convert import convert_files

    out = {"host": socket.gethostname(), "pid": os.getpid()}
    try:
        meshes = [task["mesh"]] if isinstance(task["mesh"], str) else list(task["mesh"])
        error_map = task["options"].export.error_map
        for p in [*meshes, task.get("report"), task.get("picture"), error_map]:
            if p:
                Path(p).parent.mkdir(parents=True, exist_ok=True)
        kwargs = dict(report_path=task["report"], picture_path=task.get("picture"))
        if task.get("picture"):
            with _PICTURE_LOCK:
                report, files, inputs = convert_files(
                    task["input"], meshes, task["options"], **kwargs
                )
        else:
            report, files, inputs = convert_files(task["input"], meshes, task["options"], **kwargs)
        write_outputs(files, inputs=inputs)
    except WriteError as exc:  # disk full, a folder gone: may work next time
        out.update(ok=False, message=_one_line(str(exc)), deterministic=False)
        return out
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
    # the bytes committed, hashed here: a later change on disk shows as a mismatch
    out["outputs"] = {str(p): bytes_record(data) for p, data in files.items()}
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


def _kill_workers(pool) -> None:
    """Terminate the processes of a ``ProcessPoolExecutor`` (on interrupt or error)."""
    for proc in list(getattr(pool, "_processes", {}).values()):
        try:
            proc.kill()
        except (OSError, AttributeError, ValueError):
            pass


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
    # OpenBLAS's threads and the engine's worker threads are not fork-safe: start workers fresh.
    ctx = multiprocessing.get_context("spawn")
    suspects: deque = deque()

    def new_pool():
        return ProcessPoolExecutor(
            max_workers=workers,
            mp_context=ctx,
            initializer=die_with_parent,
            initargs=(os.getpid(),),
        )

    pool = new_pool()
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
                pool = new_pool()
    except BaseException:
        _kill_workers(pool)  # an interrupted batch leaves no worker writing behind it
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)


def _worker_check(in_dir: str, out_dir: str) -> dict:
    """Run on each Dask worker: can it see the batch's folders, and which surfopt is it?"""
    from ...version import __version__

    return {
        "in_dir": os.path.isdir(in_dir),
        "out_dir": os.path.isdir(out_dir) and os.access(out_dir, os.W_OK),
        "version": __version__,
    }


def run_dask(tasks, client, on_result, *, in_dir, out_dir, warn=None, fn=convert_task) -> None:
    """Run ``fn(task)`` for each task on the workers of a Dask ``client``.

    The workers read the inputs and write the outputs themselves, so they must see ``in_dir``
    and ``out_dir`` at the same paths (a shared filesystem); this is checked on the workers
    present now. A task whose worker dies repeatedly comes back as Dask's ``KilledWorker`` and
    is reported failed; the others go on.
    """
    from distributed import as_completed

    from ...version import __version__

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
