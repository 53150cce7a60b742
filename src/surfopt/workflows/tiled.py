"""``convert`` for rasters of any size: read by windows, mesh tile by tile, write one mesh.

:func:`maybe_convert_tiled` is the one call :func:`surfopt.workflows.convert.convert_files` makes
(so ``convert`` and ``batch`` both tile): it returns None when the input is to be converted whole
(small, or ``--tiles off``), else runs the whole conversion and returns its report and files,
which the caller commits all at once.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError, SurfoptError

#: Tiling starts by itself above this many grid points (larger than 4096 x 4096).
AUTO_POINTS = 4096 * 4096
TILE_MODES = ("auto", "on", "off")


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


def _unsupported(options, picture_path) -> list[str]:
    why = []
    if options.has_target:
        why.append("--target-rmse / --target-max-error")
    if options.triangulation != "delaunay":
        why.append("--triangulation ddt")
    if options.heights != "grid":
        why.append("--heights lsq")
    if options.in_loop:
        why.append("--in-loop")
    if getattr(options, "positions", "grid") != "grid":
        why.append("--positions free")
    if options.baselines:
        why.append("--baselines")
    if picture_path is not None:
        why.append("--picture")
    if options.kind not in ("auto", "height"):
        why.append(f"--kind {options.kind}")
    export = options.export
    shaped = (("--solid", export.solid), ("--print-size", export.print_size))
    for flag, value in (*shaped, ("--color", export.color)):
        if value is not None:
            why.append(flag)
    if export.error_map is not None:
        why.append("--error-map")
    return why


def wants_tiles(input_path, options, tiles: TileOptions, picture_path=None) -> bool:
    """Whether ``convert`` should take the tiled path (raises if ``--tiles on`` cannot)."""
    if tiles.mode == "off":
        if tiles.tiles_out is not None:
            raise ParameterError("--tiles-out needs tiling; not with --tiles off")
        return False
    why = _unsupported(options, picture_path)
    if tiles.mode == "on":
        if why:
            raise ParameterError(f"--tiles on does not work with {', '.join(why)}")
        return True
    if why:
        return False
    from ..tiles.source import NPY_SUFFIXES, TIFF_SUFFIXES, open_source

    if not str(input_path).lower().endswith(NPY_SUFFIXES + TIFF_SUFFIXES):
        return tiles.tiles_out is not None
    try:
        src = open_source(input_path, **_source_kwargs(options)[0])
    except SurfoptError:  # the untiled importer gives the input's own error
        return tiles.tiles_out is not None
    return src.n_points > AUTO_POINTS or tiles.tiles_out is not None


def _source_kwargs(options):
    imp = dict(options.importer)
    mesh_opts = {k: imp.pop(k) for k in ("max_nodata", "max_depth_jump") if k in imp}
    return dict(kind=options.kind, **imp), mesh_opts


def maybe_convert_tiled(
    input_path, outs, options, tiles, *, report_path=None, picture_path=None, progress=None
):
    """The tiled conversion's ``(report, files)``, or None when the input goes the untiled way.

    Parameters
    ----------
    input_path : str or Path
    outs : list of Path
        Mesh outputs (checked writable); may be empty with ``tiles.tiles_out``.
    options : surfopt.workflows.convert.ConvertOptions
    tiles : TileOptions or None
        None (Python callers, batch): ``auto`` in this process only.
    """
    if tiles is None:
        tiles = TileOptions(workers=1)
    if not wants_tiles(input_path, options, tiles, picture_path):
        return None
    return tiled_files(input_path, outs, options, tiles, report_path=report_path, progress=progress)


def convert_tiled(
    input_path, outs, options, tiles: TileOptions, *, report_path=None, progress=None
):
    """Read by windows, mesh tiles on the chosen executor, write every output or none.

    Returns
    -------
    dict
        The report (``tiles`` section: count, grid, tile size, per-tile n and SSE).
    """
    from ..export import write_outputs

    report, files = tiled_files(
        input_path, outs, options, tiles, report_path=report_path, progress=progress
    )
    write_outputs(files, inputs=[input_path])
    return report


def tiled_files(input_path, outs, options, tiles: TileOptions, *, report_path=None, progress=None):
    """:func:`convert_tiled` up to the commit.

    Returns
    -------
    report : dict
    files : dict
        ``{Path: bytes}``: the mesh(es), the per-tile meshes and reports, the report.
    """
    from ..export import check_writable
    from ..tiles import TileExecutor

    t0 = time.perf_counter()
    if not outs and tiles.tiles_out is None:
        raise ParameterError("give -o OUT or --tiles-out DIR")
    if report_path is not None:
        check_writable(report_path, (".json",))
    tiles_dir = None
    if tiles.tiles_out is not None:
        tiles_dir = Path(tiles.tiles_out)
        if tiles_dir.exists() and not tiles_dir.is_dir():
            raise ParameterError(f"--tiles-out {tiles_dir}: exists and is not a folder")
        if not (tiles_dir if tiles_dir.exists() else tiles_dir.parent or Path(".")).is_dir():
            raise ParameterError(f"--tiles-out {tiles_dir}: its parent folder does not exist")
    for p in outs:
        if p.suffix.lower() == ".terrain":
            raise ParameterError(
                f"{p}: .terrain (a quantized-mesh tile on the globe) is not written by the tiled "
                "path; use --tiles off"
            )
    src_kwargs, mesh_opts = _source_kwargs(options)
    from ..export import report_bytes
    from ..export.mesh import encode_mesh
    from ..export.raster import prj_bytes
    from ..mesh import world_offset
    from ..optimize import DEFAULT_METHOD
    from ..tiles import mesh_tiled, open_source

    method = options.method or DEFAULT_METHOD
    run = dict(time_limit=options.time_limit, max_evaluations=options.max_evaluations)
    # one process per tile: the optimizer inside it runs single-threaded
    run.update({k: v for k, v in options.method_options.items() if k != "workers"})
    with TileExecutor(tiles.workers, tiles.scheduler) as ex:
        ex.warm_up()  # the pool's processes start while this one reads the header and borders
        import trimesh  # noqa: F401  (the writer's import, done while the workers start)

        source = open_source(input_path, **src_kwargs)
        # a fraction of the valid points: the survey counts them
        n = options.budget(source.n_points) if options.fraction is None else options.budget
        tm = mesh_tiled(
            source,
            n,
            tile_size=tiles.tile_size,
            method=method,
            seed=options.seed,
            executor=ex,
            progress=progress,
            max_nodata=mesh_opts.get("max_nodata"),
            start=t0,
            **run,
        )
        executor_kind = ex.kind
    x, y = source.world_xy(tm.vertices_rc[:, 0], tm.vertices_rc[:, 1])
    world = np.c_[x, y, tm.vertices_z]
    # the untiled export's rules (surfopt.export.bundle): exported + world_offset = world
    offset = world_offset(source, world, options.export.origin)
    world = world - offset
    prj = prj_bytes(source.crs) if source.crs is not None else None
    files = []
    for p in outs:
        _check_float32(p.suffix.lower(), world)
        mesh = _trimesh(world, tm.triangles[tm.keep], _flip(source))
        data = encode_mesh(mesh, p.suffix.lower(), ascii=options.ascii, up=options.export.up)
        files.append((p, data))
        if prj is not None:
            files.append((p.with_suffix(".prj"), prj))
    report = _report(input_path, source, tm, method, options.seed, executor_kind)
    report["world_offset"] = [float(v) for v in offset]
    if tiles_dir is not None:
        ext = outs[0].suffix.lower() if outs else ".ply"
        _check_float32(ext, world)
        files += _tile_files(tiles_dir, ext, world, tm, options, report, _flip(source), prj)
    report["seconds_total"] = time.perf_counter() - t0
    report["output"] = str(outs[0]) if len(outs) == 1 else [str(p) for p in outs]
    report["faces_exported"] = int(tm.keep.sum())
    if report_path is not None:
        files.append((Path(report_path), report_bytes(report)))
    if tiles_dir is not None:
        tiles_dir.mkdir(exist_ok=True)
    return report, dict(files)


def _trimesh(world, faces, flip=True):
    import trimesh

    # counter-clockwise in (col, row) is clockwise seen from above when rows run against world
    # y (the usual north-up raster): then flip, so that normals point up
    faces = faces[:, [0, 2, 1]] if flip else faces
    mesh = trimesh.Trimesh(vertices=world, faces=faces, process=False, validate=False)
    _ = mesh.vertex_normals
    return mesh


def _check_float32(ext, world) -> None:
    """The untiled rule: float32 formats may not round the exported coordinates."""
    from ..export.mesh import FLOAT32_FORMATS, needs_float64

    if ext in FLOAT32_FORMATS and needs_float64(world):
        raise ParameterError(
            f"{ext} stores float32 coordinates, which would round these world coordinates; "
            "subtract a world offset (--origin auto) or write PLY"
        )


def _report(input_path, source, tm, method, seed, executor_kind) -> dict:
    from .. import __version__
    from ..export.report import georeferencing

    x0, y0 = source.world_xy(np.array([0.0]), np.array([0.0]))
    return {
        "surfopt_version": __version__,
        "input": str(input_path),
        "kind": "height",
        "grid_shape": [int(source.shape[0]), int(source.shape[1])],
        "valid_points": int(tm.valid_points),
        "method": method,
        "seed": seed,
        "n_vertices": int(len(tm.vertices_rc)),
        "sse": float(tm.sse),
        "rmse": float(np.sqrt(tm.sse / max(1, tm.valid_points))),
        "max_error": float(tm.max_error),
        "uncovered_points": int(tm.uncovered),
        "seconds": float(tm.seconds),
        "evaluations": int(tm.evaluations),
        "spacing": [float(s) for s in source.spacing],
        "origin": [float(y0[0]), float(x0[0])],
        "tiles": {
            "count": len(tm.tiles),
            "grid": list(tm.plan.grid),
            "tile_size": int(tm.plan.tile_size),
            "executor": executor_kind,
            "border_vertices": int(tm.border_vertices),
            "border_sse": float(tm.border_sse),
            "per_tile": tm.tiles,
        },
        **({"time_budget": tm.budget} if tm.budget is not None else {}),
        "vertices_rc": tm.vertices_rc.tolist(),
        "triangles": tm.triangles.tolist(),
        "history": [[int(tm.evaluations), float(tm.seconds), float(tm.sse)]],
        **georeferencing(source),  # crs, transform, z_units as the untiled report has them
    }


def _flip(source) -> bool:
    """Whether the (col, row) -> world (x, y) map reverses orientation (it does north-up)."""
    if source.transform is None:
        return True
    a, b, _, d, e, _ = source.transform
    return a * e - b * d < 0


def _tile_files(folder, ext, world, tm, options, report, flip, prj=None):
    """One mesh (with its ``.prj`` when the CRS is known) and one report per tile; the union of
    their faces is the whole mesh, in the same exported coordinates (``world_offset``)."""
    from ..export import report_bytes
    from ..export.mesh import encode_mesh

    files = []
    for info in tm.tiles:
        i, j = info["tile"]
        sel = np.flatnonzero(tm.tile_of == tm.plan.tiles().index((i, j)))
        tris = tm.triangles[sel]
        used, local = np.unique(tris, return_inverse=True)
        local = local.reshape(-1, 3)
        name = f"tile_{i:03d}_{j:03d}"
        mesh = _trimesh(world[used], local[tm.keep[sel]], flip)
        data = encode_mesh(mesh, ext, ascii=options.ascii, up=options.export.up)
        files.append((folder / f"{name}{ext}", data))
        if prj is not None:
            files.append((folder / f"{name}.prj", prj))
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
        files.append((folder / f"{name}.json", report_bytes(rep)))
    return files
