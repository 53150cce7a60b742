"""The paper's 2-D orthogonal-array crossover (OAX, Huang & Ho §4.1-4.3).

Two parents are point sets of the same size ``n`` on an (H, W) grid. The grid is cut into
``l x l`` blocks numbered row-major; the parents' block counts place cut points where both
parents have selected the same number of points so far, so corresponding segments hold equal
counts. Each segment is a factor of a two-level orthogonal array (level 1 = take the segment's
cells from parent 1, level 2 = from parent 2); the ``f`` OA experiments are evaluated, the main
effects (Eq. 2) choose the better level of each factor, and the children are

* D1: every factor at its better level;
* D2: D1 with one factor flipped (the least effective one by default, see ``child2_flip``).

A child copies every cell of a segment from one parent, so it always has exactly ``n`` points,
keeps every point the parents share (the fixed corners) and never needs a repair.

Public: :func:`orthogonal_array`, :func:`main_effects`, :func:`segments`, :func:`block_counts`,
:func:`crossover` and the reusable :class:`OAX` operator. :meth:`OAX.cross` is the one
implementation of the crossover, with a pluggable child builder: masks scored afresh
(:meth:`OAX.__call__`, the paper's EGA) or children built incrementally from parent 1's mesh
(:mod:`surfopt.optimize.ega.crossover`, the default ``ega``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ParameterError
from .orthogonal import n_experiments, orthogonal_array

__all__ = [
    "OAX",
    "OAXOutcome",
    "block_counts",
    "block_map",
    "crossover",
    "main_effects",
    "n_experiments",
    "orthogonal_array",
    "pick_factor",
    "print_ranks",
    "segments",
]

CHILD2_FLIPS = ("min_med", "max_med")
MED_RTOL = 1e-12


def block_map(shape: tuple[int, int], block: int = 2) -> tuple[np.ndarray, int]:
    """Row-major block number of every grid cell.

    Blocks are ``block x block`` cells; there are ``M_y = H // block`` block rows and ``M_x =
    W // block`` block columns. Leftover rows and columns (H or W not a multiple of ``block``)
    join the last block row and column, so every cell belongs to a block.

    Parameters
    ----------
    shape : (int, int)
        Grid shape (H, W).
    block : int
        Block side ``l`` >= 1.

    Returns
    -------
    bmap : ndarray of shape (H * W,), int64
        Block number of each cell, cells in row-major order.
    n_blocks : int
        ``M_y * M_x``.
    """
    H, W = (int(s) for s in shape)
    if isinstance(block, bool) or int(block) != block or block < 1:
        raise ParameterError(f"block must be a whole number >= 1, got {block!r}")
    block = int(block)
    My, Mx = max(H // block, 1), max(W // block, 1)
    br = np.minimum(np.arange(H) // block, My - 1)
    bc = np.minimum(np.arange(W) // block, Mx - 1)
    return (br[:, None] * Mx + bc[None, :]).ravel().astype(np.int64), My * Mx


def block_counts(p: np.ndarray, block: int = 2) -> np.ndarray:
    """The paper's chromosome: points per ``block x block`` block, row-major (§4.2).

    Parameters
    ----------
    p : ndarray of shape (H, W), bool
        Selected grid points.
    block : int

    Returns
    -------
    ndarray of shape (M_y * M_x,), int64

    Examples
    --------
    >>> p = np.zeros((4, 4), bool); p[0, 0] = p[0, 1] = p[3, 3] = True
    >>> block_counts(p).tolist()
    [2, 0, 0, 1]
    """
    p = np.asarray(p, dtype=bool)
    bmap, m = block_map(p.shape, block)
    return np.bincount(bmap[p.ravel()], minlength=m).astype(np.int64)


def main_effects(levels, y, *, minimize: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Main effects ``S_jk`` and their differences MED of an orthogonal experiment, Eq. (2).

    ``S_jk = sum_t Y_t**2 [level of experiment t for factor j is k]`` with ``Y_t = 1/y_t`` when
    minimizing (``y_t`` when maximizing), and ``MED_j = |S_j1 - S_j2|``. Level 1 of factor j is
    the better one when ``S_j1 > S_j2``, otherwise level 2.

    Parameters
    ----------
    levels : array_like of shape (f, a), int
        Levels 1/2 of the ``a`` factors in the ``f`` experiments.
    y : array_like of shape (f,), float
        Positive fitness of each experiment.
    minimize : bool
        The fitness is to be minimized (the error of the paper's experiments).

    Returns
    -------
    S : ndarray of shape (a, 2), float64
        ``S[j, k-1] = S_jk``.
    med : ndarray of shape (a,), float64

    Examples
    --------
    >>> S, med = main_effects(orthogonal_array(3), [1.0, 2.0, 2.0, 4.0])
    >>> S.tolist(), med.tolist()
    ([[1.25, 0.3125], [1.25, 0.3125], [1.0625, 0.5]], [0.9375, 0.9375, 0.5625])
    """
    L = np.asarray(levels)
    yv = np.asarray(y, dtype=np.float64).reshape(-1)
    if L.ndim != 2 or L.shape[0] != yv.shape[0]:
        raise ParameterError(f"levels must have shape (f, a) with f = len(y) = {len(yv)}")
    if not np.isin(L, (1, 2)).all():
        raise ParameterError("levels must hold only 1 and 2")
    if minimize:
        if not (yv > 0).all():
            raise ParameterError("y must be positive to minimize with Y = 1/y")
        Y2 = 1.0 / (yv * yv)
    else:
        Y2 = yv * yv
    S = np.stack([Y2 @ (L == 1), Y2 @ (L == 2)], axis=1)
    return S, np.abs(S[:, 0] - S[:, 1])


