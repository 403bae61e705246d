"""Sphinx configuration of gyrorod's documentation (``make docs``; warnings are errors).

Pages are MyST Markdown. The demos (``docs/demos/demo_*.py``, jupytext percent scripts) are
converted to Markdown pages when the build starts, without running them: the build never runs a
simulation. The API reference is generated from the docstrings (autosummary, recursive).
"""

from __future__ import annotations

import os
import sys
from importlib.metadata import version as _version
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

DOCS = Path(__file__).resolve().parent
sys.path.insert(0, str(DOCS / "_ext"))

project = "gyrorod"
author = "the gyrorod authors"
copyright = "2026, the gyrorod authors"  # noqa: A001 (Sphinx's name)
release = _version("gyrorod")
version = release

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "sphinxarg.ext",
    "gyrorod_docs",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "api/generated/*.md"]
templates_path = ["_templates"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# API reference: one page per module, its members documented on it
autosummary_generate = True
autodoc_default_options = {"members": True, "member-order": "bysource", "ignore-module-all": True}
autodoc_typehints = "description"
autodoc_class_signature = "separated"
autoclass_content = "class"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False

html_theme = "furo"
html_title = f"gyrorod {release}"
html_static_path = []
html_theme_options = {"source_directory": "docs/", "navigation_with_keys": True}
