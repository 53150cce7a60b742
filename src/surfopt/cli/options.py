"""Option decorators shared by the subcommands, so every command spells an option the same way."""

from __future__ import annotations

import click


def _compose(*decorators):
    def deco(fn):
        for d in reversed(decorators):
            fn = d(fn)
        return fn

    return deco


def budget_options(fn):
    """-n / --fraction, --method, --seed, --time-limit, --max-evaluations."""
    return _compose(
        click.option("-n", "n", type=int, default=None, help="Vertex count (corners included)."),
        click.option(
            "--fraction",
            type=float,
            default=None,
            help="Vertex count as a fraction of the valid points.",
        ),
        click.option("--method", default=None, help="Optimizer (see `surfopt methods`)."),
        click.option("--seed", type=int, default=0, show_default=True, help="Random seed."),
        click.option(
            "--time-limit", type=float, default=None, help="Seconds the optimizer may run."
        ),
        click.option(
            "--max-evaluations", type=int, default=None, help="Fitness evaluations allowed."
        ),
    )(fn)


def importer_options(fn):
    """--kind and the options of every importer; unused ones stay None."""
    return _compose(
        click.option(
            "--kind",
            type=click.Choice(["auto", "height", "range", "cylinder"]),
            default="auto",
            show_default=True,
            help="What the input is.",
        ),
        click.option("--z-scale", type=float, default=None, help="Height units per stored unit."),
        click.option("--spacing", default=None, help="Grid spacing: S or SY,SX (world units)."),
        click.option(
            "--invalid",
            "invalid_value",
            type=float,
            default=None,
            help="Stored value meaning no data.",
        ),
        click.option("--key", default=None, help="Array name inside an .npz file."),
    )(fn)


def importer_kwargs(params: dict) -> dict:
    """Pull the importer options out of a command's parameters (None = not given)."""
    names = ("z_scale", "spacing", "invalid_value", "key") + tuple(EXTRA_IMPORTER_OPTIONS)
    out = {k: params.pop(k) for k in names if k in params}
    return {k: v for k, v in out.items() if v is not None}


#: Names of importer options that other modules add to ``importer_options``.
EXTRA_IMPORTER_OPTIONS: list[str] = []


def output_options(fn):
    """-q and --debug."""
    return _compose(
        click.option("-q", "--quiet", is_flag=True, help="No progress bar or summary."),
        click.option("--debug", is_flag=True, help="Show tracebacks."),
    )(fn)
