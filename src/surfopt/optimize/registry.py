"""The one place optimizers plug in.

A method is a function ``solve(problem, *, rng, termination, progress, **options) -> Result``
registered under a name. It may leave ``Result.triangles`` and ``Result.sse`` empty:
:func:`surfopt.optimize.optimize` always re-measures the final selection with the evaluator, so
every method is scored the same way.
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import ParameterError

METHODS: dict[str, Callable] = {}
DESCRIPTIONS: dict[str, str] = {}


def register(name: str, description: str = ""):
    """Decorator: make ``fn`` available as ``optimize(..., method=name)``."""

    def deco(fn):
        if name in METHODS:
            raise RuntimeError(f"method {name!r} registered twice")
        METHODS[name] = fn
        DESCRIPTIONS[name] = description or (fn.__doc__ or "").strip().split("\n")[0]
        return fn

    return deco


def get(name: str) -> Callable:
    _load_builtin()
    try:
        return METHODS[name]
    except KeyError:
        raise ParameterError(
            f"unknown method {name!r}; choose from {', '.join(sorted(METHODS))}"
        ) from None


def names() -> list[str]:
    _load_builtin()
    return sorted(METHODS)


def _load_builtin():
    # Importing the modules registers their methods; done lazily so numba compiles on first use.
    import importlib

    for module in BUILTIN_MODULES:
        importlib.import_module(f"{__package__}.{module}")


BUILTIN_MODULES = ("baselines", "greedy", "ega", "fga", "pydelatin_method")
