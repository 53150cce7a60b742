"""One tile: its samples meshed within the level's error bound, then optimized, then encoded.

1. **Edges.** Each of the four edges is a profile of samples both neighbours hold. Its vertices
   are chosen from the profile alone, by splitting each valid run at its worst sample until
   every sample is within the bound of the polyline (1-D greedy insertion with a threshold),
   so the two tiles choose the same vertices without talking to each other. The other edge
   samples can hold no vertex: the optimizer sees them as no data (both tiles interpolate them
   along the polyline).
2. **Greedy to the bound.** Greedy insertion of the worst sample (:func:`run_greedy` with
   ``max_error``) from the edge vertices and the hull of the valid samples. Faces that cover a
   no-data sample are dropped; valid samples they leave bare get vertices (the void's rim) and
   greedy runs again, until every valid sample lies on a kept face within the bound.
3. **Optimize at that count.** The chosen method (``ega`` by default) looks for a lower-SSE set
   of the same size with the same fixed points. Its set is kept only when it is within the
   bound and covers every valid sample; otherwise the greedy repair of step 2 is applied to it
   and the surplus vertices are taken out again, least important first, as long as the bound
   holds. Whatever is written has greedy's count (or fewer) and meets the bound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..export import tms as scheme
from ..grid import GridSurface
from .quantized import TileMesh, encode_tile
from .sample import Crop, sample_tile

#: Rounds of "add the bare rim, greedy again" before bare samples are given up as no data.
MAX_REPAIRS = 8
DEBUG = False


@dataclass
class TileTask:
    """Everything a worker needs for tile ``level/x/y`` (pickles small: a crop, not the DEM)."""

    level: int
    x: int
    y: int
    crop: Crop | None
    transform: tuple
    crs_wkt: str
    bounds: tuple
    bound: float  # the L-infinity bound on the sample grid, metres (quantization allowed for)
    h_range: tuple
    method: str = "ega"
    seed: int | None = 0
    time_limit: float | None = 1.0
    gzip: bool = False
    options: dict = field(default_factory=dict)

    def describe(self) -> str:
        return f"terrain tile {self.level}/{self.x}/{self.y}"


@dataclass
class TileOutcome:
    """What a worker returns for one tile."""

    level: int
    x: int
    y: int
    data: bytes
    stats: dict


def build_tile(task: TileTask) -> TileOutcome:
    """Sample, mesh, optimize and encode one tile (runs in a worker)."""
    t0 = time.perf_counter()
    z, valid = sample_tile(
        task.crop, task.transform, task.crs_wkt, task.level, task.x, task.y, task.bounds
    )
    mesh, stats = mesh_within(z, valid, task.bound, task.method, task.seed, task.time_limit)
    data = encode_tile(task.level, task.x, task.y, mesh, task.h_range)
    if task.gzip:
        import gzip

        data = gzip.compress(data, compresslevel=6, mtime=0)
    stats["seconds"] = time.perf_counter() - t0
    stats["bytes"] = len(data)
    return TileOutcome(task.level, task.x, task.y, data, stats)


def edge_vertices(z: np.ndarray, valid: np.ndarray, bound: float) -> np.ndarray:
    """Offsets of a profile's vertices: every valid run's ends, then each span split at its
    worst sample until all its samples are within ``bound`` of the chord (sorted)."""
    out = []
    p = np.flatnonzero(valid)
    if not len(p):
        return np.zeros(0, np.int64)
    runs = np.split(p, np.flatnonzero(np.diff(p) > 1) + 1)
    for run in runs:
        out += [run[0], run[-1]]
        stack = [(run[0], run[-1])]
        while stack:
            a, b = stack.pop()
            if b - a < 2:
                continue
            i = np.arange(a + 1, b)
            d = np.abs(z[i] - (z[a] + (i - a) / (b - a) * (z[b] - z[a])))
            w = int(np.argmax(d))
            if d[w] > bound:
                m = int(i[w])
                out.append(m)
                stack += [(a, m), (m, b)]
    return np.unique(np.array(out, dtype=np.int64))


def _edges(z, valid, bound):
    """(edge sample mask, edge vertex mask) of a tile's sample grid."""
    n1 = z.shape[0]
    on_edge = np.zeros_like(valid)
    on_edge[[0, -1], :] = True
    on_edge[:, [0, -1]] = True
    vert = np.zeros_like(valid)
    for sl in ((0, slice(None)), (n1 - 1, slice(None)), (slice(None), 0), (slice(None), n1 - 1)):
        idx = np.arange(n1)[edge_vertices(z[sl], valid[sl], bound)]
        m = vert[sl]
        m[idx] = True
        vert[sl] = m
    return on_edge, vert


