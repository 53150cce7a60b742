"""The genetic-algorithm skeleton the EGA and the FGA share (paper §4.4, Steps 1 and 3-7).

A solution is a flat row-major bool mask of exactly ``n`` selected grid cells. What is being
minimized is pluggable: anything with ``shape``, ``n``, ``fixed`` (H, W) bool, ``allowed``
(H, W) bool and ``evaluate(mask) -> float`` on an (H, W) bool mask. Two are provided:
:class:`SurfaceFitness` (Eq. (1) of a surface, experiments (b) and (c)) and
:class:`MatchingFitness` (mismatches against a target, experiment (a)).

Every random choice goes through the ``rng`` passed in; a seed fixes the run. The budgets of a
:class:`~surfopt.optimize.budget.Termination` are honoured exactly for evaluations (the
evaluation that would exceed ``max_evaluations`` is never made; each fitness call spends one)
and wall time (checked before each evaluation), and at generation ends for ``generations``
(and a stall rule, if one is given).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..evaluation.eq1 import sse as eq1_sse
from ..exceptions import ParameterError
from ..grid import GridSurface
from .budget import Termination
from .problem import Problem, Result

DEFAULT_GENERATIONS = 50  # the paper's runs, used when no budget is given

__all__ = [
    "DEFAULT_GENERATIONS",
    "GAOptions",
    "GeneticAlgorithm",
    "MatchingFitness",
    "SurfaceFitness",
]


class SurfaceFitness:
    """Eq. (1) of a surface as a GA fitness: the lean path of :func:`surfopt.evaluation.eq1.sse`.

    The engine's canonical triangulation, so the triangulation and the error are those of the
    evaluator (a vertex set has one SSE).

    Parameters
    ----------
    surface : GridSurface
    n : int
        Points per solution, fixed ones included.
    fixed : array_like of shape (k, 2), int
        (row, col) points every solution holds.
    """

    def __init__(self, surface: GridSurface, n: int, fixed):
        self.surface = surface
        self.shape = surface.shape
        self.n = int(n)
        H, W = self.shape
        self.fixed = np.zeros((H, W), dtype=bool)
        fx = np.asarray(fixed, dtype=np.int64).reshape(-1, 2)
        self.fixed[fx[:, 0], fx[:, 1]] = True
        self.allowed = surface.valid.copy()

    @classmethod
    def from_problem(cls, problem: Problem) -> SurfaceFitness:
        return cls(problem.surface, problem.n, problem.fixed)

    def evaluate(self, mask: np.ndarray) -> float:
        """Eq. (1) of the Delaunay mesh of the selected cells.

        Parameters
        ----------
        mask : ndarray of shape (H, W) or (H*W,), bool

        Returns
        -------
        float
        """
        W = self.shape[1]
        idx = np.flatnonzero(mask)
        r = idx // W
        c = idx - r * W
        return eq1_sse(self.surface, np.column_stack((r, c)))


class MatchingFitness:
    """Experiment (a): the number of cells where a selection and the target ``opt`` differ.

    Parameters
    ----------
    opt : ndarray of shape (H, W), bool
        The target; ``n`` is its number of ones. No cell is fixed.
    """

    def __init__(self, opt):
        self.opt = np.asarray(opt, dtype=bool)
        if self.opt.ndim != 2 or not self.opt.any():
            raise ParameterError("opt must be a non-empty (H, W) bool array")
        self.shape = self.opt.shape
        self.n = int(self.opt.sum())
        self.fixed = np.zeros(self.shape, dtype=bool)
        self.allowed = np.ones(self.shape, dtype=bool)
        self._flat = self.opt.ravel()

    def evaluate(self, mask: np.ndarray) -> float:
        """Mismatched cells, ``|mask XOR opt|`` (even, 0 .. 2n)."""
        return float(np.count_nonzero(np.asarray(mask).ravel() != self._flat))


class _Stop(Exception):
    """The evaluation or time budget is spent."""


class _Evaluator:
    """Fitness calls charged to the budget (stops with :class:`_Stop` once it is spent); keeps
    the best mask ever evaluated."""

    def __init__(self, fitness, termination: Termination):
        self.fitness = fitness
        self.shape = fitness.shape
        self.termination = termination
        self.best = np.inf
        self.best_mask: np.ndarray | None = None

    @property
    def count(self) -> int:
        return self.termination.evaluations

    def __call__(self, flat: np.ndarray) -> float:
        t = self.termination
        if t.done():
            raise _Stop
        y = float(self.fitness.evaluate(flat.reshape(self.shape)))
        t.spend(1)
        if y < self.best:
            self.best = y
            self.best_mask = flat.copy()
        t.note(y if y < self.best else self.best)
        return y


def _choice(name, value, allowed):
    if value not in allowed:
        raise ParameterError(
            f"{name}: must be one of {', '.join(map(str, allowed))}, got {value!r}"
        )
    return value


def _fraction(name, value, hi=1.0):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name}: must be a number, got {value!r}") from None
    if not (0.0 <= v <= hi):
        raise ParameterError(f"{name}: must lie in [0, {hi:g}], got {value!r}")
    return v


@dataclass
class GAOptions:
    """Parameters shared by the EGA and the FGA (paper §5: the same values for both).

    Attributes
    ----------
    npop : int
        Population size ``N_pop`` (100).
    ps : float
        Selection rate ``P_s`` (0.04): the worst ``round(ps*npop)`` are overwritten.
    pc : float
        Crossover rate ``P_c`` (0.5): ``round(pc*npop)`` distinct individuals are paired.
    pm : float
        Mutation probability ``P_m`` (0.18).
    selection : {"top", "best"}
        Copies over the worst: the best ``round(ps*npop)`` ("top", the paper's text) or that
        many copies of the single best ("best", the Ho-lab code).
    pairing : {"random", "best_first"}
        Crossover pairs drawn at random, or with the current best forced into the first pair.
    neighbourhood : {4, 8}
        Cells a mutated point may move to.
    pm_mode : {"point", "chromosome"}
        ``pm`` per movable point (the paper), or per individual moving one random point.
    initial : sequence of masks or (n, 2) point arrays, optional
        Individuals to start from; random feasible ones fill the rest of the population.
    snapshots : tuple of int
        Generations after which the best selection is recorded in ``Result.info``.
    """

    npop: int = 100
    ps: float = 0.04
    pc: float = 0.5
    pm: float = 0.18
    selection: str = "top"
    pairing: str = "random"
    neighbourhood: int = 4
    pm_mode: str = "point"
    initial: object = None
    snapshots: tuple = (1,)

    def validate(self):
        if isinstance(self.npop, bool) or int(self.npop) != self.npop or self.npop < 2:
            raise ParameterError(f"npop: must be a whole number >= 2, got {self.npop!r}")
        self.npop = int(self.npop)
        self.ps = _fraction("ps", self.ps, 0.5)
        self.pc = _fraction("pc", self.pc)
        self.pm = _fraction("pm", self.pm)
        _choice("selection", self.selection, ("top", "best"))
        _choice("pairing", self.pairing, ("random", "best_first"))
        _choice("neighbourhood", self.neighbourhood, (4, 8))
        _choice("pm_mode", self.pm_mode, ("point", "chromosome"))
        self.snapshots = tuple(int(g) for g in (self.snapshots or ()))


def _neighbour_table(shape, allowed_flat, neighbourhood) -> tuple:
    H, W = shape
    steps = [(-1, 0), (1, 0), (0, -1), (0, 1)]
    if neighbourhood == 8:
        steps += [(-1, -1), (-1, 1), (1, -1), (1, 1)]
    rr, cc = np.divmod(np.arange(H * W), W)
    cols = []
    for dr, dc in steps:
        r2, c2 = rr + dr, cc + dc
        ok = (r2 >= 0) & (r2 < H) & (c2 >= 0) & (c2 < W)
        q = np.where(ok, r2 * W + np.clip(c2, 0, W - 1), -1)
        q = np.where(ok & allowed_flat[np.clip(q, 0, H * W - 1)], q, -1)
        cols.append(q)
    table = np.stack(cols, axis=1)
    return tuple(tuple(int(q) for q in row if q >= 0) for row in table)


class GeneticAlgorithm:
    """Steps 1, 3, 4, 6 and 7 of the paper's GA; subclasses supply Step 2 and Step 5.

    Parameters
    ----------
    fitness : object
        ``shape``, ``n``, ``fixed``, ``allowed`` and ``evaluate(mask) -> float`` (minimized).
    rng : numpy.random.Generator
    termination : Termination
        Budgets; with none given the GA runs :data:`DEFAULT_GENERATIONS` generations.
    progress : callable, optional
        ``progress(fraction, message)`` after every generation.
    **options
        :class:`GAOptions` fields and the subclass's own (see :attr:`extra_options`).
    """

    name = "ga"
    extra_options: dict = {}

    def __init__(self, fitness, *, rng, termination=None, progress=None, **options):
        self.fitness = fitness
        self.rng = rng
        self.termination = termination if termination is not None else Termination()
        self.progress = progress
        known = set(GAOptions.__dataclass_fields__) | set(self.extra_options)
        unknown = sorted(set(options) - known)
        if unknown:
            raise ParameterError(
                f"{self.name}: unknown option(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
            )
        self.opts = GAOptions(
            **{k: v for k, v in options.items() if k in GAOptions.__dataclass_fields__}
        )
        self.opts.validate()
        self.extra = {k: options.get(k, d) for k, d in self.extra_options.items()}
        self.shape = tuple(fitness.shape)
        self.N = self.shape[0] * self.shape[1]
        self.n = int(fitness.n)
        self.fixed = np.asarray(fitness.fixed, dtype=bool).ravel()
        self.allowed = np.asarray(fitness.allowed, dtype=bool).ravel()
        self.movable_cells = self.allowed & ~self.fixed
        n_free = self.n - int(self.fixed.sum())
        if n_free < 0 or n_free > int(self.movable_cells.sum()):
            raise ParameterError(
                f"n = {self.n} does not fit the grid's free cells and fixed points"
            )
        self.neighbours = _neighbour_table(self.shape, self.allowed, self.opts.neighbourhood)
        self.evaluator = _Evaluator(fitness, self.termination)
        self.max_generations = self.termination.generations
        if not self.termination.bounded:
            self.max_generations = DEFAULT_GENERATIONS

    # ------------------------------------------------------------------ Step 1
    def _random_individual(self) -> np.ndarray:
        m = self.fixed.copy()
        free = np.flatnonzero(self.movable_cells)
        m[self.rng.choice(free, size=self.n - int(self.fixed.sum()), replace=False)] = True
        return m

    def _as_mask(self, ind) -> np.ndarray:
        a = np.asarray(ind)
        if a.dtype == bool and a.size == self.N:
            m = a.ravel().copy()
        else:
            v = a.astype(np.int64).reshape(-1, 2)
            H, W = self.shape
            if len(v) and (v.min() < 0 or v[:, 0].max() >= H or v[:, 1].max() >= W):
                raise ParameterError("initial: a point lies outside the grid")
            m = np.zeros(self.N, dtype=bool)
            m[v[:, 0] * W + v[:, 1]] = True
        if m.sum() != self.n or (self.fixed & ~m).any() or (m & ~self.allowed).any():
            raise ParameterError(
                f"initial: every individual needs exactly {self.n} distinct allowed points, the fixed ones included"
            )
        return m

    def initialize(self):
        o = self.opts
        start = [] if o.initial is None else [self._as_mask(x) for x in o.initial]
        if len(start) > o.npop:
            raise ParameterError(f"initial: {len(start)} individuals for a population of {o.npop}")
        self.pop = np.zeros((o.npop, self.N), dtype=bool)
        for i in range(o.npop):
            self.pop[i] = start[i] if i < len(start) else self._random_individual()
        self.fit = np.full(o.npop, np.inf)
        for i in range(o.npop):
            self.fit[i] = self.evaluator(self.pop[i])

    # ------------------------------------------------------------------ hooks
    def elitist_pass(self):
        """Step 2 (EGA only)."""

    def crossover(self, pairs: np.ndarray):
        """Step 5 on ``pairs`` of population indices, shape (k, 2)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ Steps 4-6
    def select(self):
        k = int(round(self.opts.ps * self.opts.npop))
        if k == 0:
            return
        order = np.argsort(self.fit, kind="stable")
        worst = order[-k:]
        src = order[:k] if self.opts.selection == "top" else np.repeat(order[0], k)
        self.pop[worst] = self.pop[src]
        self.fit[worst] = self.fit[src]

    def pairs(self) -> np.ndarray:
        npop = self.opts.npop
        k = int(round(self.opts.pc * npop))
        k -= k % 2
        if k < 2:
            return np.zeros((0, 2), dtype=np.int64)
        chosen = self.rng.choice(npop, size=k, replace=False)
        if self.opts.pairing == "best_first":
            b = int(np.argmin(self.fit))
            hit = np.flatnonzero(chosen == b)
            if len(hit):
                chosen[hit[0]] = chosen[0]
            chosen[0] = b
        return chosen.reshape(-1, 2)

    def _mutate_one(self, m: np.ndarray) -> bool:
        """Move points of one flat mask to free neighbour cells; True if anything moved."""
        movable = np.flatnonzero(m & self.movable_cells)
        if self.opts.pm_mode == "point":
            sel = movable[self.rng.random(len(movable)) < self.opts.pm]
        elif self.rng.random() < self.opts.pm and len(movable):
            sel = movable[[self.rng.integers(len(movable))]]
        else:
            sel = movable[:0]
        if not len(sel):
            return False
        u = self.rng.random(len(sel))
        nb = self.neighbours
        moved = False
        for p, up in zip(sel.tolist(), u.tolist()):
            free = [q for q in nb[p] if not m[q]]
            if free:
                q = free[int(up * len(free))]
                m[p] = False
                m[q] = True
                moved = True
        return moved

    def mutate(self):
        best = int(np.argmin(self.fit))
        for i in range(self.opts.npop):
            if i == best:
                continue
            if self._mutate_one(self.pop[i]):
                self.fit[i] = self.evaluator(self.pop[i])

    # ------------------------------------------------------------------ loop
    def _record(self, generation: int):
        ev = self.evaluator
        self.history.append([ev.count, self.termination.elapsed(), float(ev.best)])
        self.history_generation.append(generation)
        self.generation_best.append(float(ev.best))
        self.generation_evaluations.append(ev.count)
        if generation in self.opts.snapshots and ev.best_mask is not None:
            self.snapshots[generation] = self._rc(ev.best_mask).tolist()

    def _rc(self, flat) -> np.ndarray:
        idx = np.flatnonzero(flat)
        return np.column_stack(np.divmod(idx, self.shape[1])).astype(np.int64)

    def _done(self, generation: int) -> bool:
        self.termination.generation = generation
        if self.max_generations is not None and generation >= self.max_generations:
            self.termination.stop("generations")
            return True
        return self.termination.done()

    def _fraction(self, generation: int) -> float:
        p = self.termination.progress()
        if self.max_generations is not None:
            p = max(p, generation / self.max_generations)
        return min(p, 1.0)

    def run(self) -> Result:
        """Run until a budget is spent; the result is the best selection ever evaluated."""
        self.history: list = []
        self.history_generation: list = []
        self.snapshots: dict = {}
        self.generation_best: list = []
        self.generation_evaluations: list = []
        generation = 0
        t0 = time.perf_counter()
        try:
            self.initialize()
            self.elitist_pass()
            self._record(0)
            while not self._done(generation):
                generation += 1
                self.select()
                self.crossover(self.pairs())
                self.mutate()
                self._record(generation)
                if self.progress is not None:
                    self.progress(
                        self._fraction(generation),
                        f"{self.name} generation {generation}: best {self.evaluator.best:.6g}, "
                        f"{self.evaluator.count} evaluations",
                    )
        except _Stop:
            if not self.history or self.history[-1][0] != self.evaluator.count:
                self.history.append(
                    [self.evaluator.count, self.termination.elapsed(), float(self.evaluator.best)]
                )
                self.history_generation.append(generation)
        ev = self.evaluator
        if ev.best_mask is None:  # a budget too small for one evaluation
            best_mask = self.pop[0] if hasattr(self, "pop") else self._random_individual()
        else:
            best_mask = ev.best_mask
        info = {
            "stopped_by": self.termination.stopped_by or "generations",
            # completed generations; generation 0 = initial population (+ Step 2)
            "generations": max(len(self.generation_best) - 1, 0),
            "history_generation": list(self.history_generation),
            "best_per_generation": list(self.generation_best),
            "evaluations_per_generation": list(self.generation_evaluations),
            "snapshots": {str(g): v for g, v in self.snapshots.items()},
            "options": self._options_info(),
        }
        return Result(
            vertices_rc=self._rc(best_mask),
            triangles=None,
            sse=float(ev.best),
            history=[list(h) for h in self.history],
            evaluations=int(ev.count),
            seconds=time.perf_counter() - t0,
            info=info,
        )

    def _options_info(self) -> dict:
        o = {k: getattr(self.opts, k) for k in GAOptions.__dataclass_fields__ if k != "initial"}
        o["snapshots"] = list(o["snapshots"])
        o["initial"] = 0 if self.opts.initial is None else len(self.opts.initial)
        o.update(self.extra)
        return o
