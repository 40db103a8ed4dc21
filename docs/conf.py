"""Sphinx configuration of cyltrack's documentation (``python -m sphinx -W -b html docs OUT``).

The tutorials are MyST notebooks (``tutorials/*.md``), executed on every build by myst-nb, so
their outputs and figures are those of the code beside them. ``CYLTRACK_DOCS_EXECUTE=off`` skips
the execution (a quick look at the prose only).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # document the tree beside this file, installed or not
# the tutorials' kernels are child processes: they import the same tree
os.environ["PYTHONPATH"] = os.pathsep.join(
    [str(ROOT / "src"), *filter(None, os.environ.get("PYTHONPATH", "").split(os.pathsep))])

project = "cyltrack"
author = "the cyltrack authors"
copyright = "2026, the cyltrack authors"  # noqa: A001 - Sphinx's name

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]

exclude_patterns = ["_build", "**/.ipynb_checkpoints", "**/.jupyter_cache"]
suppress_warnings = ["mystnb.unknown_mime_type"]

# MyST: $…$ maths, ::: fences, headings as link targets (page#section) down to level 3
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# the tutorials run on every build (``force``): a tutorial that no longer runs fails the build
nb_execution_mode = os.environ.get("CYLTRACK_DOCS_EXECUTE", "force")
nb_execution_timeout = 600  # s per cell: seconds on a warm numba cache, minutes where one compiles
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_typehints = "description"
autodoc_inherit_docstrings = False  # not gymnasium's docstrings on TrackingEnv's methods
autodoc_mock_imports: list[str] = []
napoleon_google_docstring = False
napoleon_numpy_docstring = False

html_theme = "alabaster"
html_title = "cyltrack"
html_static_path: list[str] = []
autodoc_default_options["ignore-module-all"] = True  # each object once, where it is defined

# The docstrings write |x| for an absolute value or a norm, as in the maths. Outside a grid table
# and an inline literal that is reStructuredText's substitution syntax, so the API pages show
# those bars as U+2223 (∣, one column wide like "|": simple tables keep their alignment).
BAR = "\N{DIVIDES}"


def _is_grid_row(line: str) -> bool:
    s = line.strip()
    return len(s) > 1 and s[0] == s[-1] and s[0] in "|+"


def _docstring_bars(app, what, name, obj, options, lines):  # noqa: ANN001 - Sphinx's hook
    inside = False  # within an inline literal that began on an earlier line
    for i, line in enumerate(lines):
        parts = line.split("``")
        if not _is_grid_row(line):
            for k in range(len(parts)):
                if inside == (k % 2 == 1):  # outside a ``literal``
                    parts[k] = parts[k].replace("|", BAR)
            lines[i] = "``".join(parts)
        if not line.strip():
            inside = False  # an inline literal ends with its paragraph
        elif (len(parts) - 1) % 2:
            inside = not inside


def setup(app):  # noqa: ANN001 - Sphinx's entry point
    app.connect("autodoc-process-docstring", _docstring_bars)
