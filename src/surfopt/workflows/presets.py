"""What the conversion's shorthand options mean: ``--quality best``, ``--preset`` and
``--workers``, decided here (not by the command line) so that a Python caller of
:func:`surfopt.convert` gets the conversion the command gives.

Imports nothing heavy: the command line reads :data:`BEST_TIME_LIMIT` for its help text.
"""

from __future__ import annotations

from ..exceptions import ParameterError

#: ``--quality`` choices.
QUALITIES = ("default", "best")
#: ``--quality best`` without a budget: the whole run's time limit (the method gets
#: :data:`surfopt.optimize.refine.METHOD_SHARE` of it, the model search the rest).
BEST_TIME_LIMIT = 10.0


def resolve_quality(quality: str, *, positions: str, time_limit, max_evaluations):
    """``(positions, time_limit)`` under ``quality``.

    ``best`` is the lowest-error combination measured: vertices off the grid
    (``positions="free"``, which implies ddt, lsq and a search under that model) and, unless a
    budget is given, :data:`BEST_TIME_LIMIT` seconds; an explicit choice is kept.
    """
    if quality not in QUALITIES:
        raise ParameterError(f"--quality must be one of {', '.join(QUALITIES)}, got {quality!r}")
    if quality == "best":
        if positions in (None, "grid"):
            positions = "free"
        if time_limit is None and max_evaluations is None:
            time_limit = BEST_TIME_LIMIT
    return positions or "grid", time_limit


def method_keywords(method, *, preset=None, workers=None) -> dict:
    """The optimizer keywords ``--preset`` and ``--workers`` give for ``method``.

    ``preset`` (practical or paper) applies to ega only and is refused for any other method;
    ``workers`` is the default search's thread count (the mesh depends on it), refused with
    ``preset="paper"`` and meaning nothing to the other methods (the tiled path runs its tiles
    on that many processes instead).
    """
    from ..optimize import DEFAULT_METHOD

    is_ega = (method or DEFAULT_METHOD) == "ega"
    out: dict = {}
    if preset is not None:
        if not is_ega:
            raise ParameterError("--preset applies to --method ega only")
        out["preset"] = preset
    if workers is not None and is_ega:
        if preset == "paper":  # the paper's generational EGA is one sequential loop
            raise ParameterError(
                "--workers applies to the default search; --preset paper runs the paper's "
                "EGA in one thread"
            )
        out["workers"] = workers
    return out
