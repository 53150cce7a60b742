"""Tiled meshing of one raster: survey the tiles, choose the shared borders, allocate n by
error, mesh every tile with its borders fixed, stitch.

Memory: a worker holds one tile window and its TIN, about ``TILE_BYTES_PER_POINT * (t + 1)**2
+ TIN_FIXED_BYTES`` bytes for tile size ``t``; the parent holds the shared border lines
(``2 H W / t`` points, a few MB even at 16384²), a small record per tile and the results
(O(n)). :func:`heap_bound` is that sum for a serial run; with ``w`` workers the peak RSS is
about ``P0 * (w + 1) + w * TILE_BYTES_PER_POINT * (t + 1)**2 + N_BYTES_PER_VERTEX * n``, ``P0``
being one Python process with numpy and the compiled engine loaded (~0.15-0.25 GB). Nothing in
it grows with ``H W`` except the border lines, which shrink as the tiles grow.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..exceptions import ParameterError
from ..optimize.budget import Deadline
from . import borders
from .errors import ErrorSample
from .errors import merge as merge_errors
from .executor import TileExecutor
from .plan import TilePlan, allocate, auto_tile_size
from .source import RasterSource
from .work import MeshTask, SurveyTask, mesh_tile, survey_tile

#: Border vertices per border grid point, times sqrt(n / valid points): about the rate at which
#: an untiled mesh's edges cross a line (its typical edge length is sqrt(valid / n)).
LINE_DENSITY = 1.0
#: Bytes a worker needs per tile grid point (window, masks, the TIN's vertex map, evaluation
#: with its error map, whose |error| sample the report's percentiles come from).
TILE_BYTES_PER_POINT = 64
#: Bytes of a worker's TIN that do not grow with the tile: the engine's memo of cocircular
#: cell decisions (2048 entries of 128 B) and its cell scratch.
TIN_FIXED_BYTES = 300_000
#: Bytes the parent needs per output vertex (vertices, ~2 triangles each, keys, the mesh file).
N_BYTES_PER_VERTEX = 400
#: Bytes the parent needs per grid point of the shared border lines (heights, masks, scratch).
LINE_BYTES_PER_POINT = 24
#: Bytes of the parent's record of one tile (survey curve, hull, fixed points, task).
TILE_RECORD_BYTES = 4096
#: Seconds kept from the cap for stitching, writing and the last tiles' evaluation:
#: ``RESERVE_SECONDS + RESERVE_FRACTION * cap + RESERVE_PER_VERTEX * n``, at most a quarter of
#: the cap (8192², n = 67 109, a 60-s cap: 6.7 s; measured ~1.2 s for the writing, the rest is
#: a margin for a loaded machine and the interpreter's start, which precedes the clock).
RESERVE_SECONDS = 2.0
RESERVE_FRACTION = 0.05
RESERVE_PER_VERTEX = 25e-6
#: A tile's time limit is never below this (its search then returns its greedy seed).
MIN_TILE_SECONDS = 0.01


class TimeShares:
    """Each tile's time limit, set when the tile starts (``TileExecutor.submit(prepare=)``).

    Tile ``k`` gets the seconds left to ``deadline`` on every slot, less what the tiles in
    flight are still allowed, times its share of the work not started yet (``work[k] /
    sum(work[k:])``, the work being its vertex count), and never more than the time to the
    deadline, so that every tile that keeps its limit ends by the deadline. Set at start time, the shares absorb
    what the estimate misses (reading windows, evaluation, tiles that stall early, a busy
    machine): a tile that ends early leaves its time to the later ones.

    Parameters
    ----------
    deadline : float
        ``time.perf_counter()`` by which the last tile should end.
    work : sequence of float
        Expected work of each task, in task order.
    slots : int
        Tiles that run at once.
    key : str
        The optimizer option that takes the limit (``time_limit``, or ega's
        ``default_time_limit``, which keeps its stall rule).
    """

    def __init__(self, deadline: float, work, slots: int, key: str = "time_limit"):
        self.deadline, self.slots, self.key = float(deadline), max(1, int(slots)), key
        w = np.maximum(np.asarray(work, dtype=np.float64), 1.0)
        self.rest = np.cumsum(w[::-1])[::-1]  # rest[k] = sum(work[k:])
        self.work = w
        self.ends: dict[int, float] = {}
        self.limits: list[float] = []

    def __call__(self, k: int, task):
        now = time.perf_counter()
        if self.slots == 1:
            self.ends.clear()  # serial: the previous tile is done
        running = sum(e - now for e in self.ends.values() if e > now)
        capacity = max(0.0, (self.deadline - now) * self.slots - running)
        # one slot ends by the deadline too, whatever the tile's share of the rest
        share = min(self.deadline - now, capacity * self.work[k] / self.rest[k])
        limit = max(MIN_TILE_SECONDS, share)
        self.ends[k] = now + limit
        self.limits.append(limit)
        run = {kk: v for kk, v in task.run.items() if kk != "time_limit"}
        run[self.key] = limit
        return replace(task, run=run)


def heap_bound(shape, tile_size: int, n: int) -> int:
    """Heap bytes a serial tiled run of an (H, W) raster needs at most (see the module notes).

    Examples
    --------
    >>> heap_bound((16384, 16384), 2048, 134218) / 1e6  # MB
    328.452032
    """
    plan = TilePlan(tuple(shape), int(tile_size))
    H, W = plan.shape
    a, b = plan.grid
    line_points = (a - 1) * W + (b - 1) * H
    t1 = min(int(tile_size), max(H, W)) + 1
    return int(
        TILE_BYTES_PER_POINT * t1 * t1
        + TIN_FIXED_BYTES
        + N_BYTES_PER_VERTEX * int(n)
        + LINE_BYTES_PER_POINT * line_points
        + TILE_RECORD_BYTES * plan.n_tiles
    )


@dataclass
class TiledMesh:
    """The stitched mesh of a tiled run.

    Attributes
    ----------
    vertices_rc : ndarray of shape (n, 2), int64
        Global (row, col), row-major sorted.
    vertices_z : ndarray of shape (n,), float64
    triangles : ndarray of shape (m, 3), int64
        Counter-clockwise in (col, row); tile by tile, in tile order.
    keep : ndarray of shape (m,), bool
        Faces to export.
    tile_of : ndarray of shape (m,), int32
        Index (in ``plan.tiles()`` order) of each triangle's tile.
    sse, max_error : float
        Eq. (1) over every valid grid point, and the largest abs error.
    valid_points, uncovered : int
    plan : TilePlan
    tiles : list of dict
        Per tile: ``tile``, ``window``, ``n_vertices``, ``sse``, ``seconds``.
    """

    vertices_rc: np.ndarray
    vertices_z: np.ndarray
    triangles: np.ndarray
    keep: np.ndarray
    tile_of: np.ndarray
    sse: float
    max_error: float
    valid_points: int
    uncovered: int
    plan: TilePlan
    tiles: list = field(default_factory=list)
    border_vertices: int = 0
    border_sse: float = 0.0
    evaluations: int = 0
    seconds: float = 0.0
    #: How the deadline was shared (the report's ``time_budget``), None without one.
    time_budget: dict | None = None
    #: ``mean_abs_error``, ``abs_error_p95``, ``abs_error_p99`` (:mod:`surfopt.tiles.errors`).
    error_stats: dict = field(default_factory=dict)
    #: Each tile's reason to stop (its optimizer's ``stopped_by``), in tile order.
    stopped_by: list = field(default_factory=list)


def read_segment_profiles(source: RasterSource, plan: TilePlan):
    """Profiles (z, valid) of every shared segment, in ``plan.segments()`` order, and the
    number of valid grid points on the shared lines (each counted once)."""
    H, W = source.shape
    segs = plan.segments()
    rows = sorted({s.at for s in segs if s.horizontal})
    cols = sorted({s.at for s in segs if not s.horizontal})
    lines = {}
    n_valid = 0
    for r in rows:
        z, v = source.read((r, r + 1, 0, W))
        lines[(True, r)] = (z[0], v[0])
        n_valid += int(v.sum())
    cut_rows = np.zeros(H, dtype=bool)
    cut_rows[rows] = True
    for c in cols:
        z, v = source.read((0, H, c, c + 1))
        lines[(False, c)] = (z[:, 0], v[:, 0])
        n_valid += int((v[:, 0] & ~cut_rows).sum())
    profiles = []
    for s in segs:
        z, v = lines[(s.horizontal, s.at)]
        profiles.append((z[s.lo : s.hi + 1], v[s.lo : s.hi + 1]))
    return profiles, n_valid


def mesh_tiled(
    source: RasterSource,
    n: int,
    *,
    tile_size: int | None = None,
    method: str = "greedy",
    seed: int | None = 0,
    executor: TileExecutor | None = None,
    progress=None,
    cuts: dict | None = None,
    deadline: Deadline | None = None,
    **run,
) -> TiledMesh:
    """Mesh ``source`` tile by tile into one triangulation of exactly ``n`` vertices.

    Parameters
    ----------
    source : RasterSource
    n : int or callable
        Vertices in total (shared border vertices counted once), or ``n(valid_points)`` (for a
        fraction of the valid points, counted by the survey).
    tile_size : int, optional
        Cells per tile side (default: :func:`~surfopt.tiles.plan.auto_tile_size`).
    method, seed, **run
        As for :func:`surfopt.optimize.optimize`, per tile (each tile's seed is derived from
        ``seed`` and its index). Without a ``deadline`` every tile runs to its own budget (only
        ``max_evaluations``: the mesh is a function of the seed).
    executor : TileExecutor, optional
        Default: this process only.
    progress : callable, optional
        ``progress(fraction, message)``; messages say how many tiles.
    cuts : dict, optional
        Face cuts, the keywords ``max_nodata`` and ``max_depth_jump`` of
        :func:`surfopt.mesh.faces_to_keep` (each tile cuts its own faces: ``keep``).
    deadline : Deadline, optional
        The conversion's clock (:func:`surfopt.workflows.deadline.conversion_deadline`): the
        tiles share what is left of it, less a reserve for stitching and writing, each getting
        its share when it starts (:class:`TimeShares`), under the keyword the deadline names.

    Returns
    -------
    TiledMesh
    """
    t0 = time.perf_counter()
    count_of = n if callable(n) else None
    n = int(count_of(source.n_points)) if count_of is not None else int(n)  # a first guess
    if tile_size is None:
        tile_size = auto_tile_size(n, source.n_points)
    plan = TilePlan(tuple(source.shape), int(tile_size))
    ex = executor if executor is not None else TileExecutor(workers=1)
    if ex.kind == "dask" and source.path is not None:
        seen = ex.client.run(os.path.isfile, source.path)
        blind = sorted(w for w, ok in seen.items() if not ok)
        if blind:
            raise ParameterError(
                f"--scheduler: worker(s) {', '.join(blind)} cannot see {source.path}; the "
                "cluster needs the input on a filesystem mounted at the same path"
            )
    ids = plan.tiles()
    T = len(ids)
    area = np.array(
        [np.prod(np.subtract(plan.window(*ij)[1::2], plan.window(*ij)[::2])) for ij in ids], float
    )
    pending = ex.submit(
        survey_tile,
        [
            SurveyTask(source.for_window(plan.window(*ij)), plan, ij, n * a / area.sum())
            for ij, a in zip(ids, area, strict=True)
        ],
        label="surveying",
    )
    if pending.futures is not None:  # the border lines are read while the workers survey
        profiles, line_valid = read_segment_profiles(source, plan)
    surveys = pending.collect(_sub(progress, 0.0, 0.15))
    if pending.futures is None:
        profiles, line_valid = read_segment_profiles(source, plan)
    del pending  # its tasks (crops of an in-memory raster) are no longer needed
    valid_points = int(sum(s.free_valid for s in surveys)) + line_valid
    if count_of is not None:
        n = int(count_of(valid_points))
    if n < 3 or n > valid_points:
        raise ParameterError(f"n = {n} must be in [3, {valid_points}] (the valid points)")
    segs = plan.segments()
    line_len = sum(len(z) for z, _ in profiles)
    border_count = int(round(LINE_DENSITY * line_len * np.sqrt(n / valid_points)))
    seg_verts = borders.choose(profiles, border_count)
    border_sse = 0.0
    border_max = 0.0
    for (z, v), vt in zip(profiles, seg_verts, strict=True):
        e, m = borders.profile_error(z, v, vt)
        border_sse += e
        border_max = max(border_max, m)
    line_errors = _line_errors(plan, profiles, seg_verts)
    seg_index = {s: k for k, s in enumerate(segs)}
    W = plan.shape[1]
    fixed, caps = [], []
    for t, ij in enumerate(ids):
        sv = surveys[t]
        if sv.degenerate:
            fixed.append(np.zeros((0, 2), np.int64))
            caps.append(0)
            continue
        side_pts = [s.points(seg_verts[seg_index[s]]) for s in plan.sides(*ij)]
        f = np.unique(np.concatenate([sv.hull, *side_pts]), axis=0)
        r0, _, c0, _ = plan.window(*ij)
        on_line = plan.line_mask(*ij)[f[:, 0] - r0, f[:, 1] - c0]
        fixed.append(f)
        caps.append(max(0, sv.free_valid - int((~on_line).sum())))
    all_fixed = np.unique(np.concatenate([f[:, 0] * W + f[:, 1] for f in fixed]))
    extra_total = n - len(all_fixed)
    if extra_total < 0:
        raise ParameterError(
            f"n = {n} is below the {len(all_fixed)} vertices the tile borders and corners need; "
            "raise n or the tile size"
        )
    live = [t for t in range(T) if not surveys[t].degenerate]
    if not live:
        raise ParameterError("no tile holds 3 valid points off one line; try larger tiles")
    extra = np.zeros(T, dtype=np.int64)
    extra[live] = allocate(
        [(surveys[t].curve_k, surveys[t].curve_e) for t in live],
        extra_total,
        [caps[t] for t in live],
    )
    run = dict(run)
    prepare, shared = None, None
    if deadline is not None and deadline.seconds is not None:
        # one clock for the whole conversion: what the survey and borders took is spent
        total = deadline.seconds
        reserve = RESERVE_SECONDS + RESERVE_FRACTION * total + RESERVE_PER_VERTEX * n
        reserve = min(0.25 * total, reserve)
        prepare = TimeShares(
            deadline.end - reserve,
            [extra[t] + len(fixed[t]) for t in live],
            ex.slots,
            deadline.optimizer_key,
        )
        shared = {
            "total_seconds": total,
            "default": deadline.default,
            "reserve_seconds": reserve,
            "before_meshing_seconds": time.perf_counter() - deadline.start,
            "slots": ex.slots,
        }
        run.pop("time_limit", None)
    tasks = []
    for t in live:
        tasks.append(
            MeshTask(
                source.for_window(plan.window(*ids[t])),
                plan,
                ids[t],
                fixed[t],
                int(extra[t]),
                method,
                seed,
                dict(run),
                dict(cuts or {}),
            )
        )
    meshes = ex.map(
        mesh_tile, tasks, progress=_sub(progress, 0.15, 1.0), label="meshing", prepare=prepare
    )
    if shared is not None:
        lim = np.asarray(prepare.limits)
        shared["tile_limit_seconds"] = {
            "min": float(lim.min()),
            "median": float(np.median(lim)),
            "max": float(lim.max()),
        }
    tm = stitch(
        plan,
        meshes,
        [ids.index(m.ij) for m in meshes],
        valid_points=valid_points,
        border_sse=border_sse,
        border_max=border_max,
        uncovered_extra=sum(surveys[t].free_valid for t in range(T) if surveys[t].degenerate),
        border_vertices=int(np.isin(all_fixed, _keys(segs, seg_verts, W)).sum()),
        t0=t0,
    )
    tm.error_stats = merge_errors([line_errors, *(m.errors for m in meshes)])
    tm.time_budget = shared
    return tm


def stitch(
    plan,
    meshes,
    tile_index,
    *,
    valid_points,
    border_sse,
    border_max,
    uncovered_extra,
    border_vertices,
    t0,
):
    """Join the tiles' triangulations: shared vertices are merged by grid position."""
    W = plan.shape[1]
    keys = np.concatenate([m.vertices_rc[:, 0] * W + m.vertices_rc[:, 1] for m in meshes])
    zs = np.concatenate([m.vertices_z for m in meshes])
    uniq, first, inv = np.unique(keys, return_index=True, return_inverse=True)
    offsets = np.cumsum([0] + [len(m.vertices_rc) for m in meshes])
    tris = np.concatenate([inv[offsets[k] + m.triangles] for k, m in enumerate(meshes)]).astype(
        np.int64
    )
    keep = np.concatenate([m.keep for m in meshes])
    tile_of = np.concatenate(
        [np.full(len(m.triangles), tile_index[k], np.int32) for k, m in enumerate(meshes)]
    )
    tiles = [
        {
            "tile": [int(m.ij[0]), int(m.ij[1])],
            "window": list(plan.window(*m.ij)),
            "n_vertices": int(len(m.vertices_rc)),
            "sse": float(m.sse),
            "seconds": float(m.seconds),
        }
        for m in meshes
    ]
    tm = TiledMesh(
        np.c_[uniq // W, uniq % W].astype(np.int64),
        zs[first],
        tris,
        keep,
        tile_of,
        float(sum(m.sse for m in meshes) + border_sse),
        float(max([border_max] + [m.max_error for m in meshes])),
        int(valid_points),
        int(sum(m.uncovered for m in meshes) + uncovered_extra),
        plan,
        tiles,
        int(border_vertices),
        float(border_sse),
        int(sum(m.evaluations for m in meshes)),
        time.perf_counter() - t0,
    )
    tm.stopped_by = [m.stopped_by for m in meshes]
    return tm


def _line_errors(plan, profiles, seg_verts) -> ErrorSample:
    """|error| of every valid point of the shared lines against their polylines, each point
    once: a segment's first point is its previous segment's last on the same line, and a
    vertical line's points on a horizontal line are that line's."""
    cut_rows = np.asarray(plan.rcuts[1:-1], dtype=np.int64)
    parts = []
    for s, (z, v), vt in zip(plan.segments(), profiles, seg_verts, strict=True):
        if len(vt) == 0:
            continue
        own = v.copy()
        offsets = np.arange(len(v)) + s.lo
        if s.lo > 0:
            own[0] = False
        if not s.horizontal:
            own &= ~np.isin(offsets, cut_rows)
        p = np.flatnonzero(own)
        zi = np.interp(p.astype(np.float64), vt.astype(np.float64), z[vt])
        parts.append(np.abs(z[p] - zi))
    return ErrorSample.of(np.concatenate(parts) if parts else np.zeros(0))


def _keys(segs, seg_verts, W) -> np.ndarray:
    """Row-major keys ``r W + c`` of every shared segment's vertices."""
    parts = [s.points(v) for s, v in zip(segs, seg_verts, strict=True)]
    if not parts:
        return np.zeros(0, np.int64)
    p = np.concatenate(parts)
    return p[:, 0] * W + p[:, 1]


def _sub(progress, a, b):
    if progress is None:
        return None
    return lambda f, msg: progress(a + (b - a) * f, msg)
