"""One input file -> optimized mesh, report and picture: what ``convert`` and ``batch`` run."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..exceptions import InputError, ParameterError
from ..export.bundle import ExportOptions
from .deadline import conversion_deadline, encode_reserve
from .options import ConvertOptions
from .outputs import all_outputs, check_companions, input_files, output_paths


def checked_vertex_count(input_path, surface, options: ConvertOptions) -> int:
    """The vertex count for ``surface``, checked against it; errors name the file.

    Raises
    ------
    InputError
        When -n / --fraction cannot be met on this surface (too many, or fewer than its hull).
    """
    from ..optimize.problem import Problem, hull_points

    try:
        n = options.vertex_count(surface.n_valid)
        if options.fraction is not None and options.n is None:
            Problem(surface, surface.n_valid)  # the surface's own problems first
            k = len(hull_points(surface.valid))
            if n < k:
                raise InputError(
                    input_path,
                    f"--fraction {options.fraction:g} of its {surface.n_valid} valid points "
                    f"gives n = {n}, below the {k} hull points needed to cover the valid region "
                    f"(its convex hull); use --fraction {_fraction_for(k, surface.n_valid)} or "
                    f"more, or -n {k}",
                )
        Problem(surface, n)
    except ParameterError as exc:
        if options.n is None and options.fraction is None:
            raise
        msg = str(exc)
        if options.fraction is not None:
            msg = (
                f"--fraction {options.fraction:g} of its {surface.n_valid} valid points gives "
                + msg.replace(" is below", ", below")
            )
        raise InputError(input_path, msg) from None
    return n


def _fraction_for(k: int, n_valid: int) -> str:
    """The shortest decimal fraction f with ``round(f * n_valid) >= k``."""
    for digits in range(1, 12):
        f = float(f"{k / n_valid:.{digits}g}")
        if round(f * n_valid) >= k:
            return f"{f:g}"
    return f"{k / n_valid:.12g}"


def convert(
    input_path,
    output_path,
    options: ConvertOptions,
    *,
    report_path=None,
    picture_path=None,
    progress=None,
    tiles=None,
) -> dict:
    """Read, optimize, export: all outputs or none, and none of them an input.

    Every output name is checked before the work (folder writable, name length, not an input);
    every output is then encoded to bytes and the whole set committed by
    :func:`surfopt.export.files.write_outputs`.

    Parameters
    ----------
    input_path : str or Path
    output_path : str or Path, or a list of them
        Output meshes, by extension (:data:`surfopt.export.MESH_WRITERS`; the same mesh in
        each).
    options : ConvertOptions
    report_path : str or Path, optional
        JSON report destination.
    picture_path : str or Path, optional
        PNG overview destination.
    progress : callable, optional
        ``progress(fraction, message)``.
    tiles : surfopt.workflows.tiled.TileOptions, optional
        Large inputs (or ``mode="on"``) go the tiled way (:mod:`surfopt.workflows.tiled`).

    Returns
    -------
    dict
        The report (also when no report file is written).
    """
    from ..export import write_outputs

    report, files, inputs = convert_files(
        input_path,
        output_path,
        options,
        report_path=report_path,
        picture_path=picture_path,
        progress=progress,
        tiles=tiles,
    )
    write_outputs(files, inputs=inputs)
    return report


def convert_files(
    input_path,
    output_path,
    options: ConvertOptions,
    *,
    report_path=None,
    picture_path=None,
    progress=None,
    tiles=None,
) -> tuple[dict, dict, list]:
    """:func:`convert` up to the commit: the report and every output file as bytes.

    A whole surface is read and optimized (:func:`run_method`); a raster taken by tiles
    (:mod:`surfopt.workflows.tiled`) is meshed tile by tile into the same kind of Result.
    From there both run the same encoding (:func:`encode_outputs`).

    Returns
    -------
    report : dict
    files : dict
        ``{Path: bytes}``: the meshes, their companions (``.prj``, ``.mtl`` + texture), the
        error map, the picture and the report; commit them with
        :func:`surfopt.export.files.write_outputs` (``batch`` records each one's hash).
    inputs : list of Path
        Every file the conversion read (pass to ``write_outputs(..., inputs=inputs)``).
    """
    from ..export.files import check_not_inputs
    from .tiled import TileOptions, check_tiles_out, mesh_by_tiles, tile_files, wants_tiles

    t0 = time.perf_counter()
    paths = output_paths(
        output_path,
        report_path=report_path,
        picture_path=picture_path,
        error_map=options.export.error_map,
    )
    inputs = input_files(input_path, options)
    check_not_inputs(all_outputs(paths), inputs)
    tiles = TileOptions(workers=1) if tiles is None else tiles  # Python callers, batch
    tiled = None
    if wants_tiles(input_path, options, tiles, paths["picture"], paths["mesh"]):
        folder = check_tiles_out(tiles)
        if not paths["mesh"] and folder is None:
            raise ParameterError("give -o OUT or --tiles-out DIR")
        from ..tiles import open_source

        source = open_source(input_path, kind=options.kind, **options.importer)
        check_companions(source.frame, paths, options.export, inputs)
        tiled = mesh_by_tiles(source, options, tiles, progress=progress, start=t0)
        surface, result = tiled.frame, tiled.result
        made = {"evaluation": tiled.evaluation, "keep": tiled.keep, "heights": tiled.heights}
        made["extra"] = tiled.section
    else:
        from ..io import read_surface

        surface = read_surface(input_path, kind=options.kind, **options.importer)
        check_solid(input_path, surface, options.export.solid)
        check_companions(surface, paths, options.export, inputs)
        n = checked_vertex_count(input_path, surface, options)
        result = run_method(surface, n, options, progress=progress, t0=t0)
        made = {}
    report, files = encode_outputs(surface, result, options, paths, input_path=input_path, **made)
    if tiled is not None and folder is not None:
        ext = paths["mesh"][0].suffix.lower() if paths["mesh"] else ".ply"
        files.update(tile_files(folder, ext, tiled, options, report))
        folder.mkdir(exist_ok=True)
    report["seconds_total"] = time.perf_counter() - t0
    if paths.get("report") is not None:
        from ..export import report_bytes

        files[paths["report"]] = report_bytes(report)
    return report, files, inputs


def check_solid(input_path, surface, base) -> None:
    """Refuse, before any work, a ``--solid`` base whose z would not fit a mesh file.

    Raises
    ------
    InputError
        Naming the input, e.g. ``dem.npy: --solid 1e+39 puts the base at z = -1e+39, ...``.
    """
    from ..limits import solid_problem

    if base is not None and (why := solid_problem(surface, float(base))):
        raise InputError(input_path, why)


def check_faces(input_path, surface, result, export: ExportOptions, keep=None) -> None:
    """Refuse, before anything is encoded, a mesh whose every face the export leaves out
    (over no data, or across a depth jump): a file of vertices and no faces is no mesh.

    Parameters
    ----------
    keep : ndarray of shape (m,), bool, optional
        The faces kept, when already known (default: :func:`surfopt.mesh.faces_to_keep`).

    Raises
    ------
    InputError
        Saying why, and which option keeps the faces.
    """
    if keep is None:
        if result.free_positions or (surface.valid.all() and surface.kind != "range"):
            return  # free positions: checked on the mesh; a full grid (not range): nothing is cut
        from ..mesh import faces_to_keep

        keep = faces_to_keep(
            surface,
            np.asarray(result.vertices_rc),
            result.triangles,
            max_nodata=export.max_nodata,
            max_depth_jump=export.max_depth_jump,
        )
    if len(keep) and not keep.any():
        raise InputError(input_path, _empty_mesh(surface.frame, export, len(keep)))


def _empty_mesh(surface, export: ExportOptions, faces: int) -> str:
    from ..mesh import DEFAULT_MAX_NODATA

    share = DEFAULT_MAX_NODATA if export.max_nodata is None else export.max_nodata
    jump = " or across a depth jump (--max-depth-jump)" if surface.kind == "range" else ""
    return (
        f"all {faces} faces of the mesh lie over no data{jump} (a face is left out when more "
        f"than {share:g} of its grid points are no data, --max-nodata), so the mesh file "
        "would have 0 faces; raise --max-nodata (1 keeps every face) or give more vertices"
    )


def run_method(surface, n: int, options: ConvertOptions, *, progress=None, t0=None):
    """The optimizer (or the smallest-n search of a target) on ``surface``: a ``Result``.

    With ``t0`` (the conversion's start, ``time.perf_counter``) the optimizer runs under the
    conversion's one clock (:func:`surfopt.workflows.deadline.conversion_deadline`): what the
    reading left of it, less :func:`~surfopt.workflows.deadline.encode_reserve` for the outputs
    (``--picture`` and ``--baselines`` take their own time on top)."""
    from ..optimize import DEFAULT_METHOD, optimize

    run = dict(
        method=options.method or DEFAULT_METHOD,
        seed=options.seed,
        time_limit=options.time_limit,
        max_evaluations=options.max_evaluations,
        progress=progress,
        **options.model_options(),
        **options.method_options,
    )
    if options.has_target:
        from ..optimize.target import smallest_n

        return smallest_n(
            surface,
            target_rmse=options.target_rmse,
            target_max_error=options.target_max_error,
            n_max=n,
            **run,
        )
    if t0 is not None:
        deadline = conversion_deadline(options, surface.z.size, t0)
        run.update(deadline.optimizer_keywords(encode_reserve(surface.z.size, n)))
    return optimize(surface, n, **run)


def evaluate_result(surface, result):
    """The one evaluation of a conversion's selection, with its error map (the report's
    |error| percentiles and the picture come from it)."""
    if result.free_positions:  # --positions free
        from ..optimize.free_positions import evaluation_free

        return evaluation_free(
            surface, result.vertices_rc, result.triangles, result.vertices_z, error_map=True
        )
    from ..evaluation.eq1 import evaluate

    return evaluate(
        surface, result.vertices_rc, result.triangles, vertices_z=result.vertices_z,
        error_map=True,
    )  # fmt: skip


def encode_outputs(
    surface, result, options, paths: dict, *, input_path, evaluation=None, keep=None,
    heights=None, extra=None,
):  # fmt: skip
    """Every output of one conversion as bytes (but the report's), and the report.

    The Result's ``sse`` and ``triangles`` are used as they are; the selection is evaluated
    once (:func:`evaluate_result`), unless ``evaluation`` is given.

    Parameters
    ----------
    surface : GridSurface or SurfaceFrame
        A frame (a raster meshed by tiles) comes with ``evaluation``, ``keep`` and ``heights``.
    result : Result
    options : ConvertOptions
    paths : dict
        From :func:`output_paths`.
    input_path : str or Path
    evaluation : Evaluation or TiledEvaluation, optional
    keep : ndarray of shape (m,), bool, optional
        Faces to export (default: the export's cuts, :func:`surfopt.mesh.faces_to_keep`).
    heights : ndarray of shape (n,), optional
        Vertex heights when ``result.vertices_z`` is None (default: the grid's).
    extra : dict, optional
        Report fields added last (a tiled run's ``tiles``).

    Returns
    -------
    report : dict
        Without ``seconds_total`` (the caller's clock).
    files : dict
        ``{Path: bytes}``, for :func:`surfopt.export.files.write_outputs`; the report's own
        file is the caller's to add.
    """
    from ..export import build_report, bundle

    picture = paths.get("picture")
    ev = evaluate_result(surface, result) if evaluation is None else evaluation
    if keep is None and not result.free_positions:
        from ..mesh import faces_to_keep

        keep = faces_to_keep(
            surface, np.asarray(result.vertices_rc), result.triangles,
            max_nodata=options.export.max_nodata, max_depth_jump=options.export.max_depth_jump,
        )  # fmt: skip
    if keep is not None:
        check_faces(input_path, surface, result, options.export, keep)
    exported = bundle(
        surface, result, paths["mesh"], options.export, evaluation=ev, keep=keep, heights=heights
    )
    if exported.report.get("faces_exported") == 0:  # free positions: known only here
        raise InputError(
            input_path, _empty_mesh(surface.frame, options.export, len(result.triangles))
        )
    files: dict = dict(exported.files)
    report = build_report(
        surface, result, ev, input_path=input_path, error_stats=getattr(ev, "error_stats", None)
    )
    report["sse"] = float(result.sse)
    outs = paths["mesh"]
    report["output"] = str(outs[0]) if len(outs) == 1 else [str(p) for p in outs]
    report.update(exported.report)
    if surface.frame.kind == "cylinder":  # the scan's points to the mesh, in the scan's units
        from ..mesh import result_surface_distance

        report["surface_distance"] = result_surface_distance(surface, result)
        report["caps"] = bool(surface.periodic and surface.cylinder.closed)
    if options.baselines:
        from .scoring import baselines_section

        report["baselines"] = baselines_section(surface, result, seed=options.seed)
    if picture is not None:
        from ..plots.overview import overview_png

        files[picture] = overview_png(surface, result, ev, title=Path(str(input_path)).name)
    if extra:
        report.update(extra)
    return report, files
