"""Method spec strings of ``surfopt compare``: ``ega+ddt+lsq+loop`` -> a method and its options.

``+free`` is ``positions="free"`` (vertices off the grid, with DDT flips, least-squares heights
and a model search after the method): ``ega+free`` is the ``--quality best`` combination.
"""

from __future__ import annotations

from ..exceptions import ParameterError

__all__ = ["SPEC_MODIFIERS", "parse_spec"]

#: Modifiers of a method spec string (``greedy+ddt+lsq+loop``).
SPEC_MODIFIERS = ("ddt", "lsq", "loop", "paper", "free")


def parse_spec(spec: str) -> tuple[str, dict]:
    """``"greedy+ddt+lsq+loop"`` -> ``("greedy", {"triangulation": "ddt", "heights": "lsq",
    "in_loop": True})``. ``loop=S`` gives a budget of S seconds.

    >>> parse_spec("greedy+lsq")
    ('greedy', {'heights': 'lsq'})
    >>> parse_spec("ega+ddt+loop=3")
    ('ega', {'triangulation': 'ddt', 'in_loop': 3.0})
    >>> parse_spec("ega+free")
    ('ega', {'positions': 'free'})
    """
    parts = [p.strip() for p in str(spec).split("+")]
    base, mods = parts[0], parts[1:]
    opts: dict = {}
    for m in mods:
        name, _, value = m.partition("=")
        if name not in SPEC_MODIFIERS or (value and name != "loop"):
            raise ParameterError(
                f"method {spec!r}: unknown modifier {m!r}; use +ddt, +lsq, +loop, +loop=SECONDS, "
                "+free or +paper"
            )
        if name == "paper":  # ega+paper: the paper's pure EGA preset
            opts["preset"] = "paper"
        elif name == "free":
            opts["positions"] = "free"
        elif name == "ddt":
            opts["triangulation"] = "ddt"
        elif name == "lsq":
            opts["heights"] = "lsq"
        else:
            try:
                opts["in_loop"] = float(value) if value else True
            except ValueError:
                raise ParameterError(f"method {spec!r}: +loop=SECONDS needs a number") from None
    if not base:
        raise ParameterError(f"method {spec!r}: no base method before the modifiers")
    return base, opts
