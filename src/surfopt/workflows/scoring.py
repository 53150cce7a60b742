"""One method run and scored at a vertex count: what ``compare`` tabulates and what the
``convert --baselines`` report section holds.

Every method is scored by :func:`surfopt.evaluation.meshscore.score_mesh` (vertical error at
every valid grid point; gaps penalised and counted; folds and overlaps counted): registry
methods (``ega``, ``fga``, ``greedy``, ``pydelatin``, ``uniform``, ``random``) on their own
triangulation, quadric decimators (``fast-simplification``, ``open3d``) on theirs, each
calibrated to within 1 % of n vertices (:mod:`surfopt.baselines.decimators`). Both
applications import it from here, neither from the other.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..baselines import decimators as external
from ..evaluation.meshscore import MeshScore, grid_vertices, score_mesh
from ..exceptions import ParameterError
from ..grid import GridSurface

EXTERNAL = tuple(external.DECIMATORS)
DEFAULT_METHODS = (
    "ega",
    "ega+free",  # --quality best: vertices off the grid, searched under DDT + LSQ
    "ega+paper",
    "fga",
    "greedy",
    "pydelatin",
    "fast-simplification",
    "open3d",
    "uniform",
    "random",
)
#: Methods the ``convert --baselines`` report section compares against.
REPORT_BASELINES = ("fast-simplification", "greedy", "pydelatin")

COLUMNS = (
    "method",
    "status",
    "n_requested",
    "vertices",
    "sse",
    "rmse",
    "max_error",
    "gaps",
    "gap_sse",
    "folds",
    "overlaps",
    "seconds",
    "calibration_seconds",
    "sse_vs_best",
    "surface_mean",
    "surface_rms",
    "surface_max",
    "message",
)


@dataclass
class Run:
    """One method's attempt at ``n_requested`` vertices.

    Attributes
    ----------
    method : str
    n_requested : int
    status : {"ok", "skipped", "failed"}
    message : str
        Why it was skipped or failed, or a note (e.g. vertex count outside 1 %).
    score : MeshScore or None
    seconds : float
        The method's own run time (for decimators the last, kept run, without calibration).
    vertices : ndarray of shape (k, 3), float64, or None
        ``(col, row, z)``.
    triangles : ndarray of shape (m, 3), int64, or None
    info : dict
    """

    method: str
    n_requested: int
    status: str
    message: str = ""
    score: MeshScore | None = None
    seconds: float = float("nan")
    vertices: np.ndarray | None = None
    triangles: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    #: Cylindrical scans: distance from the scan's points to the mesh (mean, rms, max).
    surface_distance: dict | None = None

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def row(self) -> dict:
        """The table row (numbers as Python scalars, None where not measured)."""
        r = dict.fromkeys(COLUMNS)
        r.update(method=self.method, status=self.status, n_requested=self.n_requested)
        r["message"] = self.message
        if self.score is not None:
            s = self.score
            r.update(
                vertices=s.n_vertices,
                sse=s.sse,
                rmse=s.rmse,
                max_error=s.max_error,
                gaps=s.gaps,
                gap_sse=s.gap_sse,
                folds=s.folds,
                overlaps=s.overlaps,
            )
        if math.isfinite(self.seconds):
            r["seconds"] = self.seconds
        r["calibration_seconds"] = self.info.get("calibration_seconds")
        if self.surface_distance is not None:
            d = self.surface_distance
            r.update(surface_mean=d["mean"], surface_rms=d["rms"], surface_max=d["max"])
        return r


def parse_methods(methods) -> list[str]:
    """``"a,b"`` or an iterable -> validated list of names (unknown names are an error)."""
    from ..optimize import registry

    names = [m.strip() for m in methods.split(",")] if isinstance(methods, str) else list(methods)
    names = [m for m in names if m]
    if not names:
        raise ParameterError("--methods: give at least one method")
    try:
        known = set(registry.names())
    except Exception:  # a broken optimizer module must not stop the baselines
        known = set()
    known |= set(EXTERNAL) | {"greedy", "pydelatin", "uniform", "random"}
    for m in names:
        if "+" in m:  # a registry method with modifiers beyond the paper's model: greedy+ddt+lsq
            from ..optimize.spec import parse_spec

            base, _ = parse_spec(m)
            if base in EXTERNAL or base not in known:
                raise ParameterError(
                    f"--methods: {m!r}: +ddt/+lsq/+loop apply to registry methods, not {base!r}"
                )
            continue
        if m not in known:
            raise ParameterError(
                f"--methods: unknown method {m!r}; choose from {', '.join(sorted(known))}"
            )
    return list(dict.fromkeys(names))


def score_method(
    surface: GridSurface,
    method: str,
    n: int,
    *,
    seed: int = 0,
    time_limit: float | None = None,
    max_evaluations: int | None = None,
    z_scale=external.DEFAULT_Z_SCALE,
    error_map: bool = False,
    mesh=None,
) -> Run:
    """Run and score one method; never raises for a method's own failure (recorded instead).

    Parameters
    ----------
    surface : GridSurface
    method : str
        A registry method or one of :data:`EXTERNAL`.
    n : int
    seed, time_limit, max_evaluations
        For registry methods.
    z_scale : float or "auto"
        For decimators (see :mod:`surfopt.baselines.decimators`).
    error_map : bool
        Keep the error map in the score (for pictures).
    mesh : (vertices, triangles), optional
        The grid mesh, shared between decimators.
    """
    try:
        if method in EXTERNAL:
            why = external.available(method)
            if why:
                return Run(method, n, "skipped", why)
            d = external.decimate_to(surface, n, method, z_scale=z_scale, mesh=mesh)
            info = {
                "target_faces": d.target_faces,
                "runs": d.runs,
                "calibration_seconds": d.calibration_seconds,
                "z_scale": d.z_scale,
            }
            if not d.within_tolerance:
                # Scoring a mesh with many more (or fewer) vertices than n would not be a
                # comparison at equal n.
                why = "it stalls above its target" if d.stalled else "calibration ran out"
                msg = (
                    f"no target gives {n} vertices within 1 % ({why}); closest run: "
                    f"{d.n_vertices} vertices for target {d.target_faces} faces"
                )
                return Run(method, n, "failed", msg, info=info)
            score = score_mesh(surface, d.vertices, d.triangles, error_map=error_map)
            run = Run(method, n, "ok", "", score, d.seconds, d.vertices, d.triangles, info)
            run.surface_distance = _scan_distance(surface, d.vertices, d.triangles)
            return run
        from ..optimize import optimize, registry
        from ..optimize.spec import parse_spec

        base, model = parse_spec(method)  # "greedy+ddt+lsq" -> greedy with the richer model
        if base not in registry.names():
            return Run(method, n, "skipped", f"method {base!r} is not registered in this build")
        t0 = time.perf_counter()
        result = optimize(
            surface,
            n,
            method=base,
            seed=seed,
            time_limit=time_limit,
            max_evaluations=max_evaluations,
            **model,
        )
        secs = time.perf_counter() - t0
        verts = grid_vertices(surface, result)
        tris = np.asarray(result.triangles, dtype=np.int64)
        if surface.periodic:  # triangles across the seam: scored on the cylinder
            score = _periodic_score(surface, result, error_map)
        else:
            score = score_mesh(surface, verts, tris, error_map=error_map)
        info = {"evaluations": int(result.evaluations), **dict(result.info)}
        run = Run(method, n, "ok", "", score, secs, verts, tris, info)
        if surface.kind == "cylinder":
            from ..mesh import result_surface_distance

            run.surface_distance = result_surface_distance(surface, result)
        return run
    except Exception as exc:  # one method's failure is a row of the table, not the end
        text = str(exc).strip().splitlines()
        return Run(method, n, "failed", f"{type(exc).__name__}: {text[0] if text else ''}"[:200])


def _scan_distance(surface: GridSurface, vertices, triangles) -> dict | None:
    """Surface distance of a ``(col, row, z)`` mesh of a cylinder grid (None otherwise)."""
    f = surface.cylinder
    if surface.kind != "cylinder" or f is None or f.scan_points is None:
        return None
    from ..evaluation.surface import surface_distance
    from ..mesh import world_coordinates

    v = np.asarray(vertices, dtype=np.float64)
    world = world_coordinates(surface, v[:, 1], v[:, 0], v[:, 2])
    return surface_distance(f.scan_points, world, triangles)


def _periodic_score(surface: GridSurface, result, error_map: bool) -> MeshScore:
    """A MeshScore of a grid result on a full-turn cylinder, from the periodic Eq. (1)."""
    from ..evaluation.eq1 import evaluate

    ev = evaluate(
        surface, result.vertices_rc, result.triangles, vertices_z=result.vertices_z,
        error_map=error_map,
    )  # fmt: skip
    return MeshScore(
        sse=ev.sse,
        rmse=ev.rmse,
        max_error=ev.max_error,
        valid_points=ev.valid_points,
        n_vertices=int(len(result.vertices_rc)),
        n_triangles=int(len(result.triangles)),
        gaps=ev.uncovered,
        gap_sse=0.0,
        folds=0,
        overlaps=0,
        degenerate=0,
        error_map=ev.error_map,
        gap_mask=None,
    )


def baselines_section(
    surface: GridSurface,
    result,
    *,
    methods=REPORT_BASELINES,
    seed: int = 0,
    z_scale=external.DEFAULT_Z_SCALE,
) -> dict:
    """Figures of the baselines at our vertex count, and our SSE's ratio to each.

    Parameters
    ----------
    surface : GridSurface
    result : Result
        Our optimized mesh.
    methods : iterable of str
    seed : int

    Returns
    -------
    dict
        ``{"n", "scoring", "ours": {...}, "methods": {name: {status, sse, rmse, max_error,
        vertices, gaps, folds, overlaps, seconds, ours_over_theirs_sse, message}}}``; every
        value JSON-ready (None where not measured).
    """
    from ..evaluation.meshscore import score_result

    n = int(result.n_vertices)
    ours = score_result(surface, result)
    mesh = external.grid_mesh(surface) if any(m in EXTERNAL for m in methods) else None
    section = {
        "n": n,
        "scoring": "surfopt.evaluation.meshscore: vertical error at every valid grid point; gaps "
        "penalised with the nearest covered point's mesh height",
        "ours": {"method": result.method, **ours.as_dict()},
        "methods": {},
    }
    for m in parse_methods(methods):
        if m == result.method:
            continue
        run = score_method(surface, m, n, seed=seed, z_scale=z_scale, mesh=mesh)
        entry = {"status": run.status, "message": run.message or None}
        if run.ok:
            entry.update(run.score.as_dict())
            entry["seconds"] = float(run.seconds)
            if "calibration_seconds" in run.info:
                entry["calibration_seconds"] = float(run.info["calibration_seconds"])
            entry["ours_over_theirs_sse"] = (
                float(ours.sse / run.score.sse) if run.score.sse > 0 else None
            )
        section["methods"][m] = entry
    return section
