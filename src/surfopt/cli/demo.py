"""``surfopt demo``: the bundled real input (matplotlib's Jacksboro fault DEM), end to end."""

from __future__ import annotations

from pathlib import Path

import click

from .convert import summary_line
from .options import output_options
from .progress import progress_bar


def demo_input() -> Path:
    """Path of the real DEM that matplotlib ships (344 x 403, int16 metres)."""
    from matplotlib import cbook

    return Path(cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))


@click.command()
@click.option(
    "-o", "--output-dir", default="demo_out", show_default=True, help="Folder for the outputs."
)
@click.option("-n", "n", type=int, default=1000, show_default=True, help="Vertex count.")
@click.option("--method", default=None, help="Optimizer (default: the default method).")
@click.option("--time-limit", type=float, default=None, help="Seconds the optimizer may run.")
@click.option("--seed", type=int, default=0, show_default=True)
@output_options
def demo(output_dir, n, method, time_limit, seed, quiet, debug):
    """Mesh the Jacksboro fault DEM: PLY, OBJ, JSON report and PNG picture in OUTPUT_DIR."""
    from ..workflows.convert import ConvertOptions
    from ..workflows.convert import convert as run_convert

    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    src = demo_input()
    options = ConvertOptions(
        n=n, method=method, seed=seed, time_limit=time_limit, importer={"key": "elevation"}
    )
    with progress_bar("optimizing", quiet) as progress:
        report = run_convert(
            src,
            [out / "jacksboro.ply", out / "jacksboro.obj"],
            options,
            report_path=out / "jacksboro.json",
            picture_path=out / "jacksboro.png",
            progress=progress,
        )
    if not quiet:
        click.echo(summary_line(report), err=True)
        click.echo(f"wrote {out}/jacksboro.{{ply,obj,json,png}}", err=True)
    return 0
