"""Option decorators shared by the subcommands, so every command spells an option the same way."""

from __future__ import annotations

import click

from ..workflows.presets import BEST_TIME_LIMIT


def _compose(*decorators):
    def deco(fn):
        for d in reversed(decorators):
            fn = d(fn)
        return fn

    return deco


def budget_options(fn):
    """-n / --fraction, --method, --preset, --seed, --time-limit, --max-evaluations."""
    return _compose(
        click.option("-n", "n", type=int, default=None, help="Vertex count (corners included)."),
        click.option(
            "--fraction",
            type=float,
            default=None,
            help="Vertex count as a fraction of the valid points.",
        ),
        click.option(
            "--method", default=None, help="Optimizer (default ega; see `surfopt methods`)."
        ),
        click.option(
            "--preset",
            type=click.Choice(["practical", "paper"]),
            default=None,
            help="For --method ega: practical (default: greedy-seeded, incremental) or paper "
            "(the paper's pure GA from random starts).",
        ),
        click.option("--seed", type=int, default=0, show_default=True, help="Random seed."),
        click.option(
            "--time-limit", type=float, default=None, help="Seconds the optimizer may run."
        ),
        click.option(
            "--max-evaluations", type=int, default=None, help="Fitness evaluations allowed."
        ),
        model_options,
    )(fn)


def workers_option(fn):
    """--workers for the optimizer's threads (convert; batch's --workers is its process pool)."""
    return click.option(
        "--workers",
        type=int,
        default=None,
        help="The optimizer's threads (ega; the mesh depends on them) [default: 2 on any "
        "machine, so a command gives the same mesh everywhere], or the tiled path's processes "
        "[default: all cores].",
    )(fn)


def model_options(fn):
    """Beyond the paper's model: --triangulation, --heights, --in-loop, --positions, --target-rmse,
    --target-max-error (part of :func:`budget_options`)."""
    return _compose(
        click.option(
            "--quality",
            type=click.Choice(["default", "best"]),
            default="default",
            show_default=True,
            help="best: the lowest-error combination measured (benchmarks/bench_vs_cgal.py): "
            "--positions free (vertices off the grid, ddt, lsq, a search under that model), "
            f"--time-limit {BEST_TIME_LIMIT:g} unless a budget is given.",  # presets.py
        ),
        click.option(
            "--triangulation",
            type=click.Choice(["delaunay", "ddt"]),
            default="delaunay",
            show_default=True,
            help="ddt: flip edges to lower the error (data-dependent triangulation).",
        ),
        click.option(
            "--heights",
            type=click.Choice(["grid", "lsq"]),
            default="grid",
            show_default=True,
            help="lsq: least-squares vertex heights instead of the grid's.",
        ),
        click.option(
            "--in-loop",
            type=float,
            default=None,
            metavar="SECONDS",
            help="Then move the selection under that model for this long (needs ddt or lsq).",
        ),
        click.option(
            "--positions",
            type=click.Choice(["grid", "free"]),
            default="grid",
            show_default=True,
            help="free: vertices may leave the grid points (implies ddt, lsq and a search "
            "under that model; vertices_rc is then fractional).",
        ),
        click.option(
            "--target-rmse",
            type=float,
            default=None,
            help="The smallest n whose RMSE is at most this (-n / --fraction cap it).",
        ),
        click.option(
            "--target-max-error",
            type=float,
            default=None,
            help="The smallest n whose max error is at most this (-n / --fraction cap it).",
        ),
    )(fn)


