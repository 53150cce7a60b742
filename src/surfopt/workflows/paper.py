"""The paper's three experiments, EGA against FGA (Huang & Ho §5), with their figures.

* ``matching`` (§5.1): select the 34 ones of a 16x16 binary target; fitness = mismatched cells.
* ``function`` (§5.2): ``z = -0.5 x exp(-(x^2 + y^2))`` on a 30x30 grid over [-2.5, 2.5]^2,
  n = 160 with the four corners fixed; fitness = Eq. (1).
* ``face`` (§5.3): a 40x40 depth grid of the real face scan ``face000.ply`` (see
  ``data_gen/paper_data.py``), n = 200, corners fixed; fitness = Eq. (1).

:func:`run` runs both methods over seeds ``0 .. K-1`` at a budget of fitness evaluations
("Fits") and writes ``results.json``, ``summary.md`` and PNG figures in the manner of the
paper's Figs. 7/9/13 (best error against Fits and generations), 10/14 (point locations with
the Delaunay mesh) and 11/15 (reconstructed surfaces). For a seed, both methods start from the
same random population (they draw it first from identically seeded generators).
"""

from __future__ import annotations

import io
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..exceptions import ParameterError
from ..grid import GridSurface

EXPERIMENTS = ("matching", "function", "face")
METHODS = ("ega", "fga")
DATA = Path(__file__).resolve().parent.parent / "data"
LABELS = {"ega": "EGA (2-D OAX)", "fga": "FGA (grid-line crossover + repair)"}
COLORS = {"ega": "tab:red", "fga": "tab:blue"}

__all__ = [
    "EXPERIMENTS",
    "Experiment",
    "experiment",
    "face_surface",
    "function_surface",
    "matching_target",
    "run",
    "run_one",
    "write_readme_section",
]


def matching_target() -> np.ndarray:
    """Experiment (a)'s target ``opt``: (16, 16) bool with 34 ones (``data_gen/paper_data.py``)."""
    return np.load(DATA / "paper_matching_opt.npy").astype(bool)


def function_surface(size: int = 30) -> GridSurface:
    """Experiment (b): ``z = -0.5 x exp(-(x^2 + y^2))`` on ``linspace(-2.5, 2.5, size)`` squared.

    Columns run along x, rows along y; the grid spacing is in the function's units.
    """
    t = np.linspace(-2.5, 2.5, size)
    X, Y = np.meshgrid(t, t)
    Z = -0.5 * X * np.exp(-(X**2 + Y**2))
    step = float(t[1] - t[0])
    return GridSurface.from_array(Z, spacing=(step, step), origin=(float(t[-1]), float(t[0])))


def face_surface() -> GridSurface:
    """Experiment (c): the (40, 40) depth grid of face000.ply, heights in mm, 2.56 mm spacing."""
    z = np.load(DATA / "paper_face_40x40.npy")
    step = 100.0 / (z.shape[0] - 1)  # the 100 mm window of data_gen/paper_data.py
    return GridSurface.from_array(
        z, spacing=(step, step), metadata={"source": "pymeshlab face000.ply, orthographic depth"}
    )


@dataclass
class Experiment:
    """One of the paper's experiments: what to build the fitness from and how to label it."""

    name: str
    n: int
    surface: GridSurface | None
    opt: np.ndarray | None
    title: str
    error_label: str

    def fitness(self):
        from ..optimize.ga import MatchingFitness, SurfaceFitness
        from ..optimize.problem import Problem

        if self.opt is not None:
            return MatchingFitness(self.opt)
        return SurfaceFitness.from_problem(Problem(self.surface, self.n))

    @property
    def shape(self):
        return self.opt.shape if self.opt is not None else self.surface.shape


def experiment(name: str) -> Experiment:
    """The experiment called ``name`` (one of :data:`EXPERIMENTS`)."""
    if name == "matching":
        opt = matching_target()
        return Experiment(
            name, int(opt.sum()), None, opt, "(a) 16x16 matching, n = 34", "mismatches E2"
        )
    if name == "function":
        return Experiment(
            name,
            160,
            function_surface(),
            None,
            "(b) -0.5 x exp(-(x²+y²)), 30x30, n = 160",
            "error e, Eq. (1)",
        )
    if name == "face":
        return Experiment(
            name,
            200,
            face_surface(),
            None,
            "(c) face000 scan, 40x40, n = 200",
            "error e, Eq. (1) [mm²]",
        )
    raise ParameterError(f"experiment: must be one of {', '.join(EXPERIMENTS)}, got {name!r}")


