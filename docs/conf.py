"""Sphinx configuration of the riimpii documentation site.

Build (from the repository root, warnings are errors)::

    sphinx-build -W -b html docs docs/_build/html

Every tutorial is a MyST-Markdown notebook executed by myst-nb during the build, so its
numbers and figures are what the code computes today. ``RIIMPII_DOCS_BUDGET=tiny`` makes
the tutorials use tiny search budgets (CI: seconds); the default, ``full``, uses the
realistic settings of the published site.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import riimpii

sys.path.insert(0, str(Path(__file__).parent / "_ext"))

project = "riimpii"
author = "riimpii developers"
copyright = "riimpii developers, BSD-3-Clause"
release = riimpii.__version__
version = release

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
    "backend_pages",
    "mathml_math",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb"}
exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints", "README.md"]
templates_path = ["_templates"]

# -- MyST and notebooks ---------------------------------------------------------------
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist", "substitution"]
myst_heading_anchors = 3
nb_execution_mode = "force"
"""Run every notebook on every build: a tutorial cannot show stale output."""
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_execution_timeout = 600
nb_merge_streams = True
BUDGET = os.environ.get("RIIMPII_DOCS_BUDGET", "full")
if BUDGET not in ("tiny", "full"):
    raise ValueError(f"RIIMPII_DOCS_BUDGET: must be 'tiny' or 'full', got {BUDGET!r}")
myst_substitutions = {"budget": BUDGET}

# -- math: MathML at build time (no script, works offline) ----------------------------
html_math_renderer = "mathml"

# -- API reference ---------------------------------------------------------------------
autosummary_generate = True
autosummary_ignore_module_all = False
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
autodoc_default_options = {"show-inheritance": True}
# napoleon reads the numpy-style docstrings; it is part of Sphinx, so the docs need no
# extra package, and it accepts the docstrings as written (numpydoc's stricter
# validation belongs in a linter, not in the site build).
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_preprocess_types = True

# -- HTML ----------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"riimpii {release}"
html_favicon = "_static/riimpii-icon.svg"
html_logo = "_static/riimpii-icon.svg"
html_static_path = ["_static"]
html_css_files = ["riimpii.css"]
html_show_sourcelink = False
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 6,
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_context = {"default_mode": "light"}

