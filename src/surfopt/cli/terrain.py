"""``surfopt terrain``: a DEM to a Cesium quantized-mesh tileset."""

from __future__ import annotations

import json

import click


@click.command()
@click.argument("dem", metavar="DEM", type=click.Path(path_type=str))
@click.option("-o", "--output-dir", required=True, help="The tileset's folder (written whole).")
@click.option(
    "--max-zoom",
    type=int,
    default=None,
    help="Deepest level [default: the first whose samples are as dense as the DEM's pixels].",
)
@click.option("--gzip", is_flag=True, help="Gzip the tiles (serve with Content-Encoding: gzip).")
@click.option(
    "--method",
    default="ega",
    show_default=True,
    help="Optimizer run on each tile after greedy insertion; 'greedy' skips it.",
)
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the optimizer.")
@click.option(
    "--tile-time",
    type=float,
    default=1.0,
    show_default=True,
    help="Seconds per optimizer run on a tile (up to three runs per tile).",
)
@click.option("--report", "report_path", default=None, help="Write the JSON report here.")
@click.option(
    "--workers", type=int, default=None, help="Local worker processes [default: the cores]."
)
@click.option(
    "--scheduler",
    default=None,
    metavar="tcp://HOST:PORT",
    help="Run the tiles on the workers of this Dask scheduler.",
)
@click.option("-q", "--quiet", is_flag=True, help="No progress, no summary.")
@click.option("--debug", is_flag=True, help="Show tracebacks.")
def terrain(dem, output_dir, max_zoom, gzip, method, seed, tile_time, report_path, workers,
            scheduler, quiet, debug):  # fmt: skip
    """Write DEM as a Cesium terrain tileset: DIR/layer.json and DIR/{z}/{x}/{y}.terrain.

    The TMS geodetic scheme (EPSG:4326, two tiles at level 0) that CesiumTerrainProvider
    reads. Every tile stays within Cesium's maximum geometric error for its level at every
    valid sample, with no more vertices than greedy insertion needs for it.

    \b
    Examples:
      surfopt terrain dem.tif -o tiles
      surfopt terrain dem.tif -o tiles --max-zoom 12 --gzip --workers 2
    """
    from ..exceptions import ParameterError
    from ..terrain import build_tileset

    if tile_time is not None and not tile_time > 0:
        raise ParameterError(f"--tile-time must be positive, got {tile_time}")
    progress = None
    if not quiet:

        def progress(fraction, message):
            click.echo(f"\r{message}   ", nl=False, err=True)

    report = build_tileset(
        dem, output_dir, max_zoom=max_zoom, gzip=gzip, method=method, seed=seed,
        time_limit=tile_time, workers=workers, scheduler=scheduler, progress=progress,
    )  # fmt: skip
    if report_path:
        with open(report_path, "w") as f:
            json.dump(report, f, indent=1)
    if not quiet:
        click.echo("", err=True)
        top = report["levels"][-1]
        click.echo(
            f"{output_dir}: levels 0-{report['max_zoom']}, {report['tiles']} tiles, "
            f"{report['bytes'] / 1e6:.2f} MB, {report['seconds']:.1f} s; level "
            f"{top['level']}: max error {top['max_error']:.3g} m (bound "
            f"{top['geometric_error']:.3g} m), SSE {top['sse_ratio']:.2f}x greedy's"
        )