def _judge(surface_true, v, tris, bound):
    """(ok, keep, bare, evaluation) of a triangulation against the true samples: faces over
    no data dropped, bare valid samples found, the bound checked on the kept faces."""
    from ..evaluation.eq1 import evaluate
    from ..mesh import faces_to_keep

    keep = faces_to_keep(surface_true, v, tris, max_nodata=0.0)
    kept = tris[keep]
    ev = evaluate(surface_true, v, kept, error_map=True)
    bare = surface_true.valid & ~np.isfinite(ev.error_map)  # on no kept face
    ok = not bare.any() and ev.max_error <= bound
    return ok, keep, bare, ev


def _greedy_to_bound(surf_opt, surface_true, fixed, bound, on_edge):
    """Step 2: greedy to ``bound``, repaired until every valid sample is on a kept face.

    Returns (v, tris, keep, evaluation, fixed, given_up) where ``given_up`` counts valid
    samples no face can reach (they are left out, as no data)."""
    from ..engine import Tin

    n_all = int(surf_opt.valid.sum())
    for _ in range(MAX_REPAIRS + 1):
        # The TIN's own triangulation is the one greedy measured: re-triangulating the same
        # points breaks the grid's many cocircular ties another way, which can double the error.
        tin = Tin(surf_opt, fixed, capacity=n_all, variant="max_error")
        tin.run(n_all, bound)
        v, tris = tin.vertices_rc(), tin.triangles()
        ok, keep, bare, ev = _judge(surface_true, v, tris, bound)
        if ok:
            return v, tris, keep, ev, fixed, 0
        if ev.max_error > bound:  # ties re-triangulated past the bound: insert from here
            fixed = v
        rim = bare & ~on_edge & _near_void(surface_true.valid)
        if not rim.any():
            rim = bare & ~on_edge
        if not rim.any():
            break
        fixed = np.unique(np.r_[fixed, np.argwhere(rim)], axis=0)
    return v, tris, keep, ev, fixed, int(bare.sum())


def _near_void(valid):
    """Samples with a no-data sample among their 8 neighbours."""
    pad = np.pad(~valid, 1, constant_values=False)
    out = np.zeros_like(valid)
    H, W = valid.shape
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            out |= pad[di : di + H, dj : dj + W]
    return out & valid


def _importance(z, v, tris):
    """How far each vertex is from the mean of its neighbours' heights (small: removable)."""
    n = len(v)
    h = z[v[:, 0], v[:, 1]]
    total, count = np.zeros(n), np.zeros(n)
    for a, b in ((0, 1), (1, 2), (2, 0)):  # each face edge, both ways
        np.add.at(total, tris[:, a], h[tris[:, b]])
        np.add.at(count, tris[:, a], 1)
        np.add.at(total, tris[:, b], h[tris[:, a]])
        np.add.at(count, tris[:, b], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, np.abs(h - total / np.maximum(count, 1)), np.inf)


