"""``convert`` for rasters of any size: read by windows, mesh tile by tile.

Tiling only chooses the mesh. :func:`mesh_by_tiles` returns what an optimizer returns for a
whole surface (a :class:`~surfopt.optimize.problem.Result`), with its evaluation, the faces to
keep and the vertices' heights, and the raster's :class:`~surfopt.grid.SurfaceFrame` standing
for the surface it never holds; :func:`surfopt.workflows.convert.convert_files` then encodes,
reports and writes it by the same code as an untiled conversion.

Which options tiling takes is declared where each option is defined: a field of
:class:`~surfopt.workflows.convert.ConvertOptions` or of one of its parts whose metadata says
``tiles=False`` (or names the values it allows) is refused by :func:`untiled_only` when it is
set, so a new option is tiled or refused by what its definition says.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError, SurfoptError

#: Tiling starts by itself above this many grid points (larger than 4096 x 4096).
AUTO_POINTS = 4096 * 4096
TILE_MODES = ("auto", "on", "off")
#: Output types tiling cannot write (a ``.terrain`` tile is one quantized-mesh tile on the globe).
UNTILED_FORMATS = (".terrain",)


@dataclass
class TileOptions:
    """How ``convert`` tiles.

    Parameters
    ----------
    mode : {"auto", "on", "off"}
        ``auto``: tile ``.npy`` and TIFF inputs of more than :data:`AUTO_POINTS` grid points.
    tile_size : int, optional
        Cells per tile side (default: :func:`surfopt.tiles.plan.auto_tile_size`).
    tiles_out : str, optional
        Folder for one mesh and one report per tile.
    workers : int, optional
        Local processes (default: the cores available).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask scheduler.
    """

    mode: str = "auto"
    tile_size: int | None = None
    tiles_out: str | None = None
    workers: int | None = None
    scheduler: str | None = None

    def __post_init__(self):
        if self.mode not in TILE_MODES:
            raise ParameterError(
                f"--tiles must be one of {', '.join(TILE_MODES)}, got {self.mode!r}"
            )
        if self.tile_size is not None and int(self.tile_size) < 1:
            raise ParameterError(f"--tile-size must be at least 1, got {self.tile_size}")


def untiled_only(options, picture_path=None, mesh_paths=()) -> list[str]:
    """The options (flags) set in ``options`` that tiling cannot honour.

    A dataclass field refuses tiling through its metadata: ``tiles=False`` when it may not
    differ from its default, ``tiles=(values...)`` for the values it may take; ``flag`` names
    it in the message. Fields that are dataclasses themselves (the export part) are walked too.
    """
    why = []

    def walk(obj):
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if dataclasses.is_dataclass(value):
                walk(value)
                continue
            rule = f.metadata.get("tiles", True)
            flag = f.metadata.get("flag", "--" + f.name.replace("_", "-"))
            if rule is False and value != _default(f):
                why.append(f"{flag} {value}" if isinstance(value, str) else flag)
            elif isinstance(rule, tuple) and value not in rule:
                why.append(f"{flag} {value}")

    walk(options)
    if picture_path is not None:
        why.append("--picture")
    for p in mesh_paths:
        if Path(p).suffix.lower() in UNTILED_FORMATS:
            why.append(f"{Path(p).suffix.lower()} output")
    return list(dict.fromkeys(why))


def _default(f):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def wants_tiles(input_path, options, tiles: TileOptions, picture_path=None, mesh_paths=()):
    """Whether ``convert`` should take the tiled path (raises if ``--tiles on`` cannot)."""
    if tiles.mode == "off":
        if tiles.tiles_out is not None:
            raise ParameterError("--tiles-out needs tiling; not with --tiles off")
        return False
    why = untiled_only(options, picture_path, mesh_paths)
    if tiles.mode == "on":
        if why:
            raise ParameterError(f"--tiles on does not work with {', '.join(why)}")
        return True
    if why:
        if tiles.tiles_out is not None:
            raise ParameterError(f"--tiles-out does not work with {', '.join(why)}")
        return False
    from ..tiles.source import NPY_SUFFIXES, TIFF_SUFFIXES, open_source

    if not str(input_path).lower().endswith(NPY_SUFFIXES + TIFF_SUFFIXES):
        return tiles.tiles_out is not None
    try:
        src = open_source(input_path, kind=options.kind, **options.importer)
    except SurfoptError:  # the untiled importer gives the input's own error
        return tiles.tiles_out is not None
    return src.n_points > AUTO_POINTS or tiles.tiles_out is not None


def check_tiles_out(tiles: TileOptions) -> Path | None:
    """The ``--tiles-out`` folder, checked before the work (None when not asked for)."""
    if tiles.tiles_out is None:
        return None
    folder = Path(tiles.tiles_out)
    if folder.exists() and not folder.is_dir():
        raise ParameterError(f"--tiles-out {folder}: exists and is not a folder")
    if not (folder if folder.exists() else folder.parent or Path(".")).is_dir():
        raise ParameterError(f"--tiles-out {folder}: its parent folder does not exist")
    return folder


@dataclass
class TiledEvaluation:
    """A tiled mesh's error figures, as :class:`surfopt.evaluation.eq1.Evaluation` names them
    (no whole error map: the tiles' |error| statistics are in ``error_stats``)."""

    sse: float
    rmse: float
    max_error: float
    valid_points: int
    uncovered: int
    error_stats: dict
    error_map: None = None


@dataclass
class TiledMeshing:
    """What :func:`mesh_by_tiles` hands to the conversion's shared encoding.

    Attributes
    ----------
    frame : SurfaceFrame
        The raster's frame (stands for the surface in :func:`surfopt.export.bundle.bundle`
        and :func:`surfopt.export.report.build_report`).
    result : Result
        The stitched selection and triangulation, as an optimizer's Result.
    evaluation : TiledEvaluation
    keep : ndarray of shape (m,), bool
        Faces to export (each tile cut its own with the export's ``max_nodata`` and
        ``max_depth_jump``).
    heights : ndarray of shape (n,), float64
        The vertices' grid heights.
    section : dict
        The report's own tiled fields: ``tiles`` (and ``time_budget`` when there was one).
    mesh : TiledMesh
        The stitched mesh with its tile of each face (for ``--tiles-out``).
    """

    frame: object
    result: object
    evaluation: TiledEvaluation
    keep: np.ndarray
    heights: np.ndarray
    section: dict
    mesh: object


def mesh_by_tiles(source, options, tiles: TileOptions, *, progress=None, start=None):
    """Read ``source`` by windows and mesh it tile by tile on the chosen executor.

    Parameters
    ----------
    source : surfopt.tiles.source.RasterSource
        From :func:`surfopt.tiles.source.open_source`.
    options : surfopt.workflows.convert.ConvertOptions
    tiles : TileOptions
    progress : callable, optional
    start : float, optional
        ``time.perf_counter()`` when the conversion started.

    Returns
    -------
    TiledMeshing
    """
    from ..optimize import DEFAULT_METHOD
    from ..optimize.problem import Result
    from ..tiles import TileExecutor, mesh_tiled
    from .deadline import conversion_deadline

    t0 = time.perf_counter() if start is None else start
    method = options.method or DEFAULT_METHOD
    run = dict(time_limit=options.time_limit, max_evaluations=options.max_evaluations)
    # one process per tile: the optimizer inside it runs single-threaded
    run.update({k: v for k, v in options.method_options.items() if k != "workers"})
    cuts = {
        "max_nodata": options.export.max_nodata,
        "max_depth_jump": options.export.max_depth_jump,
    }
    with TileExecutor(tiles.workers, tiles.scheduler) as ex:
        ex.warm_up()  # the pool's processes start while this one reads the header and borders
        import trimesh  # noqa: F401  (the writer's import, done while the workers start)

        # a fraction of the valid points: the survey counts them
        n = (
            options.vertex_count(source.n_points)
            if options.fraction is None
            else options.vertex_count
        )
        tm = mesh_tiled(
            source,
            n,
            tile_size=tiles.tile_size,
            method=method,
            seed=options.seed,
            executor=ex,
            progress=progress,
            cuts=cuts,
            deadline=conversion_deadline(options, source.n_points, t0, tiled=True),
            **run,
        )
        executor_kind = ex.kind
    reasons = [r for r in tm.stopped_by if r is not None]
    counts = {r: reasons.count(r) for r in dict.fromkeys(reasons)}
    info = {"stopped_by": next(iter(counts)) if len(counts) == 1 else ("mixed" if counts else None)}
    info["tiles_stopped_by"] = counts
    result = Result(
        tm.vertices_rc,
        tm.triangles,
        float(tm.sse),
        history=[[int(tm.evaluations), float(tm.seconds), float(tm.sse)]],
        method=method,
        seed=options.seed,
        evaluations=int(tm.evaluations),
        seconds=float(tm.seconds),
        info=info,
    )
    evaluation = TiledEvaluation(
        float(tm.sse),
        float(np.sqrt(tm.sse / max(1, tm.valid_points))),
        float(tm.max_error),
        int(tm.valid_points),
        int(tm.uncovered),
        dict(tm.error_stats),
    )
    section = {
        "tiles": {
            "count": len(tm.tiles),
            "grid": list(tm.plan.grid),
            "tile_size": int(tm.plan.tile_size),
            "executor": executor_kind,
            "border_vertices": int(tm.border_vertices),
            "border_sse": float(tm.border_sse),
            "per_tile": tm.tiles,
        }
    }
    if tm.time_budget is not None:
        section["time_budget"] = tm.time_budget
    return TiledMeshing(source.frame, result, evaluation, tm.keep, tm.vertices_z, section, tm)


def tile_files(folder: Path, ext: str, tiled: TiledMeshing, options, report: dict) -> dict:
    """``--tiles-out``: one mesh (with its ``.prj`` when the CRS is known) and one report per
    tile, in the whole mesh's exported coordinates (its ``world_offset``); the union of their
    faces is the whole mesh. Each is built by :func:`surfopt.mesh.to_mesh` as the whole is.

    Returns
    -------
    dict of {Path: bytes}
    """
    from ..export import report_bytes
    from ..export.mesh import encode_mesh
    from ..export.raster import prj_bytes
    from ..mesh import to_mesh
    from ..optimize.problem import Result

    frame, tm = tiled.frame, tiled.mesh
    offset = np.asarray(report["world_offset"], dtype=np.float64)
    prj = prj_bytes(frame.crs) if frame.crs is not None else None
    order = {tuple(ij): k for k, ij in enumerate(tm.plan.tiles())}
    files: dict = {}
    for info in tm.tiles:
        i, j = info["tile"]
        sel = np.flatnonzero(tm.tile_of == order[(i, j)])
        used, local = np.unique(tm.triangles[sel], return_inverse=True)
        local = local.reshape(-1, 3)
        name = f"tile_{i:03d}_{j:03d}"
        part = Result(tm.vertices_rc[used], local, info["sse"])
        mesh = to_mesh(frame, part, keep=tm.keep[sel], heights=tiled.heights[used], offset=offset)
        files[folder / f"{name}{ext}"] = encode_mesh(
            mesh, ext, ascii=options.export.ascii, up=options.export.up
        )
        if prj is not None:
            files[folder / f"{name}.prj"] = prj
        rep = {
            "surfopt_version": report["surfopt_version"],
            "input": report["input"],
            "tile": [i, j],
            "window": info["window"],
            "tile_size": report["tiles"]["tile_size"],
            "method": report["method"],
            "seed": report["seed"],
            "n_vertices": int(len(used)),
            "sse": info["sse"],
            "vertices_rc": tm.vertices_rc[used].tolist(),
            "triangles": local.tolist(),
            "world_offset": report["world_offset"],
            **{k: report[k] for k in ("crs", "transform", "z_units") if k in report},
        }
        files[folder / f"{name}.json"] = report_bytes(rep)
    return files
