"""Where tiles run: in this process, on a local pool of spawned processes, or on Dask workers.

Results come back in task order whatever order they finish in, so the stitched mesh does not
depend on the executor. A task that fails fails the run: :class:`TileError` names its window.
"""

from __future__ import annotations

import os
import time

from ..exceptions import ParameterError, SurfoptError
from ..processes import available_cores, connect, die_with_parent


class TileError(SurfoptError):
    """A tile failed; the message names its window."""


def describe(task) -> str:
    """``tile (i, j) rows r0:r1 cols c0:c1`` of a task with ``plan`` and ``ij`` (or the task's
    own ``describe()``)."""
    if hasattr(task, "describe"):
        return task.describe()
    i, j = task.ij
    r0, r1, c0, c1 = task.plan.window(i, j)
    return f"tile ({i}, {j}) rows {r0}:{r1} cols {c0}:{c1}"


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
        self._stamp, self._keys = f"{time.time_ns():x}", 0

    @property
    def kind(self) -> str:
        if self.client is not None or self.scheduler is not None:
            return "dask"
        return "local" if (self.workers or available_cores()) > 1 else "serial"

    @property
    def slots(self) -> int:
        """How many tiles run at once."""
        if self.kind == "dask":
            return max(1, len(self.client.scheduler_info().get("workers", {})))
        return (self.workers or available_cores()) if self.kind == "local" else 1

    def __enter__(self):
        if self.scheduler is not None and self.client is None:
            self.client = connect(self.scheduler)
            self._own_client = True
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            # the results are in: do not wait for the processes to exit (they do so at once,
            # and the parent watch ends them should this process go first)
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None
        if self._own_client:
            self.client.close()
            self.client = None
        return False

    def map(self, fn, tasks, progress=None, label="tiles", prepare=None):
        """``[fn(t) for t in tasks]``, in parallel where configured (see :meth:`submit`)."""
        return self.submit(fn, tasks, label, prepare).collect(progress)

    def submit(self, fn, tasks, label="tiles", prepare=None):
        """Start ``fn`` on every task; :meth:`Pending.collect` waits for the results in task
        order, so this process can do other work meanwhile (serial: the work is done then).

        Parameters
        ----------
        prepare : callable, optional
            ``prepare(k, task) -> task``, called just before task ``k`` starts. With it, only
            :attr:`slots` tasks are in flight and the next one is prepared (and started) when
            one finishes, so ``prepare`` can size a task by the time left (a time budget
            shared across tiles).
        """
        tasks = list(tasks)
        kind = self.kind
        if kind == "serial" or (len(tasks) <= 1 and kind != "dask"):
            return Pending(self, fn, tasks, label, None, prepare)
        head = len(tasks) if prepare is None else min(len(tasks), self.slots)
        futures = [self._start(fn, tasks, k, prepare) for k in range(head)]
        return Pending(self, fn, tasks, label, futures, prepare)

    def _start(self, fn, tasks, k, prepare):
        """Submit task ``k`` (prepared first when ``prepare`` is given)."""
        if prepare is not None:
            tasks[k] = prepare(k, tasks[k])
        if self.kind == "dask":
            self._keys += 1  # unique task keys, also across runs on one cluster
            key = f"surfopt-tile-{self._stamp}-{self._keys}"
            return self.client.submit(fn, tasks[k], key=key, pure=False)
        return self._local_pool().submit(fn, tasks[k])

    def warm_up(self) -> None:
        """Start the local pool's processes now (they import the engine while this process
        reads); no-op for the other executors."""
        if self.kind == "local":
            pool = self._local_pool()
            for _ in range(self.workers or available_cores()):
                pool.submit(_warm)

    def _local_pool(self):
        if self._pool is None:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor

            n = self.workers or available_cores()
            # OpenBLAS's threads and the engine's worker threads are not fork-safe: start workers fresh
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(
                max_workers=n, mp_context=ctx, initializer=die_with_parent, initargs=(os.getpid(),)
            )
        return self._pool


class Pending:
    """Tile tasks in flight (:meth:`TileExecutor.submit`)."""

    def __init__(self, executor, fn, tasks, label, futures, prepare=None):
        self.executor, self.fn, self.tasks, self.label = executor, fn, tasks, label
        self.futures, self.prepare = futures, prepare

    def collect(self, progress=None) -> list:
        """The results in task order; raises :class:`TileError` naming the first failed tile
        (the others are cancelled).

        Parameters
        ----------
        progress : callable, optional
            ``progress(fraction, message)`` as tiles finish ("meshing: 3/16 tiles").
        """
        tasks, n = self.tasks, len(self.tasks)
        out = [None] * n
        count = [0]

        def tick():
            count[0] += 1
            if progress is not None:
                progress(count[0] / max(1, n), f"{self.label}: {count[0]}/{n} tiles")

        if self.futures is None:
            for k in range(n):
                if self.prepare is not None:
                    tasks[k] = self.prepare(k, tasks[k])
                out[k] = _call(self.fn, tasks[k])
                tick()
            return out
        ex = self.executor
        index = {f: k for k, f in enumerate(self.futures)}
        left = set(self.futures)
        started = len(self.futures)

        def feed():
            """Start the next task (lazy submission); returns its future or None."""
            nonlocal started
            if started >= n:
                return None
            f = ex._start(self.fn, tasks, started, self.prepare)
            index[f] = started
            left.add(f)
            started += 1
            return f

        try:
            if ex.kind == "dask":
                from distributed import as_completed

                done = as_completed(list(self.futures), loop=ex.client.loop)
                for f in done:
                    k = index[f]
                    left.discard(f)
                    if f.status != "finished":
                        exc = f.exception() if f.status == "error" else None
                        why = _why(exc) if exc is not None else f"Dask task {f.status}"
                        raise TileError(f"{describe(tasks[k])}: {why}")
                    out[k] = f.result()
                    f.release()
                    tick()
                    nxt = feed()
                    if nxt is not None:
                        done.add(nxt)
            else:
                from concurrent.futures import FIRST_COMPLETED, wait

                while left:
                    finished, _ = wait(list(left), return_when=FIRST_COMPLETED)
                    for f in sorted(finished, key=index.get):
                        k = index[f]
                        left.discard(f)
                        try:
                            out[k] = f.result()
                        except Exception as exc:
                            raise TileError(f"{describe(tasks[k])}: {_why(exc)}") from exc
                        tick()
                        feed()
        finally:
            for f in left:
                f.cancel()
        return out


def _warm() -> None:
    """Load what a tile needs (numba's cached kernels included) in a fresh worker."""
    import numpy as np

    from ..grid import GridSurface
    from ..optimize.greedy import run_greedy
    from ..optimize.problem import Problem

    s = GridSurface.from_array(np.add.outer(np.arange(6.0), np.arange(5.0) ** 2))
    run_greedy(Problem(s, 8))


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
