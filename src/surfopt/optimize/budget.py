"""The one budget every optimizer honours: evaluations, seconds, generations and "stalled".

A :class:`Termination` counts the evaluations a method spends (:meth:`Termination.spend`), the
generations it completes and the best Eq. (1) it has seen (:meth:`Termination.note`), and says
when to stop (:meth:`Termination.done`) and why (:attr:`Termination.stopped_by`, copied into
``Result.info["stopped_by"]`` and the report):

``"time_limit"``
    ``time_limit`` seconds have passed since the budget was made.
``"max_evaluations"``
    ``max_evaluations`` evaluations are spent (one fitness call, one trial move, one greedy
    insertion: each method's docstring says what it counts).
``"generations"``
    ``generations`` generations are complete.
``"stalled"``
    The :class:`Stall` rule: the best SSE improved by less than ``rtol`` (relative) over the
    last ``window`` evaluations.
``"converged"``, ``"completed"``, ``"target"``
    Set by the method itself (:meth:`Termination.stop`): nothing left to improve, the method
    ran to its natural end (greedy reached n), or an error target was met.

Everything but ``time_limit`` depends on evaluation counts only, so a run bounded by them is a
function of its seed, on any machine under any load. Only ``time_limit`` reads the clock
(``time.perf_counter``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..exceptions import ParameterError

__all__ = [
    "STOP_REASONS",
    "Deadline",
    "Stall",
    "Termination",
    "default_time_cap",
    "final_reserve",
]

#: Seconds a searching method's run without a budget takes at most, untiled or tiled:
#: ``DEFAULT_CAP_PER_MPOINT`` per million grid points, within [``DEFAULT_CAP_MIN``,
#: ``DEFAULT_CAP_MAX``] (5 s up to 5 M points, 60 s from 60 M points, e.g. 8192²).
DEFAULT_CAP_MIN = 5.0
DEFAULT_CAP_MAX = 60.0
DEFAULT_CAP_PER_MPOINT = 1.0


def default_time_cap(n_points: int) -> float:
    """Seconds a run without a budget takes at most (see :data:`DEFAULT_CAP_MIN`).

    Examples
    --------
    >>> default_time_cap(8192 * 8192), default_time_cap(4097 * 4097), default_time_cap(10**6)
    (60.0, 16.785409, 5.0)
    """
    cap = DEFAULT_CAP_PER_MPOINT * int(n_points) / 1e6
    return float(np.clip(cap, DEFAULT_CAP_MIN, DEFAULT_CAP_MAX))


#: What a run keeps from its time limit for the steps after the search (the final evaluation,
#: :func:`surfopt.optimize.finalize`, and the last kernel call): ``RESERVE_SECONDS``,
#: ``RESERVE_PER_POINT`` per grid point and ``RESERVE_FRACTION_ABOVE_FLOOR`` of the limit above
#: 5 s, at most ``RESERVE_MAX_SHARE`` of the limit. Measured: 4096², a 16.8-s cap, 0.4 s over
#: with the 20 ns alone; the inputs of ``bench_time_to_quality.py`` 5.01-5.06 s at a 5-s limit
#: without the 0.1 s.
RESERVE_SECONDS = 0.1
RESERVE_PER_POINT = 2e-8
RESERVE_FRACTION_ABOVE_FLOOR = 0.05
RESERVE_MAX_SHARE = 0.2


def final_reserve(n_points: int, limit: float) -> float:
    """Seconds of a ``limit``-second run kept for what follows the search (see
    :data:`RESERVE_SECONDS`).

    Examples
    --------
    >>> round(final_reserve(10**6, 5.0), 3), round(final_reserve(8192 * 8192, 60.0), 2)
    (0.12, 4.19)
    >>> round(final_reserve(10**6, 0.2), 3)
    0.04
    """
    r = RESERVE_SECONDS + RESERVE_PER_POINT * int(n_points)
    r += RESERVE_FRACTION_ABOVE_FLOOR * max(limit - DEFAULT_CAP_MIN, 0.0)
    return min(r, RESERVE_MAX_SHARE * limit)


STOP_REASONS = (
    "completed",
    "converged",
    "stalled",
    "time_limit",
    "max_evaluations",
    "generations",
    "target",
)


def _positive(name: str, value, whole: bool = False):
    """``value`` as a positive float (int when ``whole``), or None; a ParameterError otherwise."""
    if value is None:
        return None
    if isinstance(value, (bool, str, bytes)) or not isinstance(value, (int, float, np.number)):
        what = "whole number" if whole else "number"
        raise ParameterError(f"{name} must be a positive {what}, got {value!r}")
    v = float(value)
    if not (np.isfinite(v) and v > 0) or (whole and v != int(v)):
        what = "whole number" if whole else "number"
        raise ParameterError(f"{name} must be a positive {what}, got {value!r}")
    return int(v) if whole else v


@dataclass(frozen=True)
class Stall:
    """Stop once the best SSE improved by less than ``rtol`` over ``window`` evaluations.

    The window starts at the first :meth:`Termination.note` and is re-anchored at the current
    best whenever the best drops below ``anchor * (1 - rtol)``; the run has
    stalled when ``window`` evaluations pass without such a drop.

    Attributes
    ----------
    window : int
        Evaluations without a relative gain of ``rtol``.
    rtol : float
        Relative gain that counts as progress.
    """

    window: int
    rtol: float = 1e-3

    def __post_init__(self):
        _positive("stall window", self.window, whole=True)
        if not (np.isfinite(self.rtol) and 0 <= self.rtol < 1):
            raise ParameterError(f"stall rtol must lie in [0, 1), got {self.rtol!r}")


class Termination:
    """Budgets that stop an optimizer; whichever is reached first wins.

    Parameters
    ----------
    time_limit : float, optional
        Wall-clock seconds from construction.
    max_evaluations : int, optional
    generations : int, optional
    stall : Stall, optional
        Stop when the best SSE stalls (see :class:`Stall`).

    Attributes
    ----------
    evaluations : int
        Spent so far (:meth:`spend`).
    stopped_by : str or None
        Why :meth:`done` first answered True (one of :data:`STOP_REASONS`), or what the
        method set with :meth:`stop`.
    """

    def __init__(self, time_limit=None, max_evaluations=None, generations=None, *, stall=None):
        self.time_limit = _positive("time_limit", time_limit)
        self.max_evaluations = _positive("max_evaluations", max_evaluations, whole=True)
        self.generations = _positive("generations", generations, whole=True)
        if stall is not None and not isinstance(stall, Stall):
            raise ParameterError(f"stall must be a Stall rule, got {stall!r}")
        self.stall = stall
        self.evaluations = 0
        self.generation = 0
        self.stopped_by: str | None = None
        self.best = np.inf
        self._anchor = (0, np.inf)  # (evaluations, best) where the stall window starts
        self.start = time.perf_counter()

    # ------------------------------------------------------------------ accounting
    def spend(self, k: int = 1) -> None:
        """Count ``k`` evaluations."""
        self.evaluations += int(k)

    def note(self, best: float) -> None:
        """Record the best SSE so far (for the stall rule)."""
        best = float(best)
        if best < self.best:
            self.best = best
        anchor = self._anchor[1]
        rtol = self.stall.rtol if self.stall is not None else 0.0
        if not np.isfinite(anchor) or self.best < anchor * (1 - rtol):
            self._anchor = (self.evaluations, self.best)

    def stop(self, reason: str) -> None:
        """The method stops by itself (``"converged"``, ``"completed"``, ``"target"``)."""
        if reason not in STOP_REASONS:
            raise ValueError(f"unknown stop reason {reason!r}")
        if self.stopped_by is None:
            self.stopped_by = reason

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def left_evaluations(self) -> int:
        """Evaluations left before ``max_evaluations`` or, unless the best improves first, the
        stall window ends (a huge number without either), so that a kernel call sized by it
        stops on time."""
        left = 1 << 60
        if self.max_evaluations is not None:
            left = max(self.max_evaluations - self.evaluations, 0)
        if self.stall is not None and np.isfinite(self._anchor[1]):
            left = min(left, max(self._anchor[0] + self.stall.window - self.evaluations, 0))
        return left

    def left_seconds(self) -> float | None:
        """Seconds left, or None without a time limit."""
        if self.time_limit is None:
            return None
        return max(self.time_limit - self.elapsed(), 0.0)

    # ------------------------------------------------------------------ decisions
    def reason(self, evaluations=None, generation=None) -> str | None:
        """The budget that is spent (first in the order of :data:`STOP_REASONS`), or None."""
        ev = self.evaluations if evaluations is None else evaluations
        gen = self.generation if generation is None else generation
        if self.max_evaluations is not None and ev >= self.max_evaluations:
            return "max_evaluations"
        if self.generations is not None and gen >= self.generations:
            return "generations"
        if self.stall is not None and ev - self._anchor[0] >= self.stall.window:
            return "stalled"
        if self.time_limit is not None and self.elapsed() >= self.time_limit:
            return "time_limit"
        return None

    def done(self, evaluations=None, generation=None) -> bool:
        """True once any budget is spent (and :attr:`stopped_by` names it).

        ``evaluations`` and ``generation`` default to the counts kept here; pass them to ask
        about counts kept elsewhere.
        """
        if self.stopped_by is not None and evaluations is None and generation is None:
            return True
        r = self.reason(evaluations, generation)
        if r is not None and self.stopped_by is None:
            self.stopped_by = r
        return r is not None

    def progress(self, evaluations=None, generation=None) -> float:
        """Fraction in [0, 1] of the tightest budget spent (0 when there is none)."""
        ev = self.evaluations if evaluations is None else evaluations
        gen = self.generation if generation is None else generation
        p = 0.0
        if self.time_limit is not None:
            p = max(p, self.elapsed() / self.time_limit)
        if self.max_evaluations is not None:
            p = max(p, ev / self.max_evaluations)
        if self.generations is not None:
            p = max(p, gen / self.generations)
        if self.stall is not None:
            p = max(p, (ev - self._anchor[0]) / self.stall.window)
        return min(p, 1.0)

    fraction = progress

    @property
    def bounded(self) -> bool:
        """Whether any budget is set (a stall rule counts)."""
        return not (
            self.time_limit is None
            and self.max_evaluations is None
            and self.generations is None
            and self.stall is None
        )

    # ------------------------------------------------------------------ derived budgets
    def share(self, max_evaluations=None) -> Termination:
        """A budget for one of several workers: the same clock and limits, its own evaluation
        count and ``max_evaluations`` share."""
        t = Termination(self.time_limit, None, self.generations, stall=self.stall)
        t.max_evaluations = None if max_evaluations is None else int(max_evaluations)
        t.start = self.start
        return t

    def until(self, time_limit: float) -> Termination:
        """This budget with a clock that ends at ``time_limit`` seconds (from the same start),
        for a stage that a later stage follows within the same limit: every count, the stall
        rule and :attr:`stopped_by` stay this budget's own (:class:`_EarlierClock`)."""
        return _EarlierClock(self, _positive("time_limit", time_limit))

    def with_defaults(self, *, time_limit=None, stall=None) -> Termination:
        """This budget, or, when it has none, one with these defaults (same clock)."""
        if self.bounded:
            return self
        t = Termination(time_limit, stall=stall)
        t.start = self.start
        return t

    def __repr__(self):
        parts = [
            f"{k}={getattr(self, k)!r}"
            for k in ("time_limit", "max_evaluations", "generations", "stall")
            if getattr(self, k) is not None
        ]
        return f"Termination({', '.join(parts)})"


