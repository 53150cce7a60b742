"""The paper's efficient GA (EGA, Huang & Ho §4.4) with the 2-D orthogonal crossover.

Steps 1 and 3-7 are the shared skeleton of :mod:`surfopt.optimize.ga`; this module adds Step 2
(the elitist pass of OAX against the best individual) and Step 5 (OAX on random pairs, the two
parent slots taking the best and second-best distinct configurations of parents and children).
Run as ``optimize(..., method="ega", preset="paper")`` (``surfopt convert --preset paper``):
Eq. (1) on ``problem.surface`` with ``problem.fixed`` kept.
"""

from __future__ import annotations

import numpy as np

from ..ga import GeneticAlgorithm, _choice
from ..oax import CHILD2_FLIPS, OAX
from ..problem import Result

STEP2_PARTNERS = ("best", "previous", "skip")
POOLS = ("parents+children", "parents+children+experiments")


class EGA(GeneticAlgorithm):
    """The EGA on any pluggable fitness (see :class:`~surfopt.optimize.ga.GeneticAlgorithm`).

    Extra options (spec defaults first)
    -----------------------------------
    block : int
        Block side ``l`` of the OAX chromosome (2).
    child2_flip : {"min_med", "max_med"}
        Factor child 2 flips: the smallest MED (text) or the largest (reproduces Table 2).
    step2_partner : {"best", "previous", "skip"}
        Step 2 crosses every individual with the current best (``I_j`` = best), with its
        predecessor (j = i - 1), or Step 2 is skipped.
    pool : {"parents+children", "parents+children+experiments"}
        Candidates for the two parent slots after an OAX; the second also admits the OA
        experiments (no extra evaluations).
    a_max : int, optional
        Cap on the number of OAX factors (none).
    """

    name = "ega"
    extra_options = {
        "block": 2,
        "child2_flip": "min_med",
        "step2_partner": "best",
        "pool": "parents+children",
        "a_max": None,
    }

    def __init__(self, fitness, **kw):
        super().__init__(fitness, **kw)
        e = self.extra
        _choice("child2_flip", e["child2_flip"], CHILD2_FLIPS)
        _choice("step2_partner", e["step2_partner"], STEP2_PARTNERS)
        _choice("pool", e["pool"], POOLS)
        self.oax = OAX(self.shape, e["block"], e["child2_flip"], e["a_max"])
        self.oax_calls = 0
        self.oax_factors = 0

    def _cross_pair(self, i: int, j: int):
        """OAX of slots i and j; the fitter parent's slot gets the best, the other the second."""
        if self.fit[j] < self.fit[i]:
            i, j = j, i
        p1, p2 = self.pop[i].copy(), self.pop[j].copy()
        y1, y2 = float(self.fit[i]), float(self.fit[j])
        out = self.oax(p1, p2, self.evaluator, y1, y2)
        if out is None:
            return
        self.oax_calls += 1
        self.oax_factors += out.a
        # Children first: on equal fitness the new configuration is kept (neutral drift).
        cands = list(out.children) + [(p1, y1), (p2, y2)]
        if self.extra["pool"] == "parents+children+experiments":
            cands += [(out.experiments[t], float(out.y[t])) for t in range(1, len(out.y))]
        order = sorted(range(len(cands)), key=lambda k: cands[k][1])
        best = cands[order[0]]
        second = next(
            (cands[k] for k in order[1:] if not np.array_equal(cands[k][0], best[0])), None
        )
        self.pop[i], self.fit[i] = best
        if second is not None:
            self.pop[j], self.fit[j] = second

    def elitist_pass(self):
        partner = self.extra["step2_partner"]
        if partner == "skip":
            return
        if partner == "best":
            b = int(np.argmin(self.fit))
            for i in range(self.opts.npop):
                if i != b:
                    self._cross_pair(b, i)  # slot b keeps the running best
        else:
            for i in range(1, self.opts.npop):
                self._cross_pair(i - 1, i)

    def crossover(self, pairs):
        for i, j in pairs.tolist():
            self._cross_pair(i, j)

    def run(self) -> Result:
        result = super().run()
        result.info["oax_calls"] = self.oax_calls
        result.info["mean_factors"] = self.oax_factors / max(self.oax_calls, 1)
        return result