def run_one(
    name: str,
    method: str,
    seed: int,
    evaluations: int | None,
    generations: int | None = None,
    options: dict | None = None,
    progress=None,
) -> dict:
    """One run of ``method`` on experiment ``name``.

    Returns
    -------
    dict
        ``seed``, ``best_sse`` (mismatches for ``matching``; Eq. (1) re-measured by
        :func:`surfopt.evaluation.eq1.sse` otherwise), ``history`` ``[[evaluations, best], ...]`` one per
        generation (plus the budget's end), ``generations``, ``best_per_generation``,
        ``evaluations_per_generation``, ``seconds``, ``vertices_rc`` (final best) and
        ``snapshots`` ``{"1": vertices after generation 1}``.
    """
    from ..evaluation.eq1 import sse
    from ..optimize.ega import EGA
    from ..optimize.fga import FGA
    from ..optimize.problem import Termination

    if method not in METHODS:
        raise ParameterError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")
    exp = experiment(name)
    cls = EGA if method == "ega" else FGA
    term = Termination(max_evaluations=evaluations, generations=generations)
    t0 = time.perf_counter()
    res = cls(
        exp.fitness(),
        rng=np.random.default_rng(seed),
        termination=term,
        progress=progress,
        **(options or {}),
    ).run()
    seconds = time.perf_counter() - t0
    best = float(res.sse) if exp.surface is None else float(sse(exp.surface, res.vertices_rc))
    return {
        "seed": int(seed),
        "best_sse": best,
        "history": [[int(e), float(b)] for e, _, b in res.history],
        "generations": int(res.info["generations"]),
        "best_per_generation": res.info["best_per_generation"],
        "evaluations_per_generation": res.info["evaluations_per_generation"],
        "seconds": seconds,
        "vertices_rc": res.vertices_rc.tolist(),
        "snapshots": res.info["snapshots"],
    }


def _task(args):
    name, method, seed, evaluations, generations, options = args
    return method, run_one(name, method, seed, evaluations, generations, options)


def run(
    name: str,
    out_dir,
    *,
    seeds: int = 5,
    evaluations: int | None = 20000,
    generations: int | None = None,
    methods=METHODS,
    workers: int = 1,
    options: dict | None = None,
    log=None,
    progress_factory=None,
    figures: bool = True,
) -> dict:
    """Run the experiment for seeds ``0 .. seeds-1`` and write results and figures to ``out_dir``.

    Parameters
    ----------
    name : {"matching", "function", "face"}
    out_dir : str or Path
        Created if missing; receives ``results.json``, ``summary.md``, ``convergence.png``,
        ``points.png`` and (surface experiments) ``surface.png``.
    seeds : int
    evaluations, generations : int, optional
        Budget per run (at least one must be given).
    methods : sequence of {"ega", "fga"}
    workers : int
        Processes for independent runs (spawn-safe); 1 runs in this process.
    options : dict, optional
        ``{"ega": {...}, "fga": {...}}`` GA options per method.
    log : callable, optional
        ``log(message)`` after each run.
    progress_factory : callable, optional
        ``progress_factory(description)`` -> context manager yielding ``progress(fraction, msg)``
        (used only with ``workers == 1``).
    figures : bool
        Also draw the PNG figures (they take a few seconds).

    Returns
    -------
    dict
        ``{method: [run_one(...) dicts, by seed]}``, as written to ``results.json``.
    """
    experiment(name)
    if isinstance(seeds, bool) or int(seeds) != seeds or seeds < 1:
        raise ParameterError(f"seeds: must be a whole number >= 1, got {seeds!r}")
    for label, v in (("evaluations", evaluations), ("generations", generations)):
        if v is not None and (isinstance(v, bool) or int(v) != v or v < 1):
            raise ParameterError(f"{label}: must be a whole number >= 1, got {v!r}")
    if evaluations is None and generations is None:
        raise ParameterError("evaluations: give an evaluation or a generation budget")
    if isinstance(workers, bool) or int(workers) != workers or workers < 1:
        raise ParameterError(f"workers: must be a whole number >= 1, got {workers!r}")
    methods = tuple(methods)
    for m in methods:
        if m not in METHODS:
            raise ParameterError(f"methods: unknown method {m!r}; choose from {', '.join(METHODS)}")
    options = options or {}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tasks = [
        (name, m, s, evaluations, generations, options.get(m))
        for m in methods
        for s in range(int(seeds))
    ]
    results: dict = {m: [] for m in methods}

    def done(method, r):
        results[method].append(r)
        if log is not None:
            log(
                f"{name} {method} seed {r['seed']}: best {r['best_sse']:.6g} after "
                f"{r['history'][-1][0]} evaluations, {r['generations']} generations, {r['seconds']:.1f} s"
            )

    if workers == 1:
        from contextlib import nullcontext

        for t in tasks:
            ctx = progress_factory(f"{t[1]} seed {t[2]}") if progress_factory else nullcontext()
            with ctx as progress:
                done(t[1], run_one(*t, progress=progress))
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(int(workers)) as pool:
            for method, r in pool.imap_unordered(_task, tasks):
                done(method, r)
    for m in methods:
        results[m].sort(key=lambda r: r["seed"])
    write_outputs(name, results, out, figures=figures)
    return results


