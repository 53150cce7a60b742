"""GIL-free entry points to the engine's local-search kernels, for worker threads.

Each wrapper is a ``nogil`` numba function that calls the engine kernel of the same name
(:mod:`surfopt.engine`): the callee runs as native code inside the wrapper, so while one thread
polishes its region of the surface the others run too (:mod:`surfopt.optimize.ega.regions`).
The kernels touch only the state they are given, so threads on separate copies never share
writable memory.
"""

from __future__ import annotations

from numba import njit

from ...engine import search as _search


@njit(cache=True, nogil=True, _nrt=False)
def ils_mixed(
    s, kick_v, kick_dr, kick_dc, xv, xu, dr, dc, tol_rel, max_trials,
    queue, inq, qh, nb, kv, log, logn, kstat,
):  # fmt: skip
    """:func:`surfopt.engine.search.ils_mixed` without the GIL."""
    return _search.ils_mixed(
        s, kick_v, kick_dr, kick_dc, xv, xu, dr, dc, tol_rel, max_trials,
        queue, inq, qh, nb, kv, log, logn, kstat,
    )  # fmt: skip


@njit(cache=True, nogil=True, _nrt=False)
def relocate_queue(s, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, log, logn):
    """:func:`surfopt.engine.search.relocate_queue` without the GIL."""
    return _search.relocate_queue(s, dr, dc, tol_rel, max_trials, queue, inq, qh, nb, log, logn)
