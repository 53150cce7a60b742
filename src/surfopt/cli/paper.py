"""``surfopt paper``: the paper's experiments, EGA against FGA, with results and figures."""

from __future__ import annotations

import click

from .options import output_options
from .progress import progress_bar


@click.command()
@click.argument("experiment", type=click.Choice(["matching", "function", "face"]))
@click.option(
    "--seeds", type=int, default=5, show_default=True, help="Runs per method (seeds 0..K-1)."
)
@click.option(
    "--evaluations", type=int, default=20000, show_default=True, help="Fitness evaluations per run."
)
@click.option(
    "--generations", type=int, default=None, help="Also stop after this many generations."
)
@click.option("--methods", default="ega,fga", show_default=True, help="Comma-separated: ega, fga.")
@click.option("--workers", type=int, default=1, show_default=True, help="Processes for the runs.")
@click.option("-o", "--output-dir", required=True, help="Folder for results.json and the PNGs.")
@click.option("--no-figures", is_flag=True, help="Only results.json and summary.md.")
@output_options
def paper(
    experiment,
    seeds,
    evaluations,
    generations,
    methods,
    workers,
    output_dir,
    no_figures,
    quiet,
    debug,
):
    """Run the paper's experiment (a) matching, (b) function or (c) face with EGA and FGA.

    Writes OUTPUT_DIR/results.json ({"ega": [{"seed", "best_sse", "history"}, ...], "fga": [...]}),
    summary.md and the figures convergence.png, points.png and surface.png.

    \b
    Examples:
      surfopt paper function --seeds 5 --evaluations 20000 -o docs/paper/function
      surfopt paper matching --seeds 2 --evaluations 2000 -o /tmp/matching -q
    """
    from ..workflows.paper import medians, run

    names = tuple(m.strip() for m in methods.split(",") if m.strip())

    def log(message):
        if not quiet:
            click.echo(message, err=True)

    results = run(
        experiment,
        output_dir,
        seeds=seeds,
        evaluations=evaluations,
        generations=generations,
        methods=names,
        workers=workers,
        log=log,
        progress_factory=lambda desc: progress_bar(desc, quiet),
        figures=not no_figures,
    )
    if not quiet:
        for m, s in medians(results).items():
            click.echo(
                f"{m}: median final error {s['median']:.6g} over {s['runs']} seeds "
                f"(min {s['min']:.6g}, max {s['max']:.6g})",
                err=True,
            )
        click.echo(f"wrote {output_dir}/results.json and figures", err=True)
    return 0
