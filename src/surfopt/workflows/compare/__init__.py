"""Our methods against the meshers and decimators users know, at the same n, by one evaluator.

:mod:`.runs` runs and scores the methods, :mod:`.tables` makes the CSV and Markdown,
:mod:`.outputs` writes them with the pictures of :mod:`surfopt.plots.compare`.
"""

from __future__ import annotations

from ...plots.compare import errors_png, meshes_png, sweep_png
from .outputs import output_files, prepare_output_dir, write_outputs
from .runs import (
    COLUMNS,
    DEFAULT_METHODS,
    EXTERNAL,
    REPORT_BASELINES,
    Run,
    baselines_section,
    compare,
    describe,
    parse_fractions,
    parse_methods,
    score_method,
    sweep,
)
from .tables import SCORING_NOTE, csv_text, markdown_report, markdown_table, table_rows

__all__ = [
    "COLUMNS",
    "DEFAULT_METHODS",
    "EXTERNAL",
    "REPORT_BASELINES",
    "Run",
    "SCORING_NOTE",
    "baselines_section",
    "compare",
    "csv_text",
    "describe",
    "errors_png",
    "markdown_report",
    "markdown_table",
    "meshes_png",
    "output_files",
    "parse_fractions",
    "parse_methods",
    "prepare_output_dir",
    "score_method",
    "sweep",
    "sweep_png",
    "table_rows",
    "write_outputs",
]
