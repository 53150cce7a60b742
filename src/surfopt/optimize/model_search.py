"""Local search under the richer model (DDT flips, least-squares heights), with local updates.

The in-loop exchanges of :mod:`surfopt.optimize.exchange` re-fit the whole model after every
trial (0.1-0.3 s on 10^5 points). Here a trial is a local edit of one mesh state
(:class:`ModelMesh`, kernels in :mod:`surfopt.engine._model`):

- *relocation* of one vertex to a trial position: only its star is re-rasterised, and its
  height is the exact least-squares optimum on the star with the neighbours' heights fixed
  (the SSE is quadratic in it: one pass gives the optimum); kept only if the star's SSE drops,
  then the star's edges are re-flipped (Dyn-Levin-Rippa, each flip judged exactly);
- *height sweeps*: Gauss-Seidel over the vertices (each the 1-D optimum on its star), and now
  and then the exact global least-squares solve, after which every edge is re-examined.

Every step lowers Eq. (1) of the state or leaves it, so the search never returns a worse mesh
than its start. With ``positions="grid"`` trial positions are the 8 neighbouring cells (then
those within 2 cells); with ``positions="free"`` (beyond the paper: the vertices leave the grid)
a pattern search over real positions, steps 1, 1/2, 1/4 and 1/8 grid units in 8 directions —
a coordinate-wise form of the optimal-Delaunay / least-squares vertex relocation of the meshing
literature, but judged by the exact Eq. (1) of the moved star. Boundary vertices (on the hull's
edge chain) and the problem's fixed points never move, so the hull, the vertex count and the
height-field property (every triangle counter-clockwise with positive area) are kept.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from ..engine import _model as K
from ..engine.ddt import adjacency
from ..exceptions import ParameterError

__all__ = ["ModelMesh", "model_search"]

#: Smallest twice-area a triangle may keep in free mode (grid units^2): no slivers that
#: rounding could fold.
MIN_AREA_FREE = 1e-3
FREE_STEPS = np.array([1.0, 0.5, 0.25, 0.125])
GRID_STEPS = np.array([1.0])
_D8 = np.array([(1, 0), (0, 1), (-1, 0), (0, -1), (1, 1), (-1, 1), (-1, -1), (1, -1)], float)
_R2 = np.array(
    [(dx, dy) for dx in range(-2, 3) for dy in range(-2, 3) if max(abs(dx), abs(dy)) == 2],
    float,
)


class ModelMesh:
    """A height-field mesh with real vertex positions, heights and SSE per triangle.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2), float
        (row, col); boundary vertices must be grid points.
    triangles : ndarray of shape (m, 3), int
        A planar triangulation of them (any orientation).
    vertices_z : ndarray of shape (n,), optional
        Heights (default: the grid's at the rounded positions).
    fixed : ndarray of shape (n,), bool, optional
        Vertices that never move (boundary vertices are always fixed).
    """

    def __init__(self, surface, vertices_rc, triangles, vertices_z=None, fixed=None):
        self.surface = surface
        v = np.asarray(vertices_rc, dtype=np.float64).reshape(-1, 2)
        n = len(v)
        self.y = v[:, 0].copy()
        self.x = v[:, 1].copy()
        tv = np.asarray(triangles, dtype=np.int64).reshape(-1, 3).copy()
        ar = (self.x[tv[:, 1]] - self.x[tv[:, 0]]) * (self.y[tv[:, 2]] - self.y[tv[:, 0]]) - (
            self.x[tv[:, 2]] - self.x[tv[:, 0]]
        ) * (self.y[tv[:, 1]] - self.y[tv[:, 0]])
        if (ar == 0).any():
            raise ParameterError("triangles: some have zero area")
        tv[ar < 0] = tv[ar < 0][:, [0, 2, 1]]
        self.tv = tv
        self.tn = adjacency(tv)
        self.vt = np.full(n, -1, dtype=np.int64)
        self.vt[tv.ravel()] = np.repeat(np.arange(len(tv)), 3)
        if (self.vt < 0).any():
            raise ParameterError("triangles: some vertices are in no triangle")
        hull_e = self.tn < 0
        # corners e+1 and e+2 of a hull edge e are boundary vertices
        bnd = np.zeros(n, bool)
        for e in range(3):
            bnd[tv[hull_e[:, e], (e + 1) % 3]] = True
            bnd[tv[hull_e[:, e], (e + 2) % 3]] = True
        br, bc = self.y[bnd], self.x[bnd]
        if (br != np.round(br)).any() or (bc != np.round(bc)).any():
            raise ParameterError("vertices_rc: boundary vertices must be grid points")
        self.boundary = bnd
        self.bmap = np.zeros(surface.shape, np.uint8)
        self.bmap[br.astype(np.int64), bc.astype(np.int64)] = 1
        self.vterm = (
            bnd & surface.valid[np.rint(self.y).astype(np.int64), np.rint(self.x).astype(np.int64)]
        )
        self.movable = ~bnd if fixed is None else ~bnd & ~np.asarray(fixed, bool)
        if vertices_z is None:
            vz = surface.z[np.rint(self.y).astype(np.int64), np.rint(self.x).astype(np.int64)]
        else:
            vz = vertices_z
        self.h = np.asarray(vz, dtype=np.float64).copy()
        self.t_sse = np.empty(len(tv))
        self.remeasure()
        m = len(tv)
        self._st = np.empty(max(64, n), np.int64)
        self._stack = np.empty(3 * m + 8, np.int64)
        self._in = np.zeros(3 * m, np.uint8)

    # ------------------------------------------------------------------ figures
    def remeasure(self) -> int:
        """Re-rasterise every triangle; returns the points they own."""
        s = self.surface
        return int(
            K.all_sse(s.z, s.valid, self.bmap, self.x, self.y, self.h, self.tv, self.tn, self.t_sse)
        )

    def vertex_sse(self) -> float:
        r = np.rint(self.y[self.vterm]).astype(np.int64)
        c = np.rint(self.x[self.vterm]).astype(np.int64)
        d = self.surface.z[r, c] - self.h[self.vterm]
        return float(d @ d)

    def sse(self) -> float:
        """Eq. (1) of the current mesh."""
        return float(self.t_sse.sum()) + self.vertex_sse()

    def vertices_rc(self) -> np.ndarray:
        """(n, 2) float64 (row, col)."""
        return np.c_[self.y, self.x]

    def triangles(self) -> np.ndarray:
        return self.tv.copy()

    # ------------------------------------------------------------------ global steps
    def solve_heights(self) -> bool:
        """Exact least-squares heights for the current positions and triangulation; kept
        only if Eq. (1) does not rise (rounding). Returns whether they were kept."""
        s = self.surface
        m, n = len(self.tv), len(self.h)
        Gt = np.empty((m, 3, 3))
        bt = np.empty((m, 3))
        K.blocks(s.z, s.valid, self.bmap, self.x, self.y, self.tv, self.tn, Gt, bt)
        vt = self.vterm
        idx = np.flatnonzero(vt)
        rows = np.concatenate([np.repeat(self.tv, 3, axis=1).ravel(), idx, np.arange(n)])
        cols = np.concatenate([np.tile(self.tv, (1, 3)).ravel(), idx, np.arange(n)])
        # a tiny pull towards the current heights keeps a vertex owning no point determined
        reg = 1e-9 * max(1.0, float(np.abs(Gt).max(initial=0.0)))
        data = np.concatenate([Gt.ravel(), np.ones(len(idx)), np.full(n, reg)])
        G = sp.csc_matrix((data, (rows, cols)), shape=(n, n))
        b = np.bincount(self.tv.ravel(), weights=bt.ravel(), minlength=n) + reg * self.h
        zr = np.rint(self.y[idx]).astype(np.int64)
        zc = np.rint(self.x[idx]).astype(np.int64)
        np.add.at(b, idx, s.z[zr, zc])
        h = spsolve(G, b)
        if not np.isfinite(h).all():
            return False
        before, old, old_t = self.sse(), self.h, self.t_sse.copy()
        self.h = np.asarray(h, np.float64)
        self.remeasure()
        if self.sse() > before:
            self.h, self.t_sse = old, old_t
            return False
        return True

    def flip_all(self, min_area=0.0) -> int:
        """Dyn-Levin-Rippa flips over every interior edge until none helps."""
        s = self.surface
        codes = np.flatnonzero(self.tn.ravel() >= 0)
        self._in[:] = 0
        self._in[codes] = 1
        self._stack[: len(codes)] = codes
        floor = 1e-12 * self.sse() + 1e-300
        return int(
            K.lop(s.z, s.valid, self.bmap, self.x, self.y, self.h, self.tv, self.tn, self.vt,
                  self.t_sse, self._stack, len(codes), self._in, floor, min_area, 50 * len(self.tv))
        )  # fmt: skip

    def sweep_heights(self, order=None) -> float:
        s = self.surface
        order = np.arange(len(self.h)) if order is None else np.asarray(order, np.int64)
        return float(
            K.height_sweep(s.z, s.valid, self.bmap, self.x, self.y, self.h, self.tv, self.tn,
                           self.vt, self.t_sse, order, self._st, self.vterm)
        )  # fmt: skip

    def relocate(self, order, steps, dirs, *, lsq=True, integer=False, flip=True,
                 max_trials=1 << 62, min_area=0.0):  # fmt: skip
        """One pass of :func:`surfopt.engine._model.relocate`; returns
        ``(trials, kept, flips, done)``."""
        s = self.surface
        tol = 1e-12 * self.sse() + 1e-300
        dirs = np.asarray(dirs, float)
        self._in[:] = 0  # a capped flip_all may have left edges marked
        return K.relocate(
            s.z, s.valid, self.bmap, self.movable, self.x, self.y, self.h, self.tv, self.tn,
            self.vt, self.t_sse, np.asarray(order, np.int64), np.asarray(steps, float),
            dirs[:, 0].copy(), dirs[:, 1].copy(), lsq, integer, flip, int(max_trials),
            float(min_area), tol, self._st, self._stack, self._in,
        )  # fmt: skip


def model_search(surface, vertices_rc, triangles, vertices_z=None, *, positions="grid",
                 heights="lsq", triangulation="ddt", fixed=None, seconds=5.0,
                 max_trials=None, rng=None, progress=None):  # fmt: skip
    """Relocation + flips + heights under the model, local updates only, for a budget.

    Parameters
    ----------
    surface : GridSurface
    vertices_rc : ndarray of shape (n, 2)
        Start (row, col); grid points unless ``positions="free"`` continues a free mesh.
    triangles : ndarray of shape (m, 3), int
    vertices_z : ndarray of shape (n,), optional
        Start heights (default: the grid's).
    positions : {"grid", "free"}
    heights : {"grid", "lsq"}
        ``"grid"`` only with ``positions="grid"``.
    triangulation : {"ddt", "delaunay"}
        Flips after kept moves only with ``"ddt"`` (with ``"delaunay"`` the moves keep the
        triangulation's combinatorics, which is then no longer Delaunay).
    fixed : ndarray of shape (n,), bool, optional
        Vertices that must not move.
    seconds : float or None
        Time budget (None: until a pass keeps nothing, or ``max_trials``).
    max_trials : int, optional
        Trial budget (one trial = one star evaluation); makes the result clock-free.
    rng : numpy.random.Generator, optional
        Order of the vertices in each pass.

    Returns
    -------
    vertices_rc : ndarray of shape (n, 2), float64 (int64 with ``positions="grid"``)
    triangles : ndarray of shape (m, 3), int64
    vertices_z : ndarray of shape (n,), float64, or None (grid heights)
    sse : float
    stats : dict
        ``trials``, ``kept``, ``flips``, ``passes``, ``seconds``, ``trials_per_second``.
    """
    if positions not in ("grid", "free"):
        raise ParameterError(f"positions: must be grid or free, got {positions!r}")
    if positions == "free" and heights != "lsq":
        raise ParameterError("positions=free needs heights=lsq (no grid height off the grid)")
    rng = np.random.default_rng(0) if rng is None else rng
    mm = ModelMesh(surface, vertices_rc, triangles, vertices_z, fixed)
    lsq = heights == "lsq"
    flip = triangulation == "ddt"
    free = positions == "free"
    t0 = time.perf_counter()
    stats = {"trials": 0, "kept": 0, "flips": 0, "passes": 0, "start_sse": mm.sse()}
    if lsq:
        mm.solve_heights()
    if flip:
        stats["flips"] += mm.flip_all()
    ids = np.flatnonzero(mm.movable)
    phases = [(FREE_STEPS, _D8)] if free else [(GRID_STEPS, _D8), (GRID_STEPS, _R2)]
    min_area = MIN_AREA_FREE if free else 0.0
    left = max_trials

    def out_of_budget():
        if seconds is not None and time.perf_counter() - t0 >= seconds:
            return True
        return left is not None and left <= 0

    chunk = 20_000
    phase = 0
    quiet = 0  # consecutive passes that kept nothing
    while len(ids) and not out_of_budget():
        steps, dirs = phases[phase]
        order = rng.permutation(ids)
        kept_pass = 0
        start = 0
        while start < len(order) and not out_of_budget():
            cap = chunk if left is None else min(chunk, left)
            tr, kept, fl, done = mm.relocate(
                order[start:], steps, dirs, lsq=lsq, integer=not free, flip=flip,
                max_trials=cap, min_area=min_area,
            )  # fmt: skip
            start += done
            stats["trials"] += tr
            stats["kept"] += kept
            stats["flips"] += fl
            kept_pass += kept
            if left is not None:
                left -= tr
        stats["passes"] += 1
        if lsq and not out_of_budget():
            mm.solve_heights()
            if flip:
                stats["flips"] += mm.flip_all(min_area)
        if progress is not None:
            progress(None, f"model search: SSE {mm.sse():.6g}, {stats['kept']} moves kept")
        if kept_pass == 0:
            quiet += 1
            phase = (phase + 1) % len(phases)
            if quiet >= len(phases):
                break
        else:
            quiet = 0
    stats["seconds"] = time.perf_counter() - t0
    stats["trials_per_second"] = stats["trials"] / max(stats["seconds"], 1e-9)
    v = mm.vertices_rc()
    if not free:
        v = np.rint(v).astype(np.int64)
    h = mm.h.copy() if lsq else None
    return v, mm.triangles(), h, mm.sse(), stats