# ---------------------------------------------------------------------------------- outputs
def medians(results: dict) -> dict:
    """Per method: median, min and max of the final best errors, and the median generations."""
    out = {}
    for m, runs in results.items():
        b = np.array([r["best_sse"] for r in runs], dtype=float)
        g = np.array([r["generations"] for r in runs], dtype=float)
        e = np.array([r["history"][-1][0] for r in runs], dtype=float)
        out[m] = {
            "median": float(np.median(b)),
            "min": float(b.min()),
            "max": float(b.max()),
            "generations": float(np.median(g)),
            "evaluations": float(np.median(e)),
            "runs": len(runs),
        }
    return out


def summary_markdown(name: str, results: dict) -> str:
    """A markdown table of the final errors per method."""
    med = medians(results)
    lines = [
        f"| {experiment(name).title} | runs | Fits | median final error | min | max | median generations |",
        "|---|---|---|---|---|---|---|",
    ]
    for m, s in med.items():
        lines.append(
            f"| {m.upper()} | {s['runs']} | {s['evaluations']:.0f} | {s['median']:.6g} | {s['min']:.6g} | "
            f"{s['max']:.6g} | {s['generations']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def write_outputs(name: str, results: dict, out: Path, *, figures: bool = True):
    """``results.json``, ``summary.md`` and (with ``figures``) the PNGs, each written atomically."""
    from ..export.files import write_atomic

    write_atomic(out / "results.json", json.dumps(results, indent=1).encode())
    write_atomic(out / "summary.md", summary_markdown(name, results).encode())
    if not figures:
        return
    exp = experiment(name)
    write_atomic(out / "convergence.png", convergence_png(exp, results))
    write_atomic(out / "points.png", points_png(exp, results))
    if exp.surface is not None:
        write_atomic(out / "surface.png", surface_png(exp, results))


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    _plt().close(fig)
    return buf.getvalue()


def _best_at(history, xs):
    """Best-so-far of a ``[[evaluations, best], ...]`` history at evaluation counts ``xs``."""
    h = np.asarray(history, dtype=float)
    k = np.searchsorted(h[:, 0], xs, side="right") - 1
    return np.where(k >= 0, h[np.clip(k, 0, None), 1], np.nan)


def convergence_png(exp: Experiment, results: dict) -> bytes:
    """Figs. 7/9/13: best error against Fits (a) and against generations (b), over seeds."""
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), constrained_layout=True)
    emax = max(r["history"][-1][0] for runs in results.values() for r in runs)
    xs = np.linspace(0, emax, 400)
    for m, runs in results.items():
        c = COLORS.get(m, None)
        curves = np.array([_best_at(r["history"], xs) for r in runs])
        with np.errstate(all="ignore"):
            ok = np.isfinite(curves).all(axis=0)
        ax = axes[0]
        ax.fill_between(
            xs[ok], np.min(curves[:, ok], 0), np.max(curves[:, ok], 0), color=c, alpha=0.2
        )
        ax.plot(
            xs[ok],
            np.median(curves[:, ok], 0),
            color=c,
            lw=2,
            label=f"{LABELS[m]}, median of {len(runs)}",
        )
        # up to the last generation every run completed, so each point summarises all seeds
        G = min(len(r["best_per_generation"]) for r in runs)
        gen = np.array([r["best_per_generation"][:G] for r in runs], dtype=float).reshape(
            len(runs), G
        )
        g = np.arange(G)
        ax = axes[1]
        if G:
            ax.fill_between(g, gen.min(0), gen.max(0), color=c, alpha=0.2)
            ax.plot(g, np.median(gen, 0), color=c, lw=2, label=LABELS[m])
    axes[0].set_xlabel("fitness evaluations (Fits)")
    axes[1].set_xlabel("generation")
    for ax in axes:
        ax.set_ylabel(f"best {exp.error_label}")
        if exp.surface is not None:
            ax.set_yscale("log")
        ax.grid(alpha=0.3)
        ax.legend()
    axes[0].set_title(f"{exp.title}: best error vs Fits (band: min-max over seeds)")
    axes[1].set_title("best error vs generation")
    return _png(fig)


