"""Sphinx configuration of the sb3_trmrl docs (``make docs``: warnings are errors)."""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

project = "sb3_trmrl"
author = "sb3_trmrl developers"
copyright = "2026, sb3_trmrl developers"
release = (ROOT / "sb3_trmrl" / "version.txt").read_text().strip()
extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon", "sphinx.ext.viewcode"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
myst_enable_extensions = ["colon_fence"]
myst_heading_anchors = 3
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": True}
# the extras' modules are imported by autodoc; the docs build needs them installed (make docs installs [all])
nitpicky = False
suppress_warnings = ["myst.xref_missing", "myst.header"]
exclude_patterns = ["_build"]
html_theme = "sphinx_rtd_theme"
autodoc_inherit_docstrings = False  # gymnasium's Google-style docstrings are not ours