class _EarlierClock(Termination):
    """A view of a :class:`Termination` whose time limit ends earlier (:meth:`Termination.until`).

    Attribute reads and writes go to the parent, except ``time_limit``: evaluations spent and
    the reason a stage stopped are the parent's, so the stage after it sees them.
    """

    def __init__(self, parent: Termination, time_limit: float):
        object.__setattr__(self, "_parent", parent)
        object.__setattr__(self, "time_limit", time_limit)

    def __getattr__(self, name):  # only for names this view does not hold itself
        return getattr(self._parent, name)

    def __setattr__(self, name, value):
        if name == "time_limit":
            object.__setattr__(self, name, value)
        else:
            setattr(self._parent, name, value)


@dataclass(frozen=True)
class Deadline:
    """One conversion's clock, made once by the workflow; every stage takes its share of it.

    Reading has already spent its share when a stage asks (the clock runs from ``start``);
    the optimizer gets what is left less what the stages after it keep (:meth:`left`), and a
    tiled run shares that among its tiles (:class:`surfopt.tiles.pipeline.TimeShares`).

    Parameters
    ----------
    start : float
        ``time.perf_counter()`` when the conversion started.
    seconds : float or None
        The whole conversion's seconds; None: no clock (evaluation budgets only).
    default : bool
        The seconds are the size-scaled default cap, not a limit the user gave.
    keeps_stall : bool
        The optimizer keeps its stall rule under this clock (it takes the limit as
        ``default_time_limit``, a cap, rather than ``time_limit``, a budget to spend).

    Examples
    --------
    >>> d = Deadline(time.perf_counter(), 10.0)
    >>> 9.0 < d.left(reserve=0.5) <= 9.5
    True
    >>> sorted(Deadline(0.0, None).optimizer_keywords())
    []
    """

    start: float
    seconds: float | None = None
    default: bool = False
    keeps_stall: bool = False

    #: The least limit a stage is given, however late it starts (0 would mean "no search").
    FLOOR = 1e-3

    @property
    def end(self) -> float | None:
        """``time.perf_counter()`` by which everything should be done (None: no clock)."""
        return None if self.seconds is None else self.start + self.seconds

    @property
    def optimizer_key(self) -> str:
        """The optimizer keyword that takes this clock's limit."""
        return "default_time_limit" if self.keeps_stall else "time_limit"

    def left(self, reserve: float = 0.0) -> float | None:
        """Seconds left now, less ``reserve`` for what follows (at least :attr:`FLOOR`)."""
        if self.seconds is None:
            return None
        return max(self.end - time.perf_counter() - float(reserve), self.FLOOR)

    def optimizer_keywords(self, reserve: float = 0.0) -> dict:
        """``{optimizer_key: left(reserve)}``, or nothing without a clock."""
        if self.seconds is None:
            return {}
        return {self.optimizer_key: self.left(reserve)}