def best_levels(S: np.ndarray) -> np.ndarray:
    """Level 1 where ``S_j1 > S_j2``, level 2 otherwise (ties included, as the paper says)."""
    S = np.asarray(S)
    return np.where(S[:, 0] > S[:, 1], 1, 2).astype(np.int8)


def pick_factor(med, which: str = "min", rtol: float = MED_RTOL) -> int:
    """Index of the factor with the smallest (``"min"``) or largest (``"max"``) MED.

    MEDs within ``rtol`` (relative) of the extreme count as tied; the lowest index wins.
    """
    med = np.asarray(med, dtype=np.float64)
    if which == "min":
        ext = med.min()
        hit = med <= ext + rtol * abs(ext)
    elif which == "max":
        ext = med.max()
        hit = med >= ext - rtol * abs(ext)
    else:
        raise ParameterError(f"which must be 'min' or 'max', got {which!r}")
    return int(np.flatnonzero(hit)[0])


def print_ranks(med) -> np.ndarray:
    """The Rank row as Table 1 prints it: ascending MED, exact ties to the larger factor first.

    Only a description of the paper's table; the OAX itself selects by :func:`pick_factor`.

    Returns
    -------
    ndarray of shape (a,), int64
        Rank (1 = smallest MED) of each factor.
    """
    med = np.asarray(med, dtype=np.float64)
    idx = np.arange(len(med))
    order = np.lexsort((-idx, med))
    ranks = np.empty(len(med), dtype=np.int64)
    ranks[order] = np.arange(1, len(med) + 1)
    return ranks


