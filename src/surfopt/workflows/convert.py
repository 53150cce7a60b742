"""One input file -> optimized mesh, report and picture: what ``convert`` and ``batch`` run."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError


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
    #: Error bounds: the smallest n meeting them (:mod:`surfopt.optimize.target`); -n /
    #: --fraction, if given, cap n.
    target_rmse: float | None = None
    target_max_error: float | None = None

    @property
    def has_target(self) -> bool:
        return self.target_rmse is not None or self.target_max_error is not None

    def model_options(self) -> dict:
        """The refinement keywords of :func:`surfopt.optimize.optimize`."""
        return {
            "triangulation": self.triangulation,
            "heights": self.heights,
            "in_loop": self.in_loop,
        }

    def budget(self, n_valid: int) -> int:
        """The vertex count for a surface with ``n_valid`` valid points (with a target and no
        -n / --fraction: ``n_valid``, the cap of the search)."""
        if self.has_target and self.n is None and self.fraction is None:
            return n_valid
        if (self.n is None) == (self.fraction is None):
            raise ParameterError("give exactly one of -n N or --fraction F")
        if self.n is not None:
            return self.n
        f = float(self.fraction)
        if not (np.isfinite(f) and 0 < f <= 1):
            raise ParameterError(f"--fraction must be in (0, 1], got {self.fraction}")
        return max(3, int(round(f * n_valid)))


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
    """Read, optimize, export. Outputs are checked writable first and written atomically.

    Parameters
    ----------
    input_path : str or Path
    output_path : str or Path, or a list of them
        Output ``.ply`` and/or ``.obj`` (the same mesh in each).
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
    from ..evaluation.eq1 import evaluate
    from ..export import MESH_WRITERS, build_report, check_writable, report_bytes, write_atomic
    from ..io import read_surface
    from ..mesh import to_mesh
    from ..optimize import DEFAULT_METHOD, optimize

    t0 = time.perf_counter()
    outs = [output_path] if isinstance(output_path, (str, Path)) else list(output_path)
    outs = [check_writable(p, tuple(MESH_WRITERS)) for p in outs if p is not None]
    from .tiled import maybe_convert_tiled

    tiled = maybe_convert_tiled(input_path, outs, options, tiles, report_path=report_path, picture_path=picture_path, progress=progress)  # fmt: skip
    if tiled is not None:
        return tiled
    if report_path is not None:
        check_writable(report_path, (".json",))
    if picture_path is not None:
        check_writable(picture_path, (".png",))
    surface = read_surface(input_path, kind=options.kind, **options.importer)
    n = options.budget(surface.n_valid)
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

        result = smallest_n(
            surface,
            target_rmse=options.target_rmse,
            target_max_error=options.target_max_error,
            n_max=n,
            **run,
        )
    else:
        result = optimize(surface, n, **run)
    ev = evaluate(
        surface,
        result.vertices_rc,
        result.triangles,
        vertices_z=result.vertices_z,
        error_map=picture_path is not None,
    )
    mesh = to_mesh(surface, result)
    encoded = [MESH_WRITERS[p.suffix.lower()](mesh, ascii=options.ascii) for p in outs]
    report = build_report(surface, result, ev, input_path=input_path)
    report["seconds_total"] = time.perf_counter() - t0
    report["output"] = str(outs[0]) if len(outs) == 1 else [str(p) for p in outs]
    report["faces_exported"] = int(len(mesh.faces))
    if options.baselines:
        from .compare import baselines_section

        report["baselines"] = baselines_section(surface, result, seed=options.seed)
    for p, data in zip(outs, encoded, strict=True):
        write_atomic(p, data)
    if report_path is not None:
        write_atomic(report_path, report_bytes(report))
    if picture_path is not None:
        from ..plots.overview import overview_png

        write_atomic(
            picture_path, overview_png(surface, result, ev, title=Path(str(input_path)).name)
        )
    return report
