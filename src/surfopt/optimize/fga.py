"""The baseline GA of Fujiwara & Sawai (FGA, the paper's ref. [7]), as the spec reconstructs it.

Same skeleton and parameters as the EGA (:mod:`surfopt.optimize.ga`) with two differences: no
Step 2, and Step 5 is the grid-line crossover of the paper's Fig. 2 with the random repair of
Fig. 3. A pair swaps every cell beyond a random horizontal or vertical grid line; a child with
too many points loses random non-fixed ones, a child with too few gains random empty cells.
The children replace their parents. Registered as method ``fga``.
"""

from __future__ import annotations

import numpy as np

from .ga import GAOptions, GeneticAlgorithm, SurfaceFitness, _choice
from .problem import Problem, Result
from .registry import register

REPAIRS = ("grid", "swapped")


class FGA(GeneticAlgorithm):
    """The FGA on any pluggable fitness.

    Extra options
    -------------
    repair : {"grid", "swapped"}
        Where the repair adds or removes points: uniformly over the whole grid (default), or
        only inside the swapped part (falling back to the grid when that part has no room).
    """

    name = "fga"
    extra_options = {"repair": "grid"}

    def __init__(self, fitness, **kw):
        super().__init__(fitness, **kw)
        _choice("repair", self.extra["repair"], REPAIRS)
        H, W = self.shape
        self._rows, self._cols = np.divmod(np.arange(H * W), W)

    def _repair(self, child: np.ndarray, part: np.ndarray) -> np.ndarray:
        k = int(child.sum())
        local = self.extra["repair"] == "swapped"
        if k > self.n:
            cand = np.flatnonzero(child & ~self.fixed & (part if local else True))
            if len(cand) < k - self.n:
                cand = np.flatnonzero(child & ~self.fixed)
            child[self.rng.choice(cand, size=k - self.n, replace=False)] = False
        elif k < self.n:
            cand = np.flatnonzero(~child & self.allowed & (part if local else True))
            if len(cand) < self.n - k:
                cand = np.flatnonzero(~child & self.allowed)
            child[self.rng.choice(cand, size=self.n - k, replace=False)] = True
        return child

    def _cut(self) -> np.ndarray:
        """Cells beyond a random horizontal or vertical grid line, flat bool (N,)."""
        H, W = self.shape
        horizontal = self.rng.random() < 0.5
        if (horizontal and H < 2) or (not horizontal and W < 2):
            horizontal = not horizontal
        if horizontal:
            return self._rows >= self.rng.integers(1, H)
        return self._cols >= self.rng.integers(1, W)

    def crossover(self, pairs):
        for i, j in pairs.tolist():
            p1, p2 = self.pop[i].copy(), self.pop[j].copy()
            part = self._cut()
            for slot, a, b, ya, yb in (
                (i, p1, p2, self.fit[i], self.fit[j]),
                (j, p2, p1, self.fit[j], self.fit[i]),
            ):
                child = self._repair(np.where(part, b, a), part)
                if np.array_equal(child, a):
                    y = ya
                elif np.array_equal(child, b):
                    y = yb
                else:
                    y = self.evaluator(child)
                self.pop[slot], self.fit[slot] = child, y


def _known_options(options: dict) -> list[str]:
    return sorted({*GAOptions.__dataclass_fields__, *FGA.extra_options})


@register(
    "fga",
    "baseline GA of Fujiwara & Sawai: grid-line crossover with random repair",
    options=_known_options,
)
def fga(problem: Problem, *, rng, termination, progress=None, **options) -> Result:
    """Minimise Eq. (1) of ``problem.surface`` with the FGA; ``problem.fixed`` never move."""
    fitness = SurfaceFitness.from_problem(problem)
    return FGA(fitness, rng=rng, termination=termination, progress=progress, **options).run()
