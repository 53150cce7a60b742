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

import csv
import io
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..baselines import decimators as external
from ..evaluation.meshscore import MeshScore, grid_vertices, score_mesh
from ..exceptions import InputError, ParameterError
from ..grid import GridSurface

EXTERNAL = tuple(external.DECIMATORS)
DEFAULT_METHODS = (
    "ega",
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


def run_method(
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
            return Run(method, n, "ok", "", score, d.seconds, d.vertices, d.triangles, info)
        from ..optimize import optimize, registry
        from ..optimize.spec import parse_spec

        base, model = parse_spec(method)  # "greedy+ddt+lsq" -> greedy with the richer model
        if base not in registry.names():
            return Run(method, n, "skipped", f"method {base!r} is not registered in this build")
        _warm_up(method)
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
        score = score_mesh(surface, verts, tris, error_map=error_map)
        info = {"evaluations": int(result.evaluations), **dict(result.info)}
        return Run(method, n, "ok", "", score, secs, verts, tris, info)
    except Exception as exc:  # one method's failure is a row of the table, not the end
        text = str(exc).strip().splitlines()
        return Run(method, n, "failed", f"{type(exc).__name__}: {text[0] if text else ''}"[:200])


_WARM: set = set()


def _warm_up(method: str) -> None:
    """Run ``method`` once on a tiny grid, so its timing leaves out one-time JIT compilation."""
    if method in _WARM:
        return
    _WARM.add(method)
    from ..optimize import optimize
    from ..optimize.spec import parse_spec

    rng = np.random.default_rng(0)
    tiny = GridSurface.from_array(rng.normal(size=(12, 12)).cumsum(0))
    try:
        base, model = parse_spec(method)
        if "in_loop" in model:
            model["in_loop"] = 0.2
        optimize(tiny, 10, method=base, time_limit=0.5, max_evaluations=200, **model)
    except Exception:  # the real run will report the failure
        pass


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
    from ..optimize.problem import Problem

    names = parse_methods(methods)
    Problem(surface, n)  # the budget is valid for every method, or none
    mesh = external.grid_mesh(surface) if any(m in EXTERNAL for m in names) else None
    runs = []
    for m in names:
        run = run_method(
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
    from ..optimize.problem import Problem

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


def table_rows(runs) -> list[dict]:
    """Rows of :data:`COLUMNS`, with ``sse_vs_best`` = SSE / the best SSE among the runs."""
    rows = [r.row() for r in runs]
    best = min((r["sse"] for r in rows if r["sse"] is not None), default=None)
    for r in rows:
        if r["sse"] is not None and best is not None:
            r["sse_vs_best"] = (r["sse"] / best) if best > 0 else (1.0 if r["sse"] == 0 else None)
    return rows


def csv_text(rows, columns=COLUMNS) -> str:
    """CSV of table rows (empty cells where not measured; full precision)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    return buf.getvalue()


def _fmt(v, kind="g"):
    if v is None:
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if kind == "s":
        return f"{v:.2f}"
    if kind == "r":
        return f"{v:.3f}"
    return f"{v:.4g}"


def markdown_table(rows) -> str:
    """The Markdown table: one line per method, skipped and failed methods included."""
    head = (
        "| method | SSE | SSE of gaps | RMSE | max error | vertices | gaps | folds | overlaps "
        "| seconds | SSE / best |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"| {r['method']} | {r['status']} |" + " |" * 9)
            continue
        secs = _fmt(r["seconds"], "s")
        if r.get("calibration_seconds") is not None:
            secs += f" (+{r['calibration_seconds'] - r['seconds']:.1f} calibration)"
        lines.append(
            f"| {r['method']} | {_fmt(r['sse'])} | {_fmt(r['gap_sse'])} | {_fmt(r['rmse'])} | "
            f"{_fmt(r['max_error'])} | "
            f"{r['vertices']} | {r['gaps']} | {r['folds']} | {r['overlaps']} | {secs} | "
            f"{_fmt(r['sse_vs_best'], 'r')} |"
        )
    return "\n".join(lines) + "\n"


SCORING_NOTE = """\
Scoring (`surfopt.evaluation.meshscore`, the same for every method): vertical error `z - mesh` at every
valid grid point, where a point takes the height of the triangle whose (x, y) projection covers
it. *gaps*: valid grid points no triangle covers; each is penalised with the mesh height of the
nearest covered grid point (its squared error is in the SSE). *folds*: triangles oriented against
the mesh's net (x, y) orientation; *overlaps*: valid points covered by more than one triangle
(scored with the worst of them). *seconds*: the method's own run, after a warm-up on a tiny
grid (no JIT compilation); a decimator's target face count is calibrated until its vertex count
is within 1 % of n, and the calibration runs are shown apart."""


def markdown_report(
    surface: GridSurface,
    runs,
    *,
    input_name: str = "",
    command: str | None = None,
    settings: dict | None = None,
    pictures=(),
) -> str:
    """``compare.md``: what was compared, the table, notes on skipped methods, the pictures."""
    rows = table_rows(runs)
    n = runs[0].n_requested if runs else 0
    H, W = surface.shape
    out = [f"# surfopt compare: {input_name or 'surface'}", ""]
    out.append(
        f"{H}×{W} grid, {surface.n_valid} valid points, n = {n} vertices "
        f"({100.0 * n / surface.n_valid:.2g} % of the valid points)."
    )
    if settings:
        out.append("Settings: " + ", ".join(f"{k} = {v}" for k, v in settings.items()) + ".")
    if command:
        out += ["", "```", command, "```"]
    out += ["", markdown_table(rows)]
    notes = [f"- **{r.method}** ({r.status}): {r.message}" for r in runs if r.message]
    if notes:
        out += ["Notes:", *notes, ""]
    out += [SCORING_NOTE, ""]
    for p in pictures:
        out.append(f"![{Path(p).stem}]({Path(p).name})")
    return "\n".join(out).rstrip() + "\n"


# ---------------------------------------------------------------------------------------------
# Pictures


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    """PNG bytes, quantised to a 256-colour palette: error maps of a few hundred thousand
    points otherwise make multi-megabyte files for the docs."""
    from PIL import Image

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=fig.dpi)
    _plt().close(fig)
    buf.seek(0)
    img = Image.open(buf).convert("RGB").quantize(colors=256)
    out = io.BytesIO()
    img.save(out, format="PNG", optimize=True)
    return out.getvalue()


def _panels(k: int, aspect: float, width: float = 4.2):
    plt = _plt()
    cols = min(4, max(1, k))
    rows = int(math.ceil(k / cols))
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(width * cols, width * aspect * rows + 0.9),
        squeeze=False,
        constrained_layout=True,
        dpi=90,
    )
    for ax in axes.ravel()[k:]:
        ax.axis("off")
    return fig, axes.ravel()[:k]


def meshes_png(surface: GridSurface, runs, *, title: str = "") -> bytes:
    """The meshes side by side: the height image with each mesh's (x, y) edges over it."""
    from matplotlib.tri import Triangulation

    ok = [r for r in runs if r.ok]
    H, W = surface.shape
    fig, axes = _panels(max(1, len(ok)), H / W)
    zimg = np.ma.masked_invalid(surface.z)
    for ax, r in zip(axes, ok):
        ax.imshow(zimg, cmap="terrain", interpolation="nearest")
        v = r.vertices
        tri = Triangulation(v[:, 0], v[:, 1], r.triangles)
        lw = float(np.clip(25.0 / np.sqrt(max(len(v), 1)), 0.1, 0.6))
        ax.triplot(tri, color="k", lw=lw, alpha=0.8)
        ax.set_xlim(-0.5, W - 0.5)
        ax.set_ylim(H - 0.5, -0.5)
        ax.set_title(f"{r.method}: {r.score.n_vertices} vertices", fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    if title:
        fig.suptitle(title)
    return _png(fig)


def errors_png(surface: GridSurface, runs, *, title: str = "") -> bytes:
    """Error maps ``z - mesh`` on one colour scale; gap points in magenta."""
    from matplotlib.colors import ListedColormap

    ok = [r for r in runs if r.ok and r.score.error_map is not None]
    H, W = surface.shape
    fig, axes = _panels(max(1, len(ok)), H / W)
    lims = [np.nanpercentile(np.abs(r.score.error_map), 99.5) for r in ok]
    lim = float(max([v for v in lims if np.isfinite(v)] or [1.0])) or 1.0
    im = None
    for ax, r in zip(axes, ok):
        s = r.score
        im = ax.imshow(s.error_map, cmap="RdBu_r", vmin=-lim, vmax=lim, interpolation="nearest")
        if s.gaps:
            ax.imshow(
                np.ma.masked_where(~s.gap_mask, np.ones((H, W))),
                cmap=ListedColormap(["magenta"]),
                interpolation="nearest",
            )
        ax.set_title(
            f"{r.method}: SSE {s.sse:.3g}, max {s.max_error:.3g}\n{s.gaps} gaps, {s.folds} folds",
            fontsize=9,
        )
        ax.set_xticks([])
        ax.set_yticks([])
    if im is not None:
        fig.colorbar(im, ax=list(axes), shrink=0.7, label="z - mesh (gaps magenta)")
    if title:
        fig.suptitle(title)
    return _png(fig)


def sweep_png(rows, *, title: str = "") -> bytes:
    """SSE against n, log-log, one line per method."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 5), constrained_layout=True, dpi=110)
    for m in dict.fromkeys(r["method"] for r in rows):
        pts = sorted(
            (r["vertices"], r["sse"]) for r in rows if r["method"] == m and r["status"] == "ok"
        )
        pts = [(k, e) for k, e in pts if e and e > 0]
        if pts:
            k, e = zip(*pts)
            ax.loglog(k, e, "o-", label=m, ms=4)
    ax.set_xlabel("vertices")
    ax.set_ylabel("SSE (gaps penalised)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return _png(fig)


# ---------------------------------------------------------------------------------------------
# Files


def prepare_output_dir(path) -> Path:
    """Check (before any work) that ``path`` is or can become a writable folder."""
    import os

    p = Path(os.fspath(path))
    if p.exists() and not p.is_dir():
        raise InputError(p, "exists and is not a folder")
    parent = p if p.exists() else (p.parent if str(p.parent) else Path("."))
    if not parent.is_dir():
        raise InputError(p, f"cannot be created: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(p, f"cannot be written: folder {parent} is not writable")
    return p


def write_outputs(
    out_dir,
    surface: GridSurface,
    runs,
    *,
    sweep_rows=None,
    input_name: str = "",
    command: str | None = None,
    settings: dict | None = None,
    pictures: bool = True,
) -> list[Path]:
    """Write ``compare.md``, ``compare.csv`` and the pictures into ``out_dir``, atomically each.

    Returns
    -------
    list of Path
        The files written.
    """
    from ..export import write_atomic

    out = prepare_output_dir(out_dir)
    out.mkdir(exist_ok=True)
    files: dict[str, bytes] = {}
    label = input_name or "surface"
    if pictures:
        files["meshes.png"] = meshes_png(surface, runs, title=f"{label}: meshes")
        files["errors.png"] = errors_png(surface, runs, title=f"{label}: error maps")
        if sweep_rows:
            files["sweep.png"] = sweep_png(sweep_rows, title=f"{label}: error against n")
    if sweep_rows:
        files["sweep.csv"] = csv_text(sweep_rows, ("fraction", *COLUMNS)).encode()
    files["compare.csv"] = csv_text(table_rows(runs)).encode()
    pics = [name for name in files if name.endswith(".png")]
    files["compare.md"] = markdown_report(
        surface, runs, input_name=input_name, command=command, settings=settings, pictures=pics
    ).encode()
    return [write_atomic(out / name, data) for name, data in files.items()]


# ---------------------------------------------------------------------------------------------
# The report section of ``convert --baselines``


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
        run = run_method(surface, m, n, seed=seed, z_scale=z_scale, mesh=mesh)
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
