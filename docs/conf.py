"""Sphinx configuration of the flexvehicle manual (MyST Markdown, numpydoc API reference).

Build: ``python -m sphinx -W -b html docs docs/_build/html`` (``tests/test_docs.py`` builds it
with warnings as errors). Every ``docs/manual/*.md`` is in the manual (a glob toctree in
``index.md``), so a new page needs no edit here.
"""

import os
import sys
from importlib.metadata import PackageNotFoundError, version as _version

sys.path.insert(0, os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "src")))

project = "flexvehicle"
author = "flexvehicle developers"
copyright = "flexvehicle developers, MIT licence"
try:
    release = _version("flexvehicle")
except PackageNotFoundError:  # building from a checkout that is not installed
    release = "0.1.0"
version = release

extensions = ["myst_parser", "sphinx.ext.autodoc", "numpydoc"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
# the manual cites repository files (`examples/...`) as literals, and the SPEC is a copy of
# /work/shared: a link that does not resolve is an error (-W), so none is left dangling
suppress_warnings = ["myst.header"]

numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks = set()
numpydoc_xref_param_type = False
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "undoc-members": False}
autodoc_mock_imports = ["fmpy", "pythonfmu", "lxml", "matplotlib"]

html_theme = "alabaster"
html_static_path = []
html_title = f"flexvehicle {release}"
