"""The ``surfopt`` command line: a click group and one module per subcommand.

Every user mistake ends as one line on stderr and a non-zero exit code; ``--debug`` shows the
traceback instead.
"""

from __future__ import annotations

import sys

import click

from ..exceptions import SurfoptError


class SurfoptGroup(click.Group):
    """Turns errors into one stderr line and an exit code, for the console script and CliRunner."""

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        argv = list(sys.argv[1:] if args is None else args)
        debug = "--debug" in argv
        try:
            rv = super().main(
                argv, prog_name or "surfopt", complete_var, standalone_mode=False, **extra
            )
        except click.exceptions.Abort:
            click.echo("surfopt: interrupted", err=True)
            rv = 130
        except click.ClickException as exc:
            if debug:
                raise
            click.echo(f"surfopt: error: {exc.format_message()}", err=True)
            rv = exc.exit_code
        except SurfoptError as exc:
            if debug:
                raise
            click.echo(f"surfopt: error: {exc}", err=True)
            rv = 1
        except KeyboardInterrupt:
            click.echo("surfopt: interrupted", err=True)
            rv = 130
        except OSError as exc:  # disk full, permission changed mid-run, ...
            if debug:
                raise
            where = f"{exc.filename}: " if exc.filename else ""
            click.echo(f"surfopt: error: {where}{exc.strerror or exc}", err=True)
            rv = 1
        if not standalone_mode:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)


@click.group(cls=SurfoptGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="surfopt", prog_name="surfopt")
def cli():
    """Turn height images, range images and face scans into optimized triangle meshes.

    \b
    Examples:
      surfopt convert dem.png -o dem.ply -n 1000 --report dem.json
      surfopt convert dem.tif -o dem.obj --fraction 0.01 --time-limit 20
      surfopt demo
    """


def _attach():
    from .batch import batch
    from .convert import convert
    from .demo import demo
    from .methods import methods

    for command in (convert, demo, methods, batch):
        cli.add_command(command)
    from .paper import paper  # the paper's experiments

    cli.add_command(paper)
    from .compare import compare  # methods against the baselines

    cli.add_command(compare)
    from .terrain import terrain  # Cesium quantized-mesh tilesets

    cli.add_command(terrain)


_attach()


def main():
    """Console-script entry point."""
    cli.main()
