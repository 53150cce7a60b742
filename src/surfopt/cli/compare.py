"""``surfopt compare``: our methods against greedy meshers and quadric decimators, at the same n."""

from __future__ import annotations

import shlex
import sys

import click

from .options import importer_kwargs, importer_options, output_options


@click.command()
@click.argument("input_path", metavar="INPUT", type=click.Path(dir_okay=True, path_type=str))
@click.option("-o", "--output-dir", required=True, help="Folder for compare.md, compare.csv, PNGs.")
@click.option("-n", "n", type=int, default=None, help="Vertex count (corners included).")
@click.option(
    "--fraction", type=float, default=None, help="Vertex count as a fraction of the valid points."
)
@click.option(
    "--methods",
    default="ega,fga,greedy,pydelatin,fast-simplification,open3d,uniform,random",
    show_default=True,
    help="Comma-separated methods: registry methods and decimators (fast-simplification, open3d).",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Random seed.")
@click.option(
    "--time-limit", type=float, default=None, help="Seconds each optimizer may run (per n)."
)
@click.option("--max-evaluations", type=int, default=None, help="Fitness evaluations allowed.")
@click.option(
    "--sweep",
    default=None,
    metavar="F1,F2,...",
    help="Also run every method at these fractions of the valid points (error-vs-n curves), "
    "e.g. 0.002,0.005,0.01,0.02.",
)
@click.option(
    "--decimator-z-scale",
    default="auto",
    show_default=True,
    help="Height multiplier before quadric decimation: a number, or 'auto' (1; divided by 10 "
    "each time the decimator stalls above its target).",
)
@click.option("--no-pictures", is_flag=True, help="Tables only.")
@importer_options
@output_options
def compare(
    input_path,
    output_dir,
    n,
    fraction,
    methods,
    seed,
    time_limit,
    max_evaluations,
    sweep,
    decimator_z_scale,
    no_pictures,
    quiet,
    debug,
    **params,
):
    """Compare methods at the same vertex count, all scored by one evaluator.

    Writes OUTPUT_DIR/compare.md and compare.csv (SSE, RMSE, max error, vertices, gaps, folds,
    seconds) and meshes.png, errors.png (and sweep.png, sweep.csv with --sweep). An unknown
    method name is an error before any work; a decimator whose package is missing or fails is
    skipped with a note in the table.

    \b
    Examples:
      surfopt compare dem.png -o cmp/ --fraction 0.01
      surfopt compare disp.npz -o cmp/ -n 2000 --methods greedy,pydelatin,open3d
      surfopt compare dem.tif -o cmp/ --fraction 0.01 --sweep 0.002,0.005,0.01,0.02
    """
    from ..baselines.decimators import resolve_z_scale
    from ..io import read_surface
    from ..workflows.compare import compare as run_compare
    from ..workflows.compare import (
        parse_fractions,
        parse_methods,
        prepare_output_dir,
        write_outputs,
    )
    from ..workflows.compare import sweep as run_sweep
    from ..workflows.convert import ConvertOptions

    names = parse_methods(methods)
    fractions = parse_fractions(sweep) if sweep is not None else []
    z_scale = "auto" if decimator_z_scale == "auto" else _z_number(decimator_z_scale)
    if z_scale != "auto":
        resolve_z_scale(z_scale)  # rejects 0, negatives, inf before any work
    from ..export import check_not_inputs
    from ..workflows.compare import output_files
    from ..workflows.convert import checked_vertex_count, input_files

    prepare_output_dir(output_dir)
    importer = importer_kwargs(params)
    kind = params.pop("kind")
    # the budget options, checked before the input is read
    budget_options = ConvertOptions(
        n=n, fraction=fraction, time_limit=time_limit, max_evaluations=max_evaluations
    )
    inputs = input_files(input_path, ConvertOptions(importer=importer))
    check_not_inputs(
        output_files(output_dir, pictures=not no_pictures, sweep=bool(fractions)), inputs
    )
    surface = read_surface(input_path, kind=kind, **importer)
    budget = checked_vertex_count(input_path, surface, budget_options)

    def log(message):
        if not quiet:
            click.echo(f"compare: {message}", err=True)

    runs = run_compare(
        surface,
        budget,
        names,
        seed=seed,
        time_limit=time_limit,
        max_evaluations=max_evaluations,
        z_scale=z_scale,
        error_maps=not no_pictures,
        log=log,
    )
    rows = None
    if fractions:
        rows = run_sweep(
            surface,
            fractions,
            names,
            seed=seed,
            time_limit=time_limit,
            max_evaluations=max_evaluations,
            z_scale=z_scale,
            log=log,
        )
    settings = {"seed": seed, "time limit": f"{time_limit} s" if time_limit else "method default"}
    settings["decimator z-scale"] = decimator_z_scale
    written = write_outputs(
        output_dir,
        surface,
        runs,
        sweep_rows=rows,
        input_name=click.format_filename(input_path, shorten=True),
        command="surfopt " + " ".join(shlex.quote(a) for a in sys.argv[1:])
        if sys.argv and sys.argv[0].endswith("surfopt")
        else None,
        settings=settings,
        pictures=not no_pictures,
        inputs=inputs,
    )
    if not quiet:
        click.echo(f"wrote {', '.join(str(p) for p in written)}", err=True)
    return 0


def _z_number(text):
    from ..exceptions import ParameterError

    try:
        return float(text)
    except ValueError:
        raise ParameterError(
            f"--decimator-z-scale: must be a positive number or 'auto', got {text!r}"
        ) from None
