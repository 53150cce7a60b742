"""One input file -> optimized mesh, report and picture: what ``convert`` and ``batch`` run."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import InputError, ParameterError
from ..export.bundle import ExportOptions


@dataclass
class ConvertOptions:
    """Everything ``surfopt convert`` takes besides the input and output paths.

    ``n`` or ``fraction`` (of the valid points) sets the budget; ``importer`` holds the importer
    options (``z_scale``, ``spacing``, ``depth_scale``, ...), passed to ``read_surface``.
    """

    n: int | None = None
    fraction: float | None = None
    method: str | None = None
    seed: int = 0
    time_limit: float | None = None
    max_evaluations: int | None = None
    kind: str = "auto"
    ascii: bool = False
    importer: dict = field(default_factory=dict)
    method_options: dict = field(default_factory=dict)
    #: Also run the baselines (fast-simplification, greedy, pydelatin) at the same n and add
    #: their figures, and our SSE's ratio to each, to the report (``baselines`` section).
    baselines: bool = False
    #: Beyond the paper's model (:mod:`surfopt.optimize.refine`): "delaunay" or "ddt" (flips).
    triangulation: str = "delaunay"
    #: "grid" or "lsq" (least-squares vertex heights).
    heights: str = "grid"
    #: Seconds of selection exchanges under that model, after the method (None: off).
    in_loop: float | None = None
    #: "grid" or "free" (vertices off the grid points, :mod:`surfopt.optimize.free_positions`).
    positions: str = "grid"
    #: Error bounds: the smallest n meeting them (:mod:`surfopt.optimize.target`); -n /
    #: --fraction, if given, cap n.
    target_rmse: float | None = None
    target_max_error: float | None = None
    #: How the mesh is exported (origin offset, solid, colour, error map, face cuts).
    export: ExportOptions = field(default_factory=ExportOptions)

    def __post_init__(self):
        # Checked here, when the options are made (before any file is read), so a bad option
        # gets its own message instead of one about the surface it was applied to.
        if self.n is not None and self.fraction is not None:
            raise ParameterError("give exactly one of -n N or --fraction F, not both")
        if self.fraction is not None:
            f = float(self.fraction)
            if not (np.isfinite(f) and 0 < f <= 1):
                raise ParameterError(f"--fraction must be in (0, 1], got {f:g}")
        if self.time_limit is not None:
            t = float(self.time_limit)
            if not (np.isfinite(t) and t > 0):
                # a conversion's limit is shortened by what reading took; 0 or less would
                # silently become "the greedy mesh", which nobody asks for by a time limit
                raise ParameterError(
                    f"--time-limit must be a positive number of seconds, got {t:g}"
                )
        if self.max_evaluations is not None and not int(self.max_evaluations) >= 1:
            raise ParameterError(
                f"--max-evaluations must be at least 1, got {self.max_evaluations}"
            )

    @property
    def has_target(self) -> bool:
        return self.target_rmse is not None or self.target_max_error is not None

    def model_options(self) -> dict:
        """The refinement keywords of :func:`surfopt.optimize.optimize`."""
        return {
            "triangulation": self.triangulation,
            "heights": self.heights,
            "in_loop": self.in_loop,
            "positions": self.positions,
        }

    def budget(self, n_valid: int) -> int:
        """The vertex count for a surface with ``n_valid`` valid points (with a target and no
        -n / --fraction: ``n_valid``, the cap of the search).

        ``--fraction`` gives ``round(fraction * n_valid)`` as it is, also below 3:
        :func:`checked_budget` says what that n is short of."""
        if self.has_target and self.n is None and self.fraction is None:
            return n_valid
        if (self.n is None) == (self.fraction is None):
            raise ParameterError("give exactly one of -n N or --fraction F")
        if self.n is not None:
            return self.n
        return int(round(float(self.fraction) * n_valid))


def input_files(input_path, options: ConvertOptions) -> list[Path]:
    """Every file a conversion reads: the input and any importer option naming a file
    (``intrinsics``, and whatever the importers add)."""
    out = [Path(str(input_path))]
    if options.export.color is not None:
        out.append(Path(os.fspath(options.export.color)))
    for v in options.importer.values():
        if isinstance(v, (str, os.PathLike)) and os.path.isfile(v):
            out.append(Path(os.fspath(v)))
    return out


def output_paths(output_path, *, report_path=None, picture_path=None, error_map=None) -> dict:
    """The checked output names of one conversion, by role.

    Returns
    -------
    dict
        ``{"mesh": [Path, ...], "report": Path or None, "picture": Path or None,
        "error_map": Path or None}``.
    """
    from ..export import MESH_WRITERS, check_writable
    from ..export.raster import ERROR_MAP_EXTENSIONS

    outs = [output_path] if isinstance(output_path, (str, os.PathLike)) else list(output_path)
    return {
        "mesh": [check_writable(p, tuple(MESH_WRITERS)) for p in outs if p is not None],
        "report": None if report_path is None else check_writable(report_path, (".json",)),
        "picture": None if picture_path is None else check_writable(picture_path, (".png",)),
        "error_map": None if error_map is None else check_writable(error_map, ERROR_MAP_EXTENSIONS),
    }


def checked_budget(input_path, surface, options: ConvertOptions) -> int:
    """The vertex count for ``surface``, checked against it; errors name the file.

    Raises
    ------
    InputError
        When -n / --fraction cannot be met on this surface (too many, or fewer than its hull).
    """
    from ..optimize.problem import Problem, hull_points

    try:
        n = options.budget(surface.n_valid)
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
    from ..export import check_writable, companion_paths
    from ..export.files import check_not_inputs
    from ..io import read_surface

    t0 = time.perf_counter()
    paths = output_paths(
        output_path,
        report_path=report_path,
        picture_path=picture_path,
        error_map=options.export.error_map,
    )
    inputs = input_files(input_path, options)
    check_not_inputs(_all_outputs(paths), inputs)
    from .tiled import maybe_convert_tiled

    tiled = maybe_convert_tiled(
        input_path,
        paths["mesh"],
        options,
        tiles,
        report_path=report_path,
        picture_path=picture_path,
        progress=progress,
    )
    if tiled is not None:
        return (*tiled, inputs)
    surface = read_surface(input_path, kind=options.kind, **options.importer)
    check_solid(input_path, surface, options.export.solid)
    companions = companion_paths(surface, paths["mesh"], export_options(options))
    for q in companions:
        check_writable(q)
    # companion_paths lists the meshes (and the error map) again, with their sidecars: only
    # the sidecars are new (o.ply and o.obj share one o.prj), and one that is also the
    # picture or the report would be overwritten by it
    own = {*paths["mesh"], paths["error_map"]}
    sidecars = list(dict.fromkeys(q for q in companions if q not in own))
    _check_sidecars(paths, sidecars)
    check_not_inputs([*_all_outputs(paths), *sidecars], inputs)
    n = checked_budget(input_path, surface, options)
    result = run_method(surface, n, options, progress=progress, t0=t0)
    report, files = encode_outputs(surface, result, options, paths, input_path=input_path, t0=t0)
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


def check_faces(input_path, surface, result, export: ExportOptions) -> None:
    """Refuse, before anything is encoded, a mesh whose every face the export leaves out
    (over no data, or across a depth jump): a file of vertices and no faces is no mesh.

    Raises
    ------
    InputError
        Saying why, and which option keeps the faces.
    """
    from ..mesh import faces_to_keep

    rc = np.asarray(result.vertices_rc)
    if rc.dtype.kind == "f" or (surface.valid.all() and surface.kind != "range"):
        return  # free positions: checked on the mesh; a full grid (not range): nothing is cut
    keep = faces_to_keep(
        surface,
        rc,
        result.triangles,
        max_nodata=export.max_nodata,
        max_depth_jump=export.max_depth_jump,
    )
    if len(keep) and not keep.any():
        raise InputError(input_path, _empty_mesh(surface, export, len(keep)))


def _empty_mesh(surface, export: ExportOptions, faces: int) -> str:
    from ..mesh import DEFAULT_MAX_NODATA

    share = DEFAULT_MAX_NODATA if export.max_nodata is None else export.max_nodata
    jump = " or across a depth jump (--max-depth-jump)" if surface.kind == "range" else ""
    return (
        f"all {faces} faces of the mesh lie over no data{jump} (a face is left out when more "
        f"than {share:g} of its grid points are no data, --max-nodata), so the mesh file "
        "would have 0 faces; raise --max-nodata (1 keeps every face) or give more vertices"
    )


def export_options(options: ConvertOptions) -> ExportOptions:
    """The export options of a conversion (``--ascii`` included)."""
    import dataclasses

    if options.ascii and not options.export.ascii:
        return dataclasses.replace(options.export, ascii=True)
    return options.export


#: What each sidecar of a mesh is, by suffix, for the message of :func:`_check_sidecars`.
SIDECAR_ROLES = {".prj": "projection file", ".mtl": "material file", ".png": "texture"}


def _check_sidecars(paths: dict, sidecars: list) -> None:
    """Refuse a named output (picture, report, error map) that is one of the files written
    beside a mesh (``.prj``, ``.mtl``, texture), which it would silently replace."""
    from ..export.files import check_not_inputs

    named = {"--picture": paths["picture"], "--report": paths["report"]}
    named["--error-map"] = paths.get("error_map")
    for option, out in named.items():
        if out is None:
            continue
        for q in sidecars:
            try:
                check_not_inputs([out], [q])  # same file: path, inode or case-folded name
            except ParameterError:
                role = SIDECAR_ROLES.get(q.suffix.lower(), "companion file")
                mesh = next((m for m in paths["mesh"] if m.with_suffix(q.suffix) == q), None)
                raise ParameterError(
                    f"{out}: {option} would overwrite the {role} of {mesh or 'the mesh'} "
                    f"({q}); choose another name"
                ) from None


def _all_outputs(paths: dict) -> list[Path]:
    extra = (paths["report"], paths["picture"], paths.get("error_map"))
    return [*paths["mesh"], *(p for p in extra if p is not None)]


def run_method(surface, n: int, options: ConvertOptions, *, progress=None, t0=None):
    """The optimizer (or the smallest-n search of a target) on ``surface``: a ``Result``.

    With ``t0`` (the conversion's start, ``time.perf_counter``), the time limit, or ``ega``'s
    default cap, is the whole conversion's: the optimizer gets what the reading left of it,
    less :func:`encode_reserve` for the outputs (``--picture`` and ``--baselines`` take their
    own time on top)."""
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
    if t0 is not None and not options.has_target:
        _conversion_budget(run, surface, n, t0)
    if options.has_target:
        from ..optimize.target import smallest_n

        return smallest_n(
            surface,
            target_rmse=options.target_rmse,
            target_max_error=options.target_max_error,
            n_max=n,
            **run,
        )
    return optimize(surface, n, **run)


#: What a conversion keeps from its time limit for encoding the mesh and the report: 50 ms,
#: 40 ns per grid point (the evaluation with its error map) and 2 us per vertex.
ENCODE_RESERVE = (0.05, 4e-8, 2e-6)


def encode_reserve(n_points: int, n: int) -> float:
    """Seconds kept for :func:`encode_outputs` (see :data:`ENCODE_RESERVE`)."""
    base, per_point, per_vertex = ENCODE_RESERVE
    return base + per_point * n_points + per_vertex * n


def _conversion_budget(run: dict, surface, n: int, t0: float) -> None:
    """Shorten ``run``'s time limit (or ega's default cap) by the conversion's time so far and
    :func:`encode_reserve` (see :func:`run_method`)."""
    from ..optimize.ega.workers import default_search_limit

    def left(limit):
        spent = time.perf_counter() - t0
        return max(limit - spent - encode_reserve(surface.z.size, n), 1e-3)

    if run["time_limit"] is not None:
        run["time_limit"] = left(run["time_limit"])
    elif run["max_evaluations"] is None and run["method"] == "ega":
        run["default_time_limit"] = left(
            run.get("default_time_limit") or default_search_limit(surface.z.size)
        )


def encode_outputs(surface, result, options, paths: dict, *, input_path, t0=None):
    """Every output of one conversion as bytes, and the report.

    The Result's ``sse`` and ``triangles`` are used as they are; the selection is evaluated
    once, for the report's max error (and the picture's error map when one is asked for).

    Parameters
    ----------
    surface : GridSurface
    result : Result
    options : ConvertOptions
    paths : dict
        From :func:`output_paths`.
    input_path : str or Path

    Returns
    -------
    report : dict
    files : dict
        ``{Path: bytes}``, for :func:`surfopt.export.files.write_outputs`. Writers of further
        outputs (sidecars) add their entries here.
    """
    from ..evaluation.eq1 import evaluate
    from ..export import build_report, bundle, report_bytes

    picture = paths.get("picture")
    if np.asarray(result.vertices_rc).dtype.kind == "f":  # free positions (--positions free)
        from ..optimize.free_positions import evaluation_free

        ev = evaluation_free(
            surface, result.vertices_rc, result.triangles, result.vertices_z, error_map=True
        )
    else:
        ev = evaluate(
            surface,
            result.vertices_rc,
            result.triangles,
            vertices_z=result.vertices_z,
            error_map=True,  # cheap, and the report's |error| percentiles come from it
        )
    check_faces(input_path, surface, result, options.export)
    exported = bundle(surface, result, paths["mesh"], export_options(options), evaluation=ev)
    if exported.report.get("faces_exported") == 0:  # free positions: known only here
        raise InputError(input_path, _empty_mesh(surface, options.export, len(result.triangles)))
    files: dict = dict(exported.files)
    report = build_report(surface, result, ev, input_path=input_path)
    report["sse"] = float(result.sse)
    outs = paths["mesh"]
    report["output"] = str(outs[0]) if len(outs) == 1 else [str(p) for p in outs]
    report.update(exported.report)
    if surface.kind == "cylinder":  # the scan's points to the mesh, in the scan's units
        from ..mesh import result_surface_distance

        report["surface_distance"] = result_surface_distance(surface, result)
        report["caps"] = bool(surface.periodic and surface.cylinder.closed)
    if options.baselines:
        from .compare import baselines_section

        report["baselines"] = baselines_section(surface, result, seed=options.seed)
    if picture is not None:
        from ..plots.overview import overview_png

        files[picture] = overview_png(surface, result, ev, title=Path(str(input_path)).name)
    report["seconds_total"] = 0.0 if t0 is None else time.perf_counter() - t0
    if paths.get("report") is not None:
        files[paths["report"]] = report_bytes(report)
    return report, files
