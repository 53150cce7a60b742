"""A point set of the practical optimizer: its canonical TIN, exact SSE and work-queue arrays."""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from ...engine import Tin

#: A move must gain more than this fraction of the total SSE to be kept.
TOL_REL = 1e-12
#: Moves one ILS iteration may make before it must stop.
LOG_ROWS = 4096
NO_LOG = np.zeros((0, 3), np.int64)

_Queue = namedtuple("_Queue", "queue inq qh nb kv log logn")
_Ruin = namedtuple("_Ruin", "rv old tl mark")
#: Most vertices one ruin-and-recreate kick removes.
RUIN_MAX = 64


def load_queue(q, order) -> None:
    """Make the work queue of :func:`surfopt.engine.relocate_queue` hold exactly ``order``
    (vertex ids, in that order), every vertex marked as queued."""
    q.inq[:] = 0
    q.queue[: len(order)] = order
    q.inq[order] = 1
    q.qh[:] = (0, len(order))


def offsets(radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Grid offsets within a square of side 2 radius + 1, nearest first (ties: row-major).

    Returns
    -------
    dr, dc : ndarray of shape ((2 radius + 1)**2 - 1,), int64
    """
    o = [(dr, dc) for dr in range(-radius, radius + 1) for dc in range(-radius, radius + 1)]
    o = sorted((p for p in o if p != (0, 0)), key=lambda p: (p[0] ** 2 + p[1] ** 2, p))
    return np.array([p[0] for p in o], np.int64), np.array([p[1] for p in o], np.int64)


class Individual:
    """A point set with its canonical TIN and exact SSE.

    Parameters
    ----------
    tin : surfopt.engine.Tin
        Built with ``canonical=True``, so the mesh depends on the point set only.
    origin : str
        Where it came from (``"greedy sse 1"``, ``"oax"``), for the report.
    """

    def __init__(self, tin: Tin, origin: str):
        self.tin = tin
        self.origin = origin
        self.sse = tin.sse()
        self.polished = False  # local search has converged on it
        self.movable = np.flatnonzero(~tin.is_fixed())
        self._queue = None

    @property
    def queue(self):
        """Work-queue arrays of :func:`surfopt.engine.relocate_queue` (made on first use)."""
        if self._queue is None:
            cap = self.tin.capacity
            self._queue = _Queue(
                np.zeros(cap, np.int64), np.zeros(cap, np.uint8), np.zeros(2, np.int64),
                np.zeros(cap, np.int64), np.zeros(64, np.int64),
                np.zeros((LOG_ROWS, 3), np.int64), np.zeros(1, np.int64),
            )  # fmt: skip
        return self._queue

    @property
    def ruin(self):
        """Scratch arrays of :func:`surfopt.engine._tin.ils_ruin` (made on first use)."""
        if getattr(self, "_ruin", None) is None:
            self._ruin = _Ruin(
                np.zeros(RUIN_MAX, np.int64), np.zeros((RUIN_MAX, 3), np.int64),
                np.zeros(64 * RUIN_MAX, np.int64), np.zeros(self.tin.capacity, np.uint8),
            )  # fmt: skip
        return self._ruin

    def mask(self) -> np.ndarray:
        """Flat (H * W,) bool mask of the selected cells, row-major."""
        H, W = self.tin.surface.shape
        v = self.tin.vertices_rc()
        m = np.zeros(H * W, bool)
        m[v[:, 0] * W + v[:, 1]] = True
        return m

    def refresh(self):
        self.sse = self.tin.sse()
