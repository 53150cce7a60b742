"""``surfopt methods``: list the registered optimizers."""

from __future__ import annotations

import click


@click.command()
def methods():
    """List the optimizers that --method accepts."""
    from ..optimize import DEFAULT_METHOD, registry

    for name in registry.names():
        mark = " (default)" if name == DEFAULT_METHOD else ""
        click.echo(f"{name:22s}{registry.DESCRIPTIONS[name]}{mark}")
