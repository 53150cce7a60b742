"""Our methods against the meshers and decimators users know, at the same n, by one evaluator.

Every method is scored by :func:`surfopt.evaluation.meshscore.score_mesh` (vertical error at every valid
grid point; gaps penalised and counted; folds and overlaps counted): registry methods
(``ega``, ``fga``, ``greedy``, ``pydelatin``, ``uniform``, ``random``) on their own
triangulation, quadric decimators (``fast-simplification``, ``open3d``) on theirs, each
calibrated to within 1 % of n vertices (:mod:`surfopt.baselines.decimators`).

>>> runs = compare(surface, 1000, ["greedy", "open3d"])          # doctest: +SKIP
>>> write_outputs("out/", surface, runs, input_name="dem.png")   # doctest: +SKIP
"""

from __future__ import annotations

import math

from ...baselines import decimators as external
from ...exceptions import ParameterError
from ...grid import GridSurface
from ..scoring import (
    COLUMNS,
    DEFAULT_METHODS,
    EXTERNAL,
    REPORT_BASELINES,
    Run,
    baselines_section,
    parse_methods,
    score_method,
)

__all__ = [
    "COLUMNS",
    "DEFAULT_METHODS",
    "EXTERNAL",
    "REPORT_BASELINES",
    "Run",
    "baselines_section",
    "compare",
    "describe",
    "parse_fractions",
    "parse_methods",
    "score_method",
    "sweep",
]


def parse_fractions(text) -> list[float]:
    """``"0.002,0.01"`` -> [0.002, 0.01], each in (0, 1]."""
    if text is None:
        return []
    parts = text.split(",") if isinstance(text, str) else list(text)
    out = []
    for p in parts:
        if isinstance(p, str) and not p.strip():
            continue
        try:
            f = float(p)
        except (TypeError, ValueError):
            raise ParameterError(f"--sweep: not a number: {p!r}") from None
        if not (math.isfinite(f) and 0 < f <= 1):
            raise ParameterError(f"--sweep: fractions must be in (0, 1], got {f}")
        out.append(f)
    if not out:
        raise ParameterError("--sweep: give at least one fraction")
    return sorted(set(out))


def compare(
    surface: GridSurface,
    n: int,
    methods=DEFAULT_METHODS,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    max_evaluations: int | None = None,
    z_scale=external.DEFAULT_Z_SCALE,
    error_maps: bool = True,
    log=None,
) -> list[Run]:
    """Run every method at ``n`` vertices and score them alike.

    Parameters
    ----------
    surface : GridSurface
    n : int
    methods : str or iterable of str
    seed, time_limit, max_evaluations
        For the registry methods (the same for each).
    z_scale : float or "auto"
        For the decimators.
    error_maps : bool
        Keep each run's error map (for :func:`errors_png`).
    log : callable, optional
        ``log(message)`` after each method.

    Returns
    -------
    list of Run
        In the order of ``methods``.
    """
    from ...optimize.problem import Problem

    names = parse_methods(methods)
    Problem(surface, n)  # the budget is valid for every method, or none
    mesh = external.grid_mesh(surface) if any(m in EXTERNAL for m in names) else None
    runs = []
    for m in names:
        run = score_method(
            surface,
            m,
            n,
            seed=seed,
            time_limit=time_limit,
            max_evaluations=max_evaluations,
            z_scale=z_scale,
            error_map=error_maps,
            mesh=mesh,
        )
        runs.append(run)
        if log is not None:
            log(describe(run))
    return runs


def describe(run: Run) -> str:
    """One human line about a run."""
    if not run.ok:
        return f"{run.method}: {run.status}: {run.message}"
    s = run.score
    extra = f"; {run.message}" if run.message else ""
    return (
        f"{run.method}: {s.n_vertices} vertices, SSE {s.sse:.6g}, max error {s.max_error:.4g}, "
        f"{s.gaps} gaps, {s.folds} folds ({run.seconds:.2f} s){extra}"
    )


def sweep(
    surface: GridSurface,
    fractions,
    methods=DEFAULT_METHODS,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    max_evaluations: int | None = None,
    z_scale=external.DEFAULT_Z_SCALE,
    log=None,
) -> list[dict]:
    """Error against n: every method at each fraction of the valid points.

    Returns
    -------
    list of dict
        Table rows (:data:`COLUMNS` plus ``fraction``), without error maps.
    """
    from ...optimize.problem import Problem

    names = parse_methods(methods)
    fracs = parse_fractions(fractions)
    ns = [max(3, int(round(f * surface.n_valid))) for f in fracs]
    for f, n in zip(fracs, ns):
        try:
            Problem(surface, n)
        except ParameterError as exc:
            raise ParameterError(f"--sweep: fraction {f} gives n = {n}: {exc}") from None
    rows = []
    for f, n in zip(fracs, ns):
        runs = compare(
            surface,
            n,
            names,
            seed=seed,
            time_limit=time_limit,
            max_evaluations=max_evaluations,
            z_scale=z_scale,
            error_maps=False,
            log=None if log is None else (lambda line, f=f: log(f"sweep {f:g}: {line}")),
        )
        rows.extend({"fraction": f, **run.row()} for run in runs)
    return rows
