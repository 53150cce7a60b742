"""Worker processes and Dask clients, shared by ``batch``, the tiled path and the optimizer.

A worker must never outlive the process that started it (it would write outputs nobody vouches
for), so every pool starts its processes with :func:`die_with_parent` as initializer.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time

from .exceptions import ParameterError


def available_cores() -> int:
    """Cores this process may use (its affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def die_with_parent(parent: int) -> None:
    """Pool initializer: end this worker when its parent ends, however the parent ends.

    On Linux the kernel sends SIGKILL when the parent dies (``PR_SET_PDEATHSIG``, asked for
    through ``prctl``); everywhere a daemon thread also watches the parent's pid and leaves
    (``os._exit``) within half a second of it changing.

    Parameters
    ----------
    parent : int
        The parent's pid, ``os.getpid()`` in the process that creates the pool.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            PR_SET_PDEATHSIG = 1
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)

    def watch():
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="surfopt-parent-watch", daemon=True).start()


def connect(address: str, timeout: float = 30.0):
    """A ``distributed.Client`` on the scheduler at ``address`` (never starts a cluster).

    Raises
    ------
    ParameterError
        One line when the address is malformed or the scheduler cannot be reached.
    """
    from distributed import Client

    if "://" not in address:
        raise ParameterError(f"--scheduler must look like tcp://HOST:PORT, got {address!r}")
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        lines = [t.strip() for t in str(exc).strip().splitlines() if t.strip()]
        why = lines[0] if lines else "failed"
        raise ParameterError(f"--scheduler {address}: cannot connect ({why})") from None