def _representative(runs):
    """The run whose final error is the median (lower middle for an even count)."""
    order = sorted(range(len(runs)), key=lambda i: (runs[i]["best_sse"], runs[i]["seed"]))
    return runs[order[(len(order) - 1) // 2]]


def _panels(results):
    panels = []
    for m, runs in results.items():
        r = _representative(runs)
        snap = r["snapshots"].get("1")
        if snap is not None:
            panels.append((m, r, "after generation 1", np.asarray(snap)))
        panels.append(
            (m, r, f"after {r['generations']} generations (final)", np.asarray(r["vertices_rc"]))
        )
    return panels


def points_png(exp: Experiment, results: dict) -> bytes:
    """Figs. 10/14: point locations (and their Delaunay mesh) of the median run per method."""
    from matplotlib.tri import Triangulation

    from ..evaluation.eq1 import delaunay, sse

    plt = _plt()
    panels = _panels(results)
    cols = 2
    rows = (len(panels) + cols - 1) // cols
    fig, axes = plt.subplots(
        rows, cols, figsize=(5.2 * cols, 5.0 * rows), constrained_layout=True, squeeze=False
    )
    H, W = exp.shape
    for ax, (m, r, when, v) in zip(axes.ravel(), panels):
        if exp.opt is not None:
            ax.imshow(exp.opt, cmap="Greys", vmin=0, vmax=2.5, interpolation="nearest")
            mask = np.zeros(exp.shape, bool)
            mask[v[:, 0], v[:, 1]] = True
            hit = mask & exp.opt
            ax.plot(v[:, 1], v[:, 0], "o", color="tab:red", ms=5, label="selected, wrong")
            ax.plot(
                np.nonzero(hit)[1],
                np.nonzero(hit)[0],
                "o",
                color="tab:green",
                ms=5,
                label="selected, right",
            )
            err = int(np.count_nonzero(mask != exp.opt))
            ax.legend(loc="lower right", fontsize=7)
        else:
            ax.imshow(exp.surface.z, cmap="gray", interpolation="nearest")
            tri = delaunay(v)
            ax.triplot(Triangulation(v[:, 1], v[:, 0], tri), color="tab:orange", lw=0.6)
            ax.plot(v[:, 1], v[:, 0], ".", color="tab:red", ms=4)
            err = sse(exp.surface, v)
        ax.set_xlim(-0.5, W - 0.5)
        ax.set_ylim(H - 0.5, -0.5)
        ax.set_title(f"{m.upper()} seed {r['seed']}, {when}\nerror {err:.5g}", fontsize=9)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    fig.suptitle(f"{exp.title}: point locations (median run of each method)")
    return _png(fig)


def surface_png(exp: Experiment, results: dict) -> bytes:
    """Figs. 11/15: the original surface and the meshes of the median runs, in 3-D."""
    from ..evaluation.eq1 import delaunay, sse

    plt = _plt()
    panels = _panels(results)
    n = len(panels) + 1
    cols = 3
    rows = (n + cols - 1) // cols
    fig = plt.figure(figsize=(5.0 * cols, 4.4 * rows), constrained_layout=True)
    H, W = exp.shape
    z = exp.surface.z
    rr, cc = np.mgrid[0:H, 0:W]
    # the face is seen from the scanner (heights towards the viewer), the function obliquely
    elev, azim = (25, -60) if exp.name == "function" else (62, -90)
    cmap = "viridis" if exp.name == "function" else "bone"
    ax = fig.add_subplot(rows, cols, 1, projection="3d")
    ax.plot_surface(cc, rr, z, cmap=cmap, linewidth=0, antialiased=True)
    ax.set_title("original surface", fontsize=9)
    ax.view_init(elev, azim)
    for k, (m, r, when, v) in enumerate(panels, start=2):
        ax = fig.add_subplot(rows, cols, k, projection="3d")
        tri = delaunay(v)
        ax.plot_trisurf(
            v[:, 1],
            v[:, 0],
            z[v[:, 0], v[:, 1]],
            triangles=tri,
            cmap=cmap,
            linewidth=0.1,
            edgecolor="k",
        )
        ax.set_title(
            f"{m.upper()} seed {r['seed']}, {when}\nerror {sse(exp.surface, v):.5g}", fontsize=9
        )
        ax.view_init(elev, azim)
    for ax in fig.axes:
        ax.set_xlabel("col")
        ax.set_ylabel("row")
        ax.invert_yaxis()
    fig.suptitle(f"{exp.title}: reconstructed surfaces")
    return _png(fig)


def write_readme_section(root, experiments=EXPERIMENTS, *, rel: str = "docs/paper") -> Path:
    """Compose ``root/README_section.md`` from the ``root/<experiment>/results.json`` files.

    Parameters
    ----------
    root : str or Path
        Directory holding one sub-directory per experiment.
    rel : str
        Path of ``root`` relative to the README, for the image links.
    """
    from ..export.files import write_atomic

    root = Path(root)
    rows = []
    figs = []
    for name in experiments:
        f = root / name / "results.json"
        if not f.exists():
            continue
        results = json.loads(f.read_text())
        med = medians(results)
        e, g = med.get("ega"), med.get("fga")
        if e and g:
            verdict = (
                "EGA"
                if e["median"] < g["median"]
                else ("tie" if e["median"] == g["median"] else "FGA")
            )
            rows.append(
                f"| {experiment(name).title} | {e['runs']} | {e['evaluations']:.0f} | {e['median']:.5g} "
                f"[{e['min']:.4g}, {e['max']:.4g}] | {g['median']:.5g} [{g['min']:.4g}, {g['max']:.4g}] | "
                f"{e['median'] / g['median']:.3f} | {verdict} |"
            )
        pics = ["convergence", "points"] + (["surface"] if name != "matching" else [])
        figs.append(
            f"**{experiment(name).title}**\n\n"
            + "\n".join(f"![{name} {p}]({rel}/{name}/{p}.png)" for p in pics)
            + "\n"
        )
    text = (
        "## Reproducing the paper: EGA (2-D OAX) against FGA\n\n"
        "`surfopt paper {matching,function,face} --seeds 5 --evaluations 20000 -o DIR` runs the "
        "paper's three experiments with both GAs (Npop = 100, Ps = 0.04, Pc = 0.5, Pm = 0.18, l = 2), "
        "seeds 0-4, each run stopped at the same number of fitness evaluations (Fits). "
        "Errors are mismatched cells for (a) and Eq. (1) for (b) and (c); "
        "the median over seeds is given with [min, max].\n\n"
        "| experiment | seeds | Fits | EGA median [min, max] | FGA median [min, max] | EGA / FGA | lower |\n"
        "|---|---|---|---|---|---|---|\n" + "\n".join(rows) + "\n\n"
        "Data: (a) a seeded 16x16 target with 34 ones (`data_gen/paper_data.py`; the paper's Fig. 5 "
        "is not available); (b) the analytic function on a 30x30 grid, corners fixed; (c) the real "
        "range scan `face000.ply` shipped with pymeshlab, orthographic depth resampled to 40x40 "
        "(100 mm window), corners fixed.\n\n"
        "Choices where the paper is ambiguous follow `shared/specs/oax-ega-fga.md`: the fitter parent "
        'is level 1; child 2 flips the factor of smallest MED (`child2_flip="max_med"` is the '
        "alternative); Step 2 crosses every individual with the current best; the two parent slots "
        "take the best two distinct of {parents, children}; mutation moves each point with "
        "probability Pm to a free 4-neighbour; the FGA repairs children by random deletion/addition "
        "over the whole grid. Both GAs report the best configuration evaluated so far. "
        "Per seed both methods start from the same random population.\n\n" + "\n".join(figs)
    )
    return write_atomic(root / "README_section.md", text.encode())