def _segment_bounds(p1, p2, bmap, n_blocks, a_max=None) -> list[tuple[int, int]]:
    """OAX step 1 on flat masks: maximal equal-count segments, identical ones merged."""
    c1 = np.bincount(bmap[p1], minlength=n_blocks)
    c2 = np.bincount(bmap[p2], minlength=n_blocks)
    n = int(c1.sum())
    if n != int(c2.sum()):
        raise ParameterError(f"the parents hold {n} and {int(c2.sum())} points; OAX needs equal n")
    pre1, pre2 = np.cumsum(c1), np.cumsum(c2)
    legal = np.flatnonzero((pre1 == pre2) & (pre1 > 0) & (pre1 < n))
    vals = pre1[legal]
    # Cut right after the first block that completes each common count ("first legal position").
    first = np.ones(len(legal), dtype=bool)
    first[1:] = vals[1:] != vals[:-1]
    bounds = np.concatenate([[0], legal[first] + 1, [n_blocks]])
    mis = np.concatenate([[0], np.cumsum(np.bincount(bmap[p1 != p2], minlength=n_blocks))])
    segs: list[list[int]] = []
    carry = None  # start of leading identical segments, merged into the next one
    for s, e in zip(bounds[:-1], bounds[1:]):
        if mis[e] == mis[s]:  # identical configuration in both parents
            if segs:
                segs[-1][1] = int(e)
            elif carry is None:
                carry = int(s)
            continue
        segs.append([int(s) if carry is None else carry, int(e)])
        carry = None
    if not segs:
        return [(0, n_blocks)]
    segs[-1][1] = n_blocks
    if a_max is not None:
        pts = np.concatenate([[0], pre1])
        while len(segs) > a_max:
            sizes = [pts[segs[i + 1][1]] - pts[segs[i][0]] for i in range(len(segs) - 1)]
            i = int(np.argmin(sizes))
            segs[i][1] = segs[i + 1][1]
            del segs[i + 1]
    return [(s, e) for s, e in segs]


def segments(p1, p2, block: int = 2, *, a_max: int | None = None) -> list[tuple[int, int]]:
    """OAX step 1: cut two parents into the maximal number ``a`` of segments.

    Corresponding segments hold the same number of points (at least one); segments in which
    both parents have the very same points are merged into a neighbour. A cut goes right after
    the block that completes each common prefix count (the placement inside a run of empty
    blocks does not change the children).

    Parameters
    ----------
    p1, p2 : ndarray of shape (H, W), bool
        The parents, with the same number of points.
    block : int
        Block side ``l``.
    a_max : int, optional
        Merge the adjacent pair with the fewest points until at most ``a_max`` segments remain.

    Returns
    -------
    list of (start, stop)
        Half-open ranges of row-major block numbers, covering ``0 .. M_y*M_x`` in order;
        ``a = len(result)`` (1 when the parents are equal).

    Examples
    --------
    >>> p1 = np.zeros((2, 4), bool); p1[0, 0] = p1[0, 3] = True
    >>> p2 = np.zeros((2, 4), bool); p2[1, 1] = p2[1, 2] = True
    >>> segments(p1, p2)
    [(0, 1), (1, 2)]
    """
    p1 = np.asarray(p1, dtype=bool)
    p2 = np.asarray(p2, dtype=bool)
    if p1.shape != p2.shape or p1.ndim != 2:
        raise ParameterError(
            f"p1 and p2 must be (H, W) masks of one shape, got {p1.shape}, {p2.shape}"
        )
    if a_max is not None and (int(a_max) != a_max or a_max < 1):
        raise ParameterError(f"a_max must be a whole number >= 1, got {a_max!r}")
    bmap, m = block_map(p1.shape, block)
    return _segment_bounds(p1.ravel(), p2.ravel(), bmap, m, a_max)


@dataclass
class OAXOutcome:
    """What one OAX produced.

    Attributes
    ----------
    a : int
        Number of segments (factors).
    segments : list of (start, stop)
        Block ranges of the factors.
    levels : ndarray of shape (f, a), int8
        The orthogonal array used.
    experiments : ndarray of shape (k, N), bool, or list
        The OA experiments evaluated (row 0 is parent 1), ``k <= f`` (fewer when an experiment
        reached fitness 0 and the OAX stopped early): flat row-major masks from
        :meth:`OAX.__call__`, the builder's objects from :meth:`OAX.cross`.
    y : ndarray of shape (k,), float64
        Their fitness.
    children : list of (child, float)
        D1 then D2 with their fitness (only D1 after an early stop).
    child_levels : list of ndarray of shape (a,), int8
    evaluations : int
        Fitness calls this OAX made.
    """

    a: int
    segments: list
    levels: np.ndarray
    experiments: np.ndarray
    y: np.ndarray
    children: list = field(default_factory=list)
    child_levels: list = field(default_factory=list)
    evaluations: int = 0