def mesh_within(z, valid, bound, method="ega", seed=0, time_limit=1.0):
    """Mesh a tile's samples within ``bound`` (steps 1-3 of the module docstring).

    Parameters
    ----------
    z : ndarray of shape (CELLS + 1, CELLS + 1), float64
        NaN where there is no data.
    valid : ndarray of the same shape, bool
    bound : float
        Largest vertical error allowed at any valid sample, metres.
    method : str
        ``"greedy"`` stops after step 2.

    Returns
    -------
    mesh : TileMesh
    stats : dict
        ``vertices``, ``faces``, ``sse``, ``max_error``, ``greedy_vertices``, ``greedy_sse``,
        ``optimized`` (whether the optimizer's set was kept), ``given_up``.
    """
    from ..optimize.problem import hull_points

    on_edge, evert = _edges(z, valid, bound)
    opt_valid = (valid & ~on_edge) | evert
    stats = {"vertices": 0, "faces": 0, "sse": 0.0, "max_error": 0.0, "greedy_vertices": 0,
             "greedy_sse": 0.0, "optimized": False, "given_up": 0,
             "valid_samples": int(valid.sum())}  # fmt: skip
    ev_rc = np.argwhere(evert)
    empty = TileMesh(ev_rc[:, 0], ev_rc[:, 1], z[evert], np.zeros((0, 3), np.int64))
    stats["vertices"] = len(ev_rc)
    hull = hull_points(opt_valid) if opt_valid.sum() >= 3 else np.zeros((0, 2), np.int64)
    if len(hull) < 3 or _collinear(hull):
        return empty, stats
    fixed = np.unique(np.r_[ev_rc, hull], axis=0)
    surf_opt = GridSurface(np.where(opt_valid, z, np.nan), opt_valid)
    surface_true = GridSurface(np.where(valid, z, np.nan), valid.copy())
    v, tris, keep, ev, fixed, given_up = _greedy_to_bound(
        surf_opt, surface_true, fixed, bound, on_edge
    )
    stats.update(greedy_vertices=len(v), greedy_sse=float(ev.sse), given_up=given_up)
    best = (v, tris, keep, ev)
    if method != "greedy" and len(v) > len(fixed) and given_up == 0:
        cand = _optimized(
            surf_opt, surface_true, v, fixed, bound, on_edge, method, seed, time_limit
        )
        if cand is not None and cand[3].sse < ev.sse:
            best = cand
            stats["optimized"] = True
    v, tris, keep, ev = best
    kept = tris[keep]
    # every edge vertex stays, used or not: the neighbour's faces may use it
    extra = evert.copy()
    extra[v[:, 0], v[:, 1]] = False
    xv = np.argwhere(extra)
    allv = np.r_[v, xv]
    mesh = TileMesh(allv[:, 0], allv[:, 1], z[allv[:, 0], allv[:, 1]], kept)
    stats.update(vertices=len(allv), faces=len(kept), sse=float(ev.sse),
                 max_error=float(ev.max_error))  # fmt: skip
    return mesh, stats


def _optimized(surf_opt, surface_true, v_greedy, fixed, bound, on_edge, method, seed, time_limit):
    """Step 3: a set of the method's, repaired to the bound, of at most greedy's count (or
    None).

    The method optimizes SSE, not the largest error, so its set usually breaks the bound at a
    few samples; greedy insertion from it repairs that with a few more vertices. The method is
    therefore run at greedy's count less that surplus (a quarter more, to be safe), and the
    repaired set is kept when it is no larger than greedy's.
    """
    from ..optimize import optimize

    n_g = len(v_greedy)
    n = n_g
    for _ in range(3):
        res = optimize(surf_opt, n, method=method, seed=seed, fixed=fixed, time_limit=time_limit)
        v = np.asarray(res.vertices_rc, dtype=np.int64)
        tris = np.asarray(res.triangles, dtype=np.int64)
        if len(np.unique(tris)) == len(v):  # the set's own triangulation uses every vertex
            ok, keep, _, ev = _judge(surface_true, v, tris, bound)
            if ok:
                return v, tris, keep, ev
        cur = _greedy_to_bound(surf_opt, surface_true, v, bound, on_edge)
        if cur[5]:
            return None
        if len(cur[0]) <= n_g:
            return cur[:4]
        surplus = len(cur[0]) - n
        n = n_g - int(np.ceil(1.25 * surplus)) - (n_g - n) // 4
        if n <= len(fixed):
            return None
    return None


def _tin(surface, points):
    from ..engine import Tin

    return Tin(surface, points)


def _collinear(pts) -> bool:
    d = pts[1:] - pts[0]
    return bool(np.all(d[:, 0] * d[0, 1] - d[:, 1] * d[0, 0] == 0))


def tile_bound(level: int, h_range) -> float:
    """The bound a tile's samples are meshed to: the level's geometric error less half a
    height quantum (quantized vertex heights move by at most that)."""
    lo, hi = h_range
    return scheme.level_error(level) - 0.5 * (hi - lo) / 32767.0 * (1 + 1e-9)