def importer_options(fn):
    """--kind and the options of every importer; unused ones stay None."""
    return _compose(
        click.option(
            "--kind",
            type=click.Choice(["auto", "height", "range", "cylinder"]),
            default="auto",
            show_default=True,
            help="What the input is.",
        ),
        click.option("--z-scale", type=float, default=None, help="Height units per stored unit."),
        click.option("--spacing", default=None, help="Grid spacing: S or SY,SX (world units)."),
        click.option(
            "--invalid",
            "invalid_value",
            type=float,
            default=None,
            help="Stored value meaning no data.",
        ),
        click.option("--key", default=None, help="Array name inside an .npz file."),
        # range images
        click.option(
            "--depth-scale",
            type=float,
            default=None,
            help="Range images: depth units per stored unit (0.001: millimetre PNG in metres).",
        ),
        click.option("--fx", type=float, default=None, help="Range images: focal length x (px)."),
        click.option("--fy", type=float, default=None, help="Range images: focal length y (px)."),
        click.option("--cx", type=float, default=None, help="Range images: principal point x."),
        click.option("--cy", type=float, default=None, help="Range images: principal point y."),
        click.option(
            "--intrinsics",
            default=None,
            metavar="FILE.json",
            help="Range images: JSON with fx fy cx cy (or K, or Open3D's intrinsic_matrix).",
        ),
        click.option(
            "--to-crs",
            default=None,
            metavar="CRS",
            help="Georeferenced rasters: reproject to this CRS first (e.g. EPSG:32633).",
        ),
        click.option(
            "--allow-geographic",
            is_flag=True,
            default=None,
            help="Georeferenced rasters: accept a longitude/latitude CRS (x, y in degrees).",
        ),
        click.option(
            "--max-depth-jump",
            type=float,
            default=None,
            help="Leave out faces whose depth jumps by more than this share of the depth per "
            "pixel along an edge (range images; default 0.1; inf: off).",
        ),
        click.option(
            "--max-nodata",
            type=float,
            default=None,
            help="Leave out faces more than this share of whose pixels are no data "
            "(default 0.1; 0: any).",
        ),
        # cylindrical scans
        click.option(
            "--axis",
            default=None,
            help="Scans: axis y (default), x, z, pca, DX,DY,DZ or DX,DY,DZ,PX,PY,PZ.",
        ),
        click.option(
            "--axis-center",
            type=click.Choice(["fit", "centroid"]),
            default=None,
            help="Scans: an axis without a point passes through the best-fit cylinder's centre "
            "(default) or the centroid.",
        ),
        click.option(
            "--grid",
            default=None,
            metavar="HxW",
            help="Scans: unwrapped grid, rows along the axis x columns around it (e.g. 256x256).",
        ),
    )(fn)


def importer_kwargs(params: dict) -> dict:
    """Pull the importer options out of a command's parameters (None = not given)."""
    names = ("z_scale", "spacing", "invalid_value", "key") + tuple(EXTRA_IMPORTER_OPTIONS)
    out = {k: params.pop(k) for k in names if k in params}
    return {k: v for k, v in out.items() if v is not None and v is not False}


#: Names of importer options that other modules add to ``importer_options``.
EXTRA_IMPORTER_OPTIONS: list[str] = [
    "depth_scale",
    "fx",
    "fy",
    "cx",
    "cy",
    "intrinsics",
    "to_crs",
    "allow_geographic",
    "axis",
    "axis_center",
    "grid",
]


#: Options of the exporter (``ExportOptions``), popped by :func:`convert_options`.
EXPORT_OPTION_NAMES = (
    "max_nodata",
    "max_depth_jump",
    "origin",
    "solid",
    "color",
    "error_map",
    "up",
    "print_size",
    "print_base",
)


def shape_options(fn):
    """--origin, --solid, --up, --print-size, --print-base: the export options that apply to
    every input alike (``batch`` too)."""
    return _compose(
        click.option(
            "--origin",
            type=click.Choice(["auto", "none"]),
            default=None,
            help="Subtract a point near the data from x, y (report: world_offset; exported + "
            "offset = world). Default: auto for georeferenced inputs, none otherwise.",
        ),
        click.option(
            "--solid",
            type=float,
            default=None,
            metavar="BASE",
            help="Watertight print solid: walls down to a flat base BASE below the lowest point.",
        ),
        click.option(
            "--up",
            type=click.Choice(["z", "y"]),
            default="z",
            show_default=True,
            help="Up axis of PLY, OBJ and STL: z (GIS, slicers, Blender's STL/PLY) or y "
            "(Blender's OBJ, three.js, game engines). glTF is always +Y up.",
        ),
        click.option(
            "--print-size",
            type=float,
            default=None,
            metavar="MM",
            help="Scale the solid to this many millimetres along its longer horizontal side, "
            "standing on z = 0 (vertical exaggeration: --z-scale).",
        ),
        click.option(
            "--print-base",
            type=float,
            default=None,
            metavar="MM",
            help="With --print-size: the base's thickness in millimetres (instead of --solid).",
        ),
    )(fn)


