"""Method ``ega``: the EGA with the 2-D orthogonal crossover, in two presets.

``preset="practical"`` (the default, :mod:`~surfopt.optimize.ega.practical`)
    Greedy seeds, exact-delta local search and OAX on the incremental engine; stops when it has
    stalled when no budget is given (:mod:`~surfopt.optimize.ega.workers`).
``preset="paper"`` (:mod:`~surfopt.optimize.ega.paper_ga`, ``surfopt convert --preset paper``)
    The paper's pure GA: random start, Npop = 100, Ps = 0.04, Pc = 0.5, Pm = 0.18, l = 2; 50
    generations when no budget is given.
"""

from __future__ import annotations

import inspect

from ...exceptions import ParameterError
from ..ga import GAOptions, SurfaceFitness
from ..problem import Problem, Result
from ..registry import register
from .paper_ga import EGA
from .workers import solve

__all__ = ["EGA", "PRESETS", "ega", "solve"]

PRESETS = ("practical", "paper")


def _known_options(options: dict) -> list[str]:
    """The options ``ega`` takes with this preset."""
    if options.get("preset", "practical") == "paper":
        names = [*GAOptions.__dataclass_fields__, *EGA.extra_options]
    else:
        sig = inspect.signature(solve).parameters.values()
        names = [p.name for p in sig if p.kind is p.KEYWORD_ONLY]
        names = [n for n in names if n not in ("rng", "termination", "progress")]
    return sorted({"preset", *names})


@register(
    "ega",
    "a greedy seed (greedy to 2n, decimated to n), then iterated local search with "
    "ruin-and-recreate kicks in 2 threads (--workers), anytime; no OAX generation unless "
    "population >= 2 (then greedy seeds, and the EGA's OAX recombines the population); "
    "preset=paper: the paper's GA, OAX every generation from random starts",
    options=_known_options,
)
def ega(
    problem: Problem, *, rng, termination, progress=None, preset="practical", **options
) -> Result:
    """Minimise Eq. (1) of ``problem.surface`` with the EGA; ``problem.fixed`` never move.

    Parameters
    ----------
    preset : {"practical", "paper"}
        ``"practical"`` (default): :func:`surfopt.optimize.ega.workers.solve` — seeded from
        greedy insertion, exact-delta local moves and OAX on the incremental engine; without a
        budget it stops when stalled (at most 5 s). ``"paper"``: the paper's configuration
        (random start, Npop = 100, Ps = 0.04, Pc = 0.5, Pm = 0.18, l = 2; 50 generations when
        no budget is given).
    **options
        For ``"paper"``: :class:`~surfopt.optimize.ga.GAOptions` fields and :class:`EGA`
        extras; for ``"practical"``: the options of :func:`surfopt.optimize.ega.workers.solve`.
    """
    if preset == "paper":
        fitness = SurfaceFitness.from_problem(problem)
        return EGA(fitness, rng=rng, termination=termination, progress=progress, **options).run()
    if preset == "practical":
        return solve(problem, rng=rng, termination=termination, progress=progress, **options)
    raise ParameterError(f"preset must be one of {', '.join(PRESETS)}, got {preset!r}")
