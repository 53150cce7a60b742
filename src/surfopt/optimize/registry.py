"""The one place optimizers plug in.

A method is a function ``solve(problem, *, rng, termination, progress, **options) -> Result``
registered under a name. It may leave ``Result.triangles`` and ``Result.sse`` empty:
:func:`surfopt.optimize.optimize` always re-measures the final selection with the evaluator, so
every method is scored the same way.
"""

from __future__ import annotations

from collections.abc import Callable

from ..exceptions import ParameterError

METHODS: dict[str, Callable] = {}
DESCRIPTIONS: dict[str, str] = {}


OPTIONS: dict[str, Callable] = {}
#: Keywords every method takes from :func:`surfopt.optimize.optimize` itself.
_COMMON = ("problem", "rng", "termination", "progress")


def _signature_options(fn) -> Callable:
    import inspect

    params = inspect.signature(fn).parameters.values()
    names = sorted(
        p.name
        for p in params
        if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name not in _COMMON
    )
    return lambda options: names


def register(
    name: str,
    description: str = "",
    options: Callable | None = None,
):
    """Decorator: make ``fn`` available as ``optimize(..., method=name)``.

    ``options(given) -> names`` lists the options the method takes (they may depend on the
    given ones, e.g. a preset); by default, the keyword parameters of ``fn``.
    """

    def deco(fn):
        if name in METHODS:
            raise RuntimeError(f"method {name!r} registered twice")
        METHODS[name] = fn
        DESCRIPTIONS[name] = description or (fn.__doc__ or "").strip().split("\n")[0]
        OPTIONS[name] = options if options is not None else _signature_options(fn)
        return fn

    return deco


def check_options(name: str, options: dict) -> None:
    """Reject options ``name`` does not take, by name (a misspelling is not silently ignored).

    Raises
    ------
    ParameterError
        ``unknown option 'popluation' for method 'ega'; known: ...``
    """
    get(name)
    known = list(OPTIONS[name](options))
    unknown = [k for k in options if k not in known]
    if unknown:
        k = unknown[0]
        more = f" (and {', '.join(map(repr, unknown[1:]))})" if len(unknown) > 1 else ""
        raise ParameterError(
            f"unknown option {k!r}{more} for method {name!r}; "
            f"known: {', '.join(known) if known else 'none'}"
        )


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
    # Importing the modules registers their methods; done lazily so `import surfopt` stays light.
    import importlib

    for module in BUILTIN_MODULES:
        importlib.import_module(module)


BUILTIN_MODULES = (
    "surfopt.optimize.greedy",
    "surfopt.optimize.ega",
    "surfopt.optimize.fga",
    "surfopt.baselines.simple",
    "surfopt.baselines.pydelatin",
)
