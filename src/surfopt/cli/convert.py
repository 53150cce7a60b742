"""``surfopt convert``: one input file to an optimized mesh, report and picture."""

from __future__ import annotations

import click

from .options import (
    budget_options,
    convert_options,
    export_options,
    importer_options,
    output_options,
    tile_kwargs,
    tile_options,
    workers_option,
)
from .progress import progress_bar


@click.command()
@click.argument("input_path", metavar="INPUT", type=click.Path(dir_okay=True, path_type=str))
@click.option(
    "-o",
    "--output",
    default=None,
    help="Output mesh, by extension: .ply (binary) .obj .stl .glb .gltf .terrain.",
)
@budget_options
@workers_option
@click.option("--report", "report_path", default=None, help="Write the JSON error report here.")
@click.option(
    "--picture", "picture_path", default=None, help="Write a PNG of mesh and error map here."
)
@click.option("--ascii", is_flag=True, help="ASCII PLY instead of binary.")
@click.option(
    "--baselines",
    is_flag=True,
    help="Add to the report the figures of fast-simplification, greedy and pydelatin at the "
    "same n, and our SSE's ratio to each.",
)
@importer_options
@export_options
@tile_options
@output_options
def convert(
    input_path, output, report_path, picture_path, ascii, baselines, quiet, debug, **params
):
    """Convert a height image, range image or scan to an optimized mesh.

    \b
    Examples:
      surfopt convert dem.png -o dem.ply -n 1000 --report dem.json
      surfopt convert depth.png -o depth.obj --fraction 0.01 --kind range --depth-scale 0.001
      surfopt convert dem.tif -o dem.ply -n 5000 --report dem.json      # GeoTIFF: UTM x, y
      surfopt convert dem.tif -o dem.stl -n 5000 --solid 10             # a print solid
    """
    tiles = tile_kwargs(params)
    if output is None and tiles.tiles_out is None:
        raise click.UsageError("Missing option '-o' / '--output'.")
    from ..workflows.convert import convert as run_convert

    options = convert_options(params, ascii=ascii, baselines=baselines)
    with progress_bar("optimizing", quiet) as progress:
        report = run_convert(
            input_path,
            output,
            options,
            report_path=report_path,
            picture_path=picture_path,
            progress=progress,
            tiles=tiles,
        )
    if not quiet:
        click.echo(summary_line(report), err=True)
    return 0


def summary_line(report: dict) -> str:
    """One human line: what was written, how good it is and why the optimizer stopped
    (the report's ``stopped_by``: stalled, time_limit, max_evaluations, completed, ...)."""
    out = report["output"]
    out = out if isinstance(out, str) else " + ".join(out)
    why = report.get("stopped_by")
    return (
        f"{out}: {report['n_vertices']} vertices, {report['faces_exported']} faces, "
        f"SSE {report['sse']:.6g}, RMSE {report['rmse']:.4g}, max error {report['max_error']:.4g} "
        f"({report['kind']} input, {report['method']}, {report['seconds_total']:.1f} s"
        + (f", {report['tiles']['count']} tiles" if "tiles" in report else "")
        + (f", {why})" if why else ")")
        + (f"; note: {note}" if (note := (report.get("info") or {}).get("note")) else "")
    )
