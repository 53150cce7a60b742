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

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...exceptions import ParameterError
from ...grid import GridSurface

EXPERIMENTS = ("matching", "function", "face")
METHODS = ("ega", "fga")
DATA = Path(__file__).resolve().parent.parent.parent / "data"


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
        from ...optimize.ga import MatchingFitness, SurfaceFitness
        from ...optimize.problem import Problem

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
    from ...evaluation.eq1 import sse
    from ...optimize.ega import EGA
    from ...optimize.fga import FGA
    from ...optimize.problem import Termination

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
    from .outputs import write_outputs

    write_outputs(name, results, out, figures=figures)
    return results
