"""Sphinx configuration of usdprobe's docs: the Markdown pages of this folder (MyST) and the API
reference from the docstrings (autodoc, through ``_ext/usdprobe_api.py``).

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (``-W``: every
warning is an error, broken internal links and anchors included); ``tests/test_docs.py`` does.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import usdprobe  # noqa: E402  (first: it registers the schemas before anything opens a stage)

project = "usdprobe"
author = "the usdprobe authors"
release = version = usdprobe.__version__
copyright = "the usdprobe authors"

extensions = ["myst_parser", "sphinx.ext.autodoc", "usdprobe_api"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "images", "_ext"]

# Headings get GitHub's anchors (``#the-codes``), so that one link works on GitHub and here.
myst_heading_anchors = 4
myst_enable_extensions = ["colon_fence"]

# Docstrings are reST; `single backticks` name Python objects (links where they resolve).
default_role = "py:obj"
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
add_module_names = False
python_display_short_literal_types = True

html_theme = "furo"
html_title = f"usdprobe {release}"
html_static_path: list[str] = []
# Pygments has no lexer for USD's text format: show it as plain text.
highlight_language = "text"
suppress_warnings: list[str] = []


def setup(app):
    from pygments.lexers.special import TextLexer
    from sphinx.highlighting import lexers

    lexers["usda"] = TextLexer()
