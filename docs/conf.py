"""Sphinx configuration of the smartbeam documentation.

Build (warnings are errors, as in CI):

    python -m sphinx -W --keep-going -b html docs docs/_build/html
"""
from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import smartbeam  # noqa: E402

project = "smartbeam"
author = "the smartbeam authors"
copyright = "the smartbeam authors"
release = version = smartbeam.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store"]
templates_path = ["_templates"]

# Markdown: MyST, with $...$ off (the pages write formulas as code) and anchors for ## and ### headings,
# so pages can link to sections (`page.md#section`).
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# API reference: autosummary walks the whole smartbeam package (recursive), so modules added or split
# later are picked up without editing these pages. Docstrings are numpydoc-style; napoleon reads them.
autosummary_generate = True
autosummary_imported_members = False
# members defined in each module (not names it imports and re-exports: those are documented where defined)
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_mock_imports = ["libcosimpy"]  # optional (the test extra on Python >= 3.11)
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
nitpicky = False
# prose docstrings cite their sources as numbered notes ([1] ...) without numpydoc's ``[1]_`` references
suppress_warnings = ["ref.footnote"]

# The theme: furo when installed (the docs extra), else Sphinx's own alabaster; neither needs anything else.
html_theme = "furo" if importlib.util.find_spec("furo") else "alabaster"
html_title = f"smartbeam {release}"
html_static_path: list[str] = []

# Module pages: each module's docstring, then its public members in full (autodoc), then its submodules
# (autosummary, recursive). No per-function summary tables: a summary cut at its first full stop can
# split a docstring's inline markup.
