"""Sphinx configuration of the surfopt manual (``make docs``: warnings are errors).

Everything the build needs is installed by the ``docs`` extra; nothing is fetched from the
network while it runs (no intersphinx, no remote fonts or scripts).
"""

from __future__ import annotations

import importlib.metadata

project = "surfopt"
author = "the surfopt developers"
release = importlib.metadata.version("surfopt")
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "numpydoc",
    "sphinx_click",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = [
    "_build",
    "paper/README_section.md",
    "paper/*/summary.md",
    "**/node_modules",
]

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

# The API pages document what ``import surfopt`` offers; the docstrings are numpydoc.
autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_default_options = {"members": True, "undoc-members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

html_theme = "pydata_sphinx_theme"
html_title = f"surfopt {release}"
html_static_path: list[str] = []
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "navbar_align": "left",
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_show_sourcelink = False
# Command lines are quoted in help texts: "--report" must not become an en dash.
smartquotes = False


def _escape_globs(app, ctx, lines):
    """Click help shows globs such as ``'*.png'``; in reStructuredText a lone ``*`` opens
    emphasis, so escape the ones inside quotes."""
    import re

    lines[:] = [
        re.sub(r"'([^']*)'", lambda m: "'" + m[1].replace("*", r"\*") + "'", x) for x in lines
    ]


def setup(app):
    app.connect("sphinx-click-process-description", _escape_globs)
    app.connect("sphinx-click-process-options", _escape_globs)
