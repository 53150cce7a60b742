"""The comparison as tables: CSV rows, the Markdown table and ``compare.md``."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from ...grid import GridSurface
from .runs import COLUMNS, Run  # noqa: F401  (Run: for the type in docstrings)


def table_rows(runs) -> list[dict]:
    """Rows of :data:`COLUMNS`, with ``sse_vs_best`` = SSE / the best SSE among the runs."""
    rows = [r.row() for r in runs]
    best = min((r["sse"] for r in rows if r["sse"] is not None), default=None)
    for r in rows:
        if r["sse"] is not None and best is not None:
            r["sse_vs_best"] = (r["sse"] / best) if best > 0 else (1.0 if r["sse"] == 0 else None)
    return rows


def csv_text(rows, columns=COLUMNS) -> str:
    """CSV of table rows (empty cells where not measured; full precision)."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in columns})
    return buf.getvalue()


def _fmt(v, kind="g"):
    if v is None:
        return "–"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if kind == "s":
        return f"{v:.2f}"
    if kind == "r":
        return f"{v:.3f}"
    return f"{v:.4g}"


def markdown_table(rows) -> str:
    """The Markdown table: one line per method, skipped and failed methods included."""
    head = (
        "| method | SSE | SSE of gaps | RMSE | max error | vertices | gaps | folds | overlaps "
        "| seconds | SSE / best |"
    )
    lines = [head, "|" + "---|" * 11]
    for r in rows:
        if r["status"] != "ok":
            lines.append(f"| {r['method']} | {r['status']} |" + " |" * 9)
            continue
        secs = _fmt(r["seconds"], "s")
        if r.get("calibration_seconds") is not None:
            secs += f" (+{r['calibration_seconds'] - r['seconds']:.1f} calibration)"
        lines.append(
            f"| {r['method']} | {_fmt(r['sse'])} | {_fmt(r['gap_sse'])} | {_fmt(r['rmse'])} | "
            f"{_fmt(r['max_error'])} | "
            f"{r['vertices']} | {r['gaps']} | {r['folds']} | {r['overlaps']} | {secs} | "
            f"{_fmt(r['sse_vs_best'], 'r')} |"
        )
    if any(r.get("surface_rms") is not None for r in rows):
        lines += ["", "Distance from the scan's points to each mesh (scan units):", "",
                  "| method | mean | RMS | max |", "|---|---|---|---|"]  # fmt: skip
        for r in rows:
            if r.get("surface_rms") is not None:
                lines.append(
                    f"| {r['method']} | {_fmt(r['surface_mean'])} | {_fmt(r['surface_rms'])} | "
                    f"{_fmt(r['surface_max'])} |"
                )
    return "\n".join(lines) + "\n"


#: How every method is scored, for ``compare.md`` (the prose lives in ``scoring_note.md``).
SCORING_NOTE = (Path(__file__).parent / "scoring_note.md").read_text(encoding="utf-8").rstrip("\n")


def markdown_report(
    surface: GridSurface,
    runs,
    *,
    input_name: str = "",
    command: str | None = None,
    settings: dict | None = None,
    pictures=(),
) -> str:
    """``compare.md``: what was compared, the table, notes on skipped methods, the pictures."""
    rows = table_rows(runs)
    n = runs[0].n_requested if runs else 0
    H, W = surface.shape
    out = [f"# surfopt compare: {input_name or 'surface'}", ""]
    out.append(
        f"{H}×{W} grid, {surface.n_valid} valid points, n = {n} vertices "
        f"({100.0 * n / surface.n_valid:.2g} % of the valid points)."
    )
    if settings:
        out.append("Settings: " + ", ".join(f"{k} = {v}" for k, v in settings.items()) + ".")
    if command:
        out += ["", "```", command, "```"]
    out += ["", markdown_table(rows)]
    notes = [f"- **{r.method}** ({r.status}): {r.message}" for r in runs if r.message]
    if notes:
        out += ["Notes:", *notes, ""]
    out += [SCORING_NOTE, ""]
    for p in pictures:
        out.append(f"![{Path(p).stem}]({Path(p).name})")
    return "\n".join(out).rstrip() + "\n"
