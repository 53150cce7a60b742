"""The engine's state: a named tuple of flat arrays, its allocation and its constants.

See :mod:`surfopt.engine` for the layout of the fields.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

(NV, NT, HEAP_N, EHEAP_N, PEND_N, FREE_N, MODE, STACK_N, TIE, IN_PLACE, HEAPED, JOURNAL,
 JOURNAL_ON) = range(13)  # fmt: skip
#: Triangles a trial's journal holds (a one-cell move changes about 15).
JOURNAL_CAP = 64
MODE_MAX_ERROR = 0
MODE_SSE = 1
MODE_GEOM = 2  # evaluation-only build: geometry, no per-triangle accounting

TinState = namedtuple(
    "TinState",
    [
        "z",
        "valid",
        "vr",
        "vc",
        "vz",
        "v_edge",
        "tv",
        "he",
        "t_sse",
        "t_npts",
        "cand_r",
        "cand_c",
        "t_err",
        "t_key",
        "heap",
        "hpos",
        "eheap",
        "epos",
        "pending",
        "dirty",
        "stack",
        "free",
        "cnt",
        "tot",
        "vmap",
        "vfix",
        "ring",
        "jint",
        "jflt",
    ],
)


def allocate(
    z,
    valid,
    vcap: int,
    mode: int = MODE_MAX_ERROR,
    canonical: bool = False,
    error_heap=True,
    heaps=True,
) -> TinState:
    """Empty state with room for ``vcap`` vertices (and the ``2 vcap`` triangles they allow).

    ``canonical`` breaks cocircular ties by a fixed per-cell perturbation (see
    :func:`_incircle_v`), so the triangulation depends only on the vertex set.
    ``error_heap=False`` leaves out MODE_SSE's second heap (by max error), which only a
    greedy run with a max-error stop reads: the optimizers' trial moves then skip its upkeep
    (0.94x the time of a relocation trial, ``benchmarks/bench_engine.py``; 0.90-0.95x for the
    ILS on four surfaces). ``heaps=False`` starts with no heap kept at all (``cnt[HEAPED]``
    0) until a greedy run or an exchange pass needs one (:func:`surfopt.engine.heaps_on`).
    """
    vcap = int(vcap)
    tcap = 2 * vcap + 8
    ecap = tcap if mode == MODE_SSE and error_heap else 0
    # An evaluation-only build (MODE_GEOM) never touches the accounting, heap or queue arrays.
    acap = 0 if mode == MODE_GEOM else tcap
    cnt = np.zeros(13, dtype=np.int64)
    cnt[MODE] = mode
    cnt[TIE] = int(bool(canonical))
    cnt[IN_PLACE] = 1
    cnt[HEAPED] = int(bool(heaps))
    return TinState(
        z=z,
        valid=valid,
        vr=np.zeros(vcap, np.int64),
        vc=np.zeros(vcap, np.int64),
        vz=np.zeros(vcap, np.float64),
        v_edge=np.full(vcap, -1, np.int64),
        tv=np.full(3 * tcap, -1, np.int64),
        he=np.full(3 * tcap, -1, np.int64),
        t_sse=np.zeros(acap, np.float64),
        t_npts=np.zeros(acap, np.int64),
        cand_r=np.full(acap, -1, np.int64),
        cand_c=np.full(acap, -1, np.int64),
        t_err=np.full(acap, -1.0),
        t_key=np.full(acap, -np.inf),
        heap=np.zeros(acap, np.int64),
        hpos=np.full(acap, -1, np.int64),
        eheap=np.zeros(ecap, np.int64),
        epos=np.full(ecap, -1, np.int64),
        pending=np.zeros(acap, np.int64),
        dirty=np.zeros(acap, np.uint8),
        stack=np.zeros(3 * tcap + 16, np.int64),
        free=np.zeros(tcap, np.int64),
        cnt=cnt,
        tot=np.zeros(2, np.float64),
        vmap=np.full(0 if mode == MODE_GEOM else z.size, -1, np.int32),
        vfix=np.zeros(vcap, np.uint8),
        ring=np.zeros(4 * (vcap + 8), np.int64),
        jint=np.zeros((JOURNAL_CAP if acap else 0, 6), np.int64),
        jflt=np.zeros((JOURNAL_CAP if acap else 0, 3), np.float64),
    )


def state_triangles(s) -> np.ndarray:
    """(m, 3) int64 live triangles of a state, as vertex ids, counter-clockwise in (col, row)."""
    nt = int(s.cnt[NT])
    tris = s.tv[: 3 * nt].reshape(nt, 3)
    return tris[tris[:, 0] >= 0].copy()
