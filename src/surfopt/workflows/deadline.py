"""The conversion's one clock: which :class:`~surfopt.optimize.budget.Deadline` a conversion
runs under, decided here, at the top, from the options, so that nothing below (the optimizer
call, the tiles) looks at a method's name or a preset to know how long it may run.
"""

from __future__ import annotations

from ..optimize.budget import Deadline, default_time_cap

#: What a conversion keeps from its time limit for encoding the mesh and the report: 50 ms,
#: 40 ns per grid point (the evaluation with its error map) and 2 us per vertex.
ENCODE_RESERVE = (0.05, 4e-8, 2e-6)


def encode_reserve(n_points: int, n: int) -> float:
    """Seconds kept for the encoding of the outputs (see :data:`ENCODE_RESERVE`)."""
    base, per_point, per_vertex = ENCODE_RESERVE
    return base + per_point * n_points + per_vertex * n


def conversion_deadline(options, n_points: int, start: float, *, tiled: bool = False):
    """The clock of one conversion with ``options`` on ``n_points`` grid points.

    - A ``--time-limit``: that many seconds from the start, spent (no stall rule).
    - No budget at all: a searching method gets the size-scaled default cap. Untiled, ega
      searches for :func:`surfopt.optimize.ega.workers.default_search_limit` seconds under its
      stall rule; tiled, every method but greedy shares
      :func:`surfopt.optimize.budget.default_time_cap` seconds, ega's practical preset keeping
      its stall rule in each tile.
    - ``--max-evaluations`` alone (or greedy, which ignores budgets): no clock, so the mesh is
      a function of the seed.

    Returns
    -------
    Deadline
    """
    from ..optimize import DEFAULT_METHOD

    method = options.method or DEFAULT_METHOD
    if tiled and method == "greedy":  # each tile's greedy runs to n, whatever the clock
        return Deadline(start)
    if options.time_limit is not None:
        return Deadline(start, float(options.time_limit))
    if options.max_evaluations is not None:
        return Deadline(start)
    if tiled:
        stall = method == "ega" and options.method_options.get("preset", "practical") == "practical"
        return Deadline(start, default_time_cap(n_points), default=True, keeps_stall=stall)
    if method != "ega":
        return Deadline(start)
    from ..optimize.ega.workers import default_search_limit

    seconds = options.method_options.get("default_time_limit") or default_search_limit(n_points)
    return Deadline(start, float(seconds), default=True, keeps_stall=True)
