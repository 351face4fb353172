"""Sphinx configuration: MyST Markdown pages (as rosdoc2 builds ROS 2 packages' docs) and API
pages from the docstrings.  Built by `make test` with warnings as errors (`make docs` alone)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from clutch_damper_ros import __version__  # noqa: E402

project = "clutch_damper_ros"
author = "the clutch_damper_ros developers"
release = version = __version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "scripts"]
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
html_theme = "alabaster"
html_static_path: list[str] = []


def _verbatim(app, what, name, obj, options, lines) -> None:
    """The docstrings are plain text (|v|, N_i, equations in ASCII), not reST: shown as written."""
    if lines:
        lines[:] = ["::", ""] + ["   " + line for line in lines] + [""]


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _verbatim)