def export_options(fn):
    """--origin, --solid, --color, --error-map (``ExportOptions``)."""
    return _compose(
        shape_options,
        click.option(
            "--color",
            default=None,
            metavar="IMAGE",
            help="RGB image aligned with the grid (or a georeferenced one): PLY vertex colours, "
            "OBJ/GLB texture.",
        ),
        click.option(
            "--error-map",
            default=None,
            metavar="OUT.tif",
            help="Also write the signed error per grid point (.tif georeferenced like the "
            "input, or .npy).",
        ),
    )(fn)


def tile_options(fn):
    """--tiles, --tile-size, --tiles-out, --scheduler (large rasters); the tiles run on
    --workers processes (:func:`workers_option`)."""
    return _compose(
        click.option(
            "--tiles",
            "tiles_mode",
            type=click.Choice(["auto", "on", "off"]),
            default="auto",
            show_default=True,
            help="Mesh by tiles with shared borders (auto: .npy/TIFF above 4096x4096 points).",
        ),
        click.option(
            "--tile-size",
            type=int,
            default=None,
            help="Cells per tile side [auto: 512-4096, ~16 mesh edges].",
        ),
        click.option(
            "--tiles-out", default=None, metavar="DIR", help="Also one mesh + report per tile."
        ),
        click.option(
            "--scheduler",
            "tile_scheduler",
            default=None,
            metavar="tcp://HOST:PORT",
            help="Run the tiles on this Dask scheduler's workers (they must see the input).",
        ),
    )(fn)


def tile_kwargs(params: dict):
    """Pop the :func:`tile_options` out of ``params`` into a ``TileOptions``."""
    from ..workflows.tiled import TileOptions

    return TileOptions(
        mode=params.pop("tiles_mode", "auto"),
        tile_size=params.pop("tile_size", None),
        tiles_out=params.pop("tiles_out", None),
        workers=params.get("workers"),  # --workers (workers_option): processes for the tiles
        scheduler=params.pop("tile_scheduler", None),
    )


def output_options(fn):
    """-q and --debug."""
    return _compose(
        click.option("-q", "--quiet", is_flag=True, help="No progress bar or summary."),
        click.option("--debug", is_flag=True, help="Show tracebacks."),
    )(fn)


def convert_options(params: dict, **extra):
    """The :class:`~surfopt.workflows.convert.ConvertOptions` of a command built with these decorators.

    Pops the budget and importer options out of ``params``; ``extra`` sets the remaining fields
    (``ascii``, ``baselines``, ...).
    """
    from ..export.bundle import ExportOptions
    from ..workflows.convert import ConvertOptions

    importer = importer_kwargs(params)
    export = ExportOptions(
        ascii=bool(extra.get("ascii", False)),
        **{k: params.pop(k) for k in EXPORT_OPTION_NAMES if k in params},
    )
    return ConvertOptions(
        n=params.pop("n"),
        fraction=params.pop("fraction"),
        method=params.pop("method"),
        seed=params.pop("seed"),
        time_limit=params.pop("time_limit"),
        max_evaluations=params.pop("max_evaluations"),
        kind=params.pop("kind"),
        importer=importer,
        triangulation=params.pop("triangulation", "delaunay"),
        heights=params.pop("heights", "grid"),
        in_loop=params.pop("in_loop", None),
        positions=params.pop("positions", "grid") or "grid",
        target_rmse=params.pop("target_rmse", None),
        target_max_error=params.pop("target_max_error", None),
        quality=params.pop("quality", "default"),
        preset=params.pop("preset", None),
        workers=params.pop("workers", None),
        export=export,
        **extra,
    )
