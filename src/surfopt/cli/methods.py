"""``surfopt methods``: list the registered optimizers, each as it runs by default."""

from __future__ import annotations

import shutil
import textwrap

import click


@click.command()
def methods():
    """List the optimizers that --method accepts, each as it runs by default."""
    from ..optimize import DEFAULT_METHOD, registry

    width = max(60, min(100, shutil.get_terminal_size((100, 20)).columns))
    for name in registry.names():
        head = f"{name} (default)" if name == DEFAULT_METHOD else name
        text = textwrap.wrap(registry.DESCRIPTIONS[name], width - 24) or [""]
        click.echo(f"{head:22s}  {text[0]}")
        for more in text[1:]:
            click.echo(f"{'':24s}{more}")
