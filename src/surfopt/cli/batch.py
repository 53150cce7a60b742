"""``surfopt batch``: a folder of inputs to meshes and reports, locally or on a Dask cluster."""

from __future__ import annotations

import sys

import click

from .options import (
    budget_options,
    convert_options,
    importer_options,
    output_options,
    shape_options,
)


@click.command()
@click.argument("in_dir", metavar="IN_DIR", type=click.Path(path_type=str))
@click.option(
    "-o", "--output-dir", required=True, help="Folder for the outputs (mirrors IN_DIR's layout)."
)
@budget_options
@click.option(
    "--pattern",
    default=None,
    help="Glob of the inputs, relative to IN_DIR (default: every file an importer reads).",
)
@click.option(
    "-f",
    "--format",
    "fmt",
    multiple=True,
    metavar="FMT[,FMT...]",
    help="Mesh format(s) of every input: ply obj stl glb gltf terrain; repeat the option or "
    "list them (ply,glb) to write each [default: ply].",
)
@click.option("--ascii", is_flag=True, help="ASCII PLY / STL instead of binary.")
@click.option("--pictures", is_flag=True, help="Also write each input's PNG picture.")
@click.option(
    "--color-pattern",
    default=None,
    metavar="TEMPLATE",
    help="Each input's colour image (convert's --color), relative to the input's folder: "
    "{stem} is its name without extension, {name} its name (e.g. '{stem}_rgb.png'). "
    "Those images are not inputs.",
)
@click.option(
    "--error-maps",
    is_flag=True,
    help="Also write each input's signed error raster, NAME.error.tif (georeferenced like a "
    "GeoTIFF input).",
)
@click.option(
    "--baselines",
    is_flag=True,
    help="Add to each report the figures of the baseline methods at the same n (as convert).",
)
@click.option(
    "--workers", type=int, default=None, help="Local worker processes [default: the cores]."
)
@click.option(
    "--scheduler",
    default=None,
    metavar="tcp://HOST:PORT",
    help="Run on the workers of this Dask scheduler (they need a shared filesystem).",
)
@click.option("--force", is_flag=True, help="Convert everything again, ignoring the manifest.")
@click.option(
    "--retry-failed", is_flag=True, help="Retry inputs that failed before, though unchanged."
)
@importer_options
@shape_options
@output_options
def batch(
    in_dir,
    output_dir,
    pattern,
    fmt,
    ascii,
    pictures,
    color_pattern,
    error_maps,
    baselines,
    workers,
    scheduler,
    force,
    retry_failed,
    quiet,
    debug,
    **params,
):
    """Convert every input under IN_DIR; one mesh and one JSON report each in OUTPUT_DIR.

    A rerun skips the inputs already converted with unchanged bytes and options (see
    OUTPUT_DIR/surfopt-manifest.json) and converts the rest, also after a crash or kill.
    OUTPUT_DIR/summary.csv and overview.png describe the whole batch. The exit code is non-zero
    when any input failed; each failure is printed with its path.

    \b
    Examples:
      surfopt batch scans/ -o meshes/ -n 2000 --method uniform
      surfopt batch scans/ -o meshes/ --fraction 0.01 --pattern '*.png' --workers 4
      surfopt batch dems/ -o tiles/ -n 5000 -f ply,glb --origin auto --error-maps
      surfopt batch depth/ -o meshes/ -n 2000 --kind range -f obj --color-pattern '{stem}_rgb.png'
      surfopt batch /shared/scans -o /shared/meshes -n 2000 --scheduler tcp://head:8786
    """
    from ..workflows.batch import run_batch

    options = convert_options(params, ascii=ascii, baselines=baselines)
    bar = BatchProgress(quiet)
    result = run_batch(
        in_dir,
        output_dir,
        options,
        fmt=list(fmt) or ["ply"],
        pattern=pattern,
        pictures=pictures,
        color_pattern=color_pattern,
        error_maps=error_maps,
        workers=workers,
        scheduler=scheduler,
        force=force,
        retry_failed=retry_failed,
        progress=bar,
        warn=bar.note,
    )
    if debug:
        for row in result.rows:
            if row.get("traceback"):
                click.echo(row["traceback"], err=True)
    if not quiet:
        if result.removed_parts:
            click.echo(
                f"removed {len(result.removed_parts)} temporary file(s) of an interrupted run",
                err=True,
            )
        click.echo(
            f"{len(result.rows)} inputs: {result.done} converted, {result.unchanged} unchanged, "
            f"{result.failed} failed ({result.seconds:.1f} s); "
            f"see {result.summary_path} and {result.overview_path}",
            err=True,
        )
    return 1 if result.failed else 0


class BatchProgress:
    """One tqdm bar for the batch on stderr (converted, failed, time left); failures are always
    printed, with their path, above the bar."""

    def __init__(self, quiet: bool):
        self.quiet = quiet
        self.bar = None
        self.ok = 0
        self.failed = 0

    def start(self, todo: int, earlier: list) -> None:
        for row in earlier:
            if row["status"] == "failed":
                self.failed += 1
                self._print_failure(row, " (unchanged since the last run; --retry-failed)")
        skipped = len(earlier)
        if self.quiet or todo == 0:
            return
        from tqdm import tqdm

        self.bar = tqdm(
            total=todo,
            desc="batch" + (f" ({skipped} unchanged)" if skipped else ""),
            unit="input",
            file=sys.stderr,
            dynamic_ncols=True,
            mininterval=0.5 if sys.stderr.isatty() else 10.0,
            bar_format="{desc}: {n_fmt}/{total_fmt} |{bar}| {elapsed}<{remaining} {postfix}",
        )
        self._postfix()

    def update(self, row: dict) -> None:
        if row["status"] == "failed":
            self.failed += 1
            self._print_failure(row)
        else:
            self.ok += 1
        if self.bar is not None:
            self.bar.update(1)
            self._postfix()

    def note(self, message: str) -> None:
        if not self.quiet:
            self._write(f"surfopt: note: {message}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def _postfix(self):
        self.bar.set_postfix_str(f"converted {self.ok}, failed {self.failed}", refresh=False)

    def _print_failure(self, row: dict, suffix: str = "") -> None:
        msg = row.get("message", "") or "failed"
        path = row.get("path", row["input"])
        text = msg if msg.startswith(f"{path}:") else f"{path}: {msg}"
        self._write(f"surfopt: failed: {text}{suffix}")

    def _write(self, text: str) -> None:
        if self.bar is not None:
            self.bar.write(text, file=sys.stderr)
        else:
            click.echo(text, err=True)
