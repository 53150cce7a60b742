"""The paper's three experiments, EGA against FGA (Huang & Ho §5), with their figures.

:mod:`.experiments` defines and runs them; :mod:`.outputs` writes ``results.json``,
``summary.md``, the figures of :mod:`surfopt.plots.paper` and the README section (its prose is
the template ``readme_section.md`` beside this file).
"""

from __future__ import annotations

from .experiments import (
    DATA,
    EXPERIMENTS,
    METHODS,
    Experiment,
    experiment,
    face_surface,
    function_surface,
    matching_target,
    run,
    run_one,
)
from .outputs import medians, summary_markdown, write_outputs, write_readme_section

__all__ = [
    "DATA",
    "EXPERIMENTS",
    "METHODS",
    "Experiment",
    "experiment",
    "face_surface",
    "function_surface",
    "matching_target",
    "medians",
    "run",
    "run_one",
    "summary_markdown",
    "write_outputs",
    "write_readme_section",
]
