"""Where tiles run: in this process, on a local pool of spawned processes, or on Dask workers.

Results come back in task order whatever order they finish in, so the stitched mesh does not
depend on the executor. A task that fails fails the run: :class:`TileError` names its window.
"""

from __future__ import annotations

import os
import threading
import time

from ..exceptions import ParameterError, SurfoptError


class TileError(SurfoptError):
    """A tile failed; the message names its window."""


def describe(task) -> str:
    """``tile (i, j) rows r0:r1 cols c0:c1`` of a task with ``plan`` and ``ij``."""
    i, j = task.ij
    r0, r1, c0, c1 = task.plan.window(i, j)
    return f"tile ({i}, {j}) rows {r0}:{r1} cols {c0}:{c1}"


def _watch_parent(ppid: int) -> None:
    """Pool initializer: a worker exits as soon as the process that started it is gone."""

    def watch():
        while True:
            if os.getppid() != ppid:
                os._exit(3)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True, name="surfopt-parent-watch").start()


def available_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class TileExecutor:
    """Runs tile tasks; use as a context manager (the pool lives for both passes).

    Parameters
    ----------
    workers : int, optional
        Local processes (default: the cores available; 1 runs in this process).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler. Not with ``workers``.
    client : distributed.Client, optional
        An existing client instead of ``scheduler``.
    """

    def __init__(self, workers=None, scheduler=None, client=None):
        if workers is not None and (scheduler is not None or client is not None):
            raise ParameterError("--workers: give --workers or --scheduler, not both")
        if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
            raise ParameterError(f"--workers must be at least 1, got {workers}")
        self.workers = int(workers) if workers is not None else None
        self.scheduler = scheduler
        self.client = client
        self._own_client = False
        self._pool = None

    @property
    def kind(self) -> str:
        if self.client is not None or self.scheduler is not None:
            return "dask"
        return "local" if (self.workers or available_cores()) > 1 else "serial"

    def __enter__(self):
        if self.scheduler is not None and self.client is None:
            from ..workflows.batch import connect

            self.client = connect(self.scheduler)
            self._own_client = True
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            self._pool.shutdown(wait=exc[0] is None, cancel_futures=True)
            self._pool = None
        if self._own_client:
            self.client.close()
            self.client = None
        return False

    def map(self, fn, tasks, progress=None, label="tiles"):
        """``[fn(t) for t in tasks]``, in parallel where configured.

        Parameters
        ----------
        fn : callable
            A module-level function (pickled by name).
        tasks : list
        progress : callable, optional
            ``progress(fraction, message)`` as tasks finish.
        label : str
        """
        tasks = list(tasks)
        out = [None] * len(tasks)
        count = [0]

        def tick():
            count[0] += 1
            if progress is not None:
                n = len(tasks)
                progress(count[0] / max(1, n), f"{label}: {count[0]}/{n} tiles")

        kind = self.kind
        if kind == "serial" or (len(tasks) <= 1 and kind != "dask"):
            for k, t in enumerate(tasks):
                out[k] = _call(fn, t)
                tick()
            return out
        if kind == "dask":
            return self._map_dask(fn, tasks, out, tick)
        from concurrent.futures import FIRST_COMPLETED, wait

        pool = self._local_pool()
        futures = {pool.submit(fn, t): k for k, t in enumerate(tasks)}
        try:
            while futures:
                finished, _ = wait(list(futures), return_when=FIRST_COMPLETED)
                for f in sorted(finished, key=futures.get):
                    k = futures.pop(f)
                    try:
                        out[k] = f.result()
                    except Exception as exc:
                        raise TileError(f"{describe(tasks[k])}: {_why(exc)}") from exc
                    tick()
        except BaseException:
            for f in futures:
                f.cancel()
            raise
        return out

    def _local_pool(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            n = self.workers or available_cores()
            # numba's threads and OpenBLAS are not fork-safe: start workers fresh
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(
                max_workers=n, mp_context=ctx, initializer=_watch_parent, initargs=(os.getpid(),)
            )
        return self._pool

    def _map_dask(self, fn, tasks, out, tick):
        from distributed import as_completed

        stamp = f"{time.time_ns():x}"
        futures = {
            self.client.submit(fn, t, key=f"surfopt-tile-{stamp}-{k}", pure=False): k
            for k, t in enumerate(tasks)
        }
        try:
            for f in as_completed(list(futures), loop=self.client.loop):
                k = futures.pop(f)
                if f.status != "finished":
                    exc = f.exception() if f.status == "error" else None
                    why = _why(exc) if exc is not None else f"Dask task {f.status}"
                    raise TileError(f"{describe(tasks[k])}: {why}")
                out[k] = f.result()
                f.release()
                tick()
        finally:
            for f in futures:
                f.cancel()
        return out


def _call(fn, task):
    try:
        return fn(task)
    except Exception as exc:
        raise TileError(f"{describe(task)}: {_why(exc)}") from exc


def _why(exc) -> str:
    name = type(exc).__name__
    if name in ("BrokenProcessPool", "KilledWorker"):
        return "its worker process died (crash or out of memory)"
    text = " ".join(str(exc).split())
    return f"{name}: {text}" if text else name