class OAX:
    """The OAX operator for one grid shape and block size, on flat row-major masks.

    Parameters
    ----------
    shape : (int, int)
        Grid shape (H, W).
    block : int
        Block side ``l`` (paper: 2).
    child2_flip : {"min_med", "max_med"}
        Factor D2 flips: the least effective (smallest MED; the text and the Ho-lab code), or
        the most effective (largest MED; reproduces the paper's Table 2).
    a_max : int, optional
        Cap on the number of factors (off by default, as in the paper).
    """

    def __init__(self, shape, block: int = 2, child2_flip: str = "min_med", a_max=None):
        if child2_flip not in CHILD2_FLIPS:
            raise ParameterError(
                f"child2_flip must be one of {', '.join(CHILD2_FLIPS)}, got {child2_flip!r}"
            )
        if a_max is not None and (isinstance(a_max, bool) or int(a_max) != a_max or a_max < 2):
            raise ParameterError(f"a_max must be a whole number >= 2, got {a_max!r}")
        self.shape = (int(shape[0]), int(shape[1]))
        self.block = int(block)
        self.bmap, self.n_blocks = block_map(self.shape, block)
        self.child2_flip = child2_flip
        self.a_max = None if a_max is None else int(a_max)

    def segments(self, p1: np.ndarray, p2: np.ndarray) -> list[tuple[int, int]]:
        """:func:`segments` on flat (N,) masks."""
        return _segment_bounds(p1, p2, self.bmap, self.n_blocks, self.a_max)

    def assemble(self, p1, p2, segs, levels) -> np.ndarray:
        """Masks taking segment j from parent ``levels[..., j]``.

        Parameters
        ----------
        p1, p2 : ndarray of shape (N,), bool
        segs : list of (start, stop)
        levels : ndarray of shape (k, a) or (a,), levels 1/2

        Returns
        -------
        ndarray of shape (k, N) or (N,), bool
        """
        starts = np.array([s for s, _ in segs], dtype=np.int64)
        seg_of_cell = np.searchsorted(starts, self.bmap, side="right") - 1
        lv = np.asarray(levels)
        return np.where(lv[..., seg_of_cell] == 1, p1, p2)

    def cross(
        self,
        p1: np.ndarray,
        p2: np.ndarray,
        build: Callable,
        y1: float | None = None,
        y2: float | None = None,
        *,
        parents: tuple | None = None,
        segs: list | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> OAXOutcome | None:
        """One OAX with a pluggable child builder: the one implementation of steps 2-4.

        Parameters
        ----------
        p1, p2 : ndarray of shape (N,), bool
            The parents' masks; the fitter one first (level 1, experiment 1).
        build : callable
            ``build(levels) -> (child, fitness)`` for a row of levels, shape (a,): the child
            taking segment j from parent ``levels[j]`` in any representation (a mask, an
            incrementally built TIN, ...) and its fitness (lower is better, >= 0).
        y1, y2 : float, optional
            Known parent fitness: experiment 1 and a child equal to parent 2 are then the
            ``parents`` themselves, not built.
        parents : (object, object), optional
            The parents in ``build``'s representation (default: ``p1``, ``p2``).
        segs : list of (start, stop), optional
            ``self.segments(p1, p2)``, when already known.
        stop : callable, optional
            Checked before each build; True abandons the OAX (returns None).

        Returns
        -------
        OAXOutcome or None
            With ``build``'s objects as experiments and children; None when the parents form
            fewer than two segments or ``stop`` ended it.
        """
        segs = self.segments(p1, p2) if segs is None else segs
        a = len(segs)
        if a < 2:
            return None
        q1, q2 = (p1, p2) if parents is None else parents
        L = orthogonal_array(a)
        f = len(L)
        y = np.empty(f)
        exps: list = []
        evals = 0
        for t in range(f):
            if t == 0 and y1 is not None:
                exps.append(q1)
                y[0] = y1
            else:
                if stop is not None and stop():
                    return None
                child, y[t] = build(L[t])
                exps.append(child)
                evals += 1
            if y[t] <= 0:  # a perfect experiment: nothing to analyse, it is the child
                return OAXOutcome(
                    a, segs, L, exps, y[: t + 1], [(exps[t], float(y[t]))], [L[t]], evals
                )
        S, med = main_effects(L, y)
        d1 = best_levels(S)
        d2 = d1.copy()
        k = pick_factor(med, "min" if self.child2_flip == "min_med" else "max")
        d2[k] = 3 - d2[k]
        children = []
        for d in (d1, d2):
            row = np.flatnonzero((L == d).all(axis=1))
            if len(row):  # an experiment already measured this child
                children.append((exps[row[0]], float(y[row[0]])))
            elif y2 is not None and (d == 2).all():
                children.append((q2, float(y2)))
            else:
                if stop is not None and stop():
                    return None
                child, yc = build(d)
                children.append((child, float(yc)))
                evals += 1
        return OAXOutcome(a, segs, L, exps, y, children, [d1, d2], evals)

    def __call__(
        self,
        p1: np.ndarray,
        p2: np.ndarray,
        evaluate: Callable[[np.ndarray], float],
        y1: float | None = None,
        y2: float | None = None,
    ) -> OAXOutcome | None:
        """Cross two parents given as masks; ``None`` when they form fewer than two segments.

        :meth:`cross` with the mask builder (:meth:`assemble` then ``evaluate``).

        Parameters
        ----------
        p1, p2 : ndarray of shape (N,), bool
            The parents; put the fitter one first (it is level 1 and experiment 1).
        evaluate : callable
            Fitness of a flat mask (lower is better, >= 0).
        y1, y2 : float, optional
            Known fitness of the parents (saves evaluating experiment 1 and a child equal to p2).
        """
        segs = self.segments(p1, p2)
        if len(segs) < 2:
            return None
        starts = np.array([s for s, _ in segs], dtype=np.int64)
        seg_of_cell = np.searchsorted(starts, self.bmap, side="right") - 1

        def build(levels):
            mask = np.where(np.asarray(levels)[seg_of_cell] == 1, p1, p2)
            return mask, float(evaluate(mask))

        out = self.cross(p1, p2, build, y1, y2, segs=segs)
        out.experiments = np.array(out.experiments, dtype=bool)
        return out


def crossover(
    p1,
    p2,
    fitness: Callable[[np.ndarray], float],
    *,
    block: int = 2,
    child2_flip: str = "min_med",
    a_max: int | None = None,
    y1: float | None = None,
    y2: float | None = None,
) -> OAXOutcome | None:
    """One OAX of two (H, W) parents; the masks in the outcome are flat (reshape to (H, W)).

    Parameters
    ----------
    p1, p2 : ndarray of shape (H, W), bool
        Parents with the same number of points; the fitter one first.
    fitness : callable
        ``fitness(mask)`` of an (H, W) bool mask, to be minimized, >= 0.
    block, child2_flip, a_max
        See :class:`OAX`.
    y1, y2 : float, optional
        Known parent fitness.

    Returns
    -------
    OAXOutcome or None
        None when the parents form a single segment (OAX is skipped).
    """
    p1 = np.asarray(p1, dtype=bool)
    p2 = np.asarray(p2, dtype=bool)
    if p1.shape != p2.shape or p1.ndim != 2:
        raise ParameterError("p1 and p2 must be (H, W) masks of one shape")
    op = OAX(p1.shape, block, child2_flip, a_max)
    shape = p1.shape
    return op(p1.ravel(), p2.ravel(), lambda m: fitness(m.reshape(shape)), y1, y2)
