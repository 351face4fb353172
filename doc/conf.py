"""Sphinx configuration: MyST Markdown pages (as rosdoc2 builds ROS 2 packages' docs) and API
pages from the docstrings (reST, Google-style sections through napoleon).  Built by `make test` with warnings as errors (`make docs` alone)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from clutch_damper_ros import __version__  # noqa: E402

project = "clutch_damper_ros"
author = "the clutch_damper_ros developers"
release = version = __version__
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.mathjax"]
source_suffix = {".md": "markdown"}
exclude_patterns = ["_build", "scripts"]
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath"]
autodoc_member_order = "bysource"
autodoc_typehints = "description"
html_theme = "alabaster"
html_static_path: list[str] = []


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _plain_text_conventions(app, what, name, obj, options, lines) -> None:
    """The docstrings are reST with two plain-text habits: absolute values written |v| (reST reads
    a substitution) and equations as an indented block after a paragraph (reST reads a block quote
    and runs the lines together): escape the bars, and make such a block literal."""
    out: list[str] = []
    literal_above: int | None = None  # the indentation a literal block must exceed, while in one
    for line in lines:
        if literal_above is not None and line.strip() and _indent(line) <= literal_above:
            literal_above = None
        if literal_above is None and line.strip() and out and not out[-1].strip():
            k = max(j for j, l in enumerate(out) if l.strip()) if any(l.strip() for l in out) else None
            if k is not None and _indent(out[k]) < _indent(line) and not out[k].lstrip().startswith(("* ", "- ")):
                if not out[k].rstrip().endswith("::"):
                    out[k] = out[k].rstrip() + " ::"
                literal_above = _indent(out[k])
        elif literal_above is None and line.rstrip().endswith("::"):
            literal_above = _indent(line)
            out.append(line.replace("|", "\\|"))
            continue
        out.append(line if literal_above is not None else line.replace("|", "\\|"))
    lines[:] = out


def setup(app) -> None:
    app.connect("autodoc-process-docstring", _plain_text_conventions)
