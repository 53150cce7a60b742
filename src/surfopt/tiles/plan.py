"""The tiling plan: tiles that share their border rows and columns, and the shared segments.

The grid's rows are cut at ``0, t, 2t, ..., H-1`` (columns likewise), so tile (i, j) holds grid
rows ``rcut[i] .. rcut[i+1]`` *inclusive*: two neighbours share the row (or column) between
them. Each shared side of a tile is one *segment* (from one tile corner to the next); its
vertices are chosen once (:mod:`surfopt.tiles.borders`) and fixed in both tiles, so the two
triangulations meet edge to edge. The last tile of a row or column may be as narrow as one cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError

#: Bounds of the automatic tile size (cells per side).
MIN_AUTO_TILE, MAX_AUTO_TILE = 512, 4096
#: The automatic tile size spans about this many of the mesh's typical edge lengths.
EDGES_PER_TILE = 16
#: The tile size quoted when n is not known yet.
DEFAULT_TILE_SIZE = 1024


def auto_tile_size(n: int, n_points: int) -> int:
    """The tile size used when none is given: the power of two nearest to
    ``EDGES_PER_TILE * sqrt(n_points / n)`` (the typical edge length of an n-vertex mesh being
    ``sqrt(n_points / n)`` cells), within [512, 4096].

    Measured on 8192² fbm at n = 0.1 % (``benchmarks/bench_tiles.py``): tiles of 512 gave both
    a lower SSE and a shorter run than tiles of 1024 or 2048 (finer allocation by error, better
    load balance, TINs that fit the cache); much smaller tiles spend a growing share of the
    vertices on their borders.

    Examples
    --------
    >>> auto_tile_size(67109, 8192 * 8192), auto_tile_size(10_000, 10_000 * 10_000)
    (512, 2048)
    """
    edge = np.sqrt(max(1, int(n_points)) / max(1, int(n)))
    t = 2 ** int(np.round(np.log2(max(1.0, EDGES_PER_TILE * edge))))
    return int(np.clip(t, MIN_AUTO_TILE, MAX_AUTO_TILE))


def cuts(n: int, t: int) -> np.ndarray:
    """Grid indices where tiles meet along one axis of ``n`` points: ``0, t, 2t, ..., n-1``.

    Examples
    --------
    >>> cuts(10, 4).tolist()
    [0, 4, 8, 9]
    >>> cuts(9, 4).tolist()
    [0, 4, 8]
    """
    if t < 1:
        raise ParameterError(f"--tile-size must be at least 1 cell, got {t}")
    return np.append(np.arange(0, n - 1, t), n - 1).astype(np.int64)


@dataclass(frozen=True)
class Segment:
    """A shared tile side: grid points ``(row, c0..c1)`` (horizontal) or ``(r0..r1, col)``."""

    horizontal: bool
    at: int  # the row (horizontal) or column (vertical)
    lo: int  # first column (row) of the segment, inclusive
    hi: int  # last, inclusive

    def points(self, offsets: np.ndarray) -> np.ndarray:
        """(k, 2) global (row, col) of the points at ``offsets`` from ``lo``."""
        o = np.asarray(offsets, dtype=np.int64) + self.lo
        at = np.full_like(o, self.at)
        return np.c_[at, o] if self.horizontal else np.c_[o, at]


@dataclass(frozen=True)
class TilePlan:
    """Tiles of an (H, W) grid.

    Parameters
    ----------
    shape : (int, int)
    tile_size : int
        Cells per tile side (a tile has ``tile_size + 1`` grid points a side, the last ones may
        have fewer).
    """

    shape: tuple[int, int]
    tile_size: int

    def __post_init__(self):
        H, W = self.shape
        if H < 2 or W < 2:
            raise ParameterError(f"the grid must be at least 2x2 points, got {H}x{W}")
        if int(self.tile_size) != self.tile_size or self.tile_size < 1:
            raise ParameterError(f"--tile-size must be a whole number >= 1, got {self.tile_size}")

    @property
    def rcuts(self) -> np.ndarray:
        return cuts(self.shape[0], int(self.tile_size))

    @property
    def ccuts(self) -> np.ndarray:
        return cuts(self.shape[1], int(self.tile_size))

    @property
    def grid(self) -> tuple[int, int]:
        """(tile rows, tile columns)."""
        return len(self.rcuts) - 1, len(self.ccuts) - 1

    @property
    def n_tiles(self) -> int:
        a, b = self.grid
        return a * b

    def tiles(self) -> list[tuple[int, int]]:
        """Tile indices (i, j), row-major: the order everything is stitched in."""
        a, b = self.grid
        return [(i, j) for i in range(a) for j in range(b)]

    def window(self, i: int, j: int) -> tuple[int, int, int, int]:
        """Half-open ``(r0, r1, c0, c1)`` of tile (i, j), its shared borders included."""
        rc, cc = self.rcuts, self.ccuts
        return int(rc[i]), int(rc[i + 1]) + 1, int(cc[j]), int(cc[j + 1]) + 1

    def segments(self) -> list[Segment]:
        """Every shared segment, horizontal ones first, each once."""
        rc, cc = self.rcuts, self.ccuts
        a, b = self.grid
        out = [
            Segment(True, int(rc[i]), int(cc[j]), int(cc[j + 1]))
            for i in range(1, a)
            for j in range(b)
        ]
        out += [
            Segment(False, int(cc[j]), int(rc[i]), int(rc[i + 1]))
            for j in range(1, b)
            for i in range(a)
        ]
        return out

    def sides(self, i: int, j: int) -> list[Segment]:
        """The shared sides of tile (i, j) (0 to 4 segments)."""
        rc, cc = self.rcuts, self.ccuts
        a, b = self.grid
        out = []
        if i > 0:
            out.append(Segment(True, int(rc[i]), int(cc[j]), int(cc[j + 1])))
        if i < a - 1:
            out.append(Segment(True, int(rc[i + 1]), int(cc[j]), int(cc[j + 1])))
        if j > 0:
            out.append(Segment(False, int(cc[j]), int(rc[i]), int(rc[i + 1])))
        if j < b - 1:
            out.append(Segment(False, int(cc[j + 1]), int(rc[i]), int(rc[i + 1])))
        return out

    def line_mask(self, i: int, j: int) -> np.ndarray:
        """(h, w) bool of tile (i, j): True on its shared sides."""
        r0, r1, c0, c1 = self.window(i, j)
        m = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        for s in self.sides(i, j):
            if s.horizontal:
                m[s.at - r0, :] = True
            else:
                m[:, s.at - c0] = True
        return m


def allocate(curves, total: int, capacity) -> np.ndarray:
    """Split ``total`` extra vertices among tiles by equalising their marginal error.

    Parameters
    ----------
    curves : list of (k, e) pairs of 1-D arrays
        Tile t's estimated SSE ``e`` after ``k`` extra vertices (``k`` increasing from 0).
    total : int
        Extra vertices to hand out.
    capacity : array_like of shape (T,), int
        The most each tile can take (its free valid points).

    Returns
    -------
    ndarray of shape (T,), int64
        Extra vertices per tile; sums to ``total`` (when the capacities allow).

    Each curve is replaced by its lower convex hull, whose segments have falling slopes; the
    steepest segments across all tiles are taken first (ties: lower tile index), the last one
    in part. Beyond every curve's end, the rest goes by free capacity.
    """
    cap = np.asarray(capacity, dtype=np.int64)
    if total > cap.sum():
        raise ParameterError(f"n exceeds the {int(cap.sum())} free valid points of the tiles")
    segs = []  # (-slope, tile, order, dk)
    for t, (k, e) in enumerate(curves):
        k, e = _lower_hull(np.asarray(k, float), np.asarray(e, float), int(cap[t]))
        for q in range(len(k) - 1):
            dk = int(k[q + 1] - k[q])
            if dk > 0:
                segs.append((-(e[q] - e[q + 1]) / dk, t, q, dk))
    segs.sort()
    out = np.zeros(len(cap), dtype=np.int64)
    left = int(total)
    for _, t, _, dk in segs:
        if left <= 0:
            break
        take = min(dk, left, int(cap[t] - out[t]))
        out[t] += take
        left -= take
    while left > 0:  # past every curve: by remaining capacity, largest first
        room = cap - out
        share = np.floor(left * room / max(1, room.sum())).astype(np.int64)
        if share.sum() == 0:
            share[np.argmax(room)] = 1
        share = np.minimum(share, room)
        out += share
        left -= int(share.sum())
    return out


def _lower_hull(k, e, cap):
    """Lower convex hull of the points (k, e), clipped to k <= cap; e made non-increasing."""
    keep = k <= cap
    k, e = k[keep], np.minimum.accumulate(e[keep])
    hk, he = [], []
    for x, y in zip(k, e, strict=True):
        while len(hk) >= 2 and (he[-1] - he[-2]) * (x - hk[-2]) >= (y - he[-2]) * (hk[-1] - hk[-2]):
            hk.pop()
            he.pop()
        hk.append(x)
        he.append(y)
    return np.array(hk), np.array(he)
