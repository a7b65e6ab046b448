"""Sphinx configuration of the formation-dfd site.

Build: ``python -m sphinx -W --keep-going -b html docs docs/_build/html`` (README, "The
documentation site"). The existing ``docs/*.md`` pages are the user guide, read in place by
myst-parser; the reference pages are written from the code at each build
(``_ext/reference_pages.py``); the gallery runs ``examples/gallery/*.py`` (sphinx-gallery).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

import formation_dfd  # noqa: E402

project = "formation-dfd"
author = "The formation-dfd maintainers"
copyright = "2026, the formation-dfd developers"
release = formation_dfd.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "myst_parser",
    "sphinxarg.ext",
    "sphinx_gallery.gen_gallery",
    "sphinx_design",
    "reference_pages",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
exclude_patterns = ["_build", "gallery/*.ipynb", "gallery/*.py", "gallery/*.zip"]

# Every reference to one of our objects must resolve (nitpicky); the third-party and standard
# types of the signatures are not documented here (the network reaches no inventory), so
# references to them are let through by name.
nitpicky = True
nitpick_ignore_regex = [
    (
        r"py:.*",
        r"(numpy|np|scipy|xarray|xr|pandas|pd|matplotlib|numba|cvxpy|control|pydantic"
        r"|dask|distributed|pyarrow|tomlkit|markdown_it|pathlib|typing|collections|os|io"
        r"|argparse|dataclasses|enum|concurrent|multiprocessing|sqlite3|datetime|signal"
        r"|threading|types|contextlib|subprocess|json|abc|functools)(\..*)?",
    ),
    (
        r"py:.*",
        r"(Path|Any|Callable|Iterable|Iterator|Mapping|Sequence|NDArray|ArrayLike"
        r"|TextIO|Literal|Self|ndarray|optional|callable|default.*|array|array_like|mapping"
        r"|iterable|sequence|path-like|file-like|dict|list|tuple|str|int|float|bool|None"
        r"|bytes|object|type|set|frozenset|complex|Generator|Dataset|DataArray|Figure|Axes"
        r"|string|RendererBase|Legend|annotated_types\..*)",
    ),
    # fragments of the generics in pydantic fields' annotations (list[Annotated[float, Gt(0)]])
    (r"py:class", r"(list|dict|tuple|set|frozenset|type)\[.*|[-+0-9.e]+|.*\]|~typing\..*"),
    # pydantic's and annotated-types' parts of our fields' annotations, and our type aliases
    # (Annotated[float, Gt(0)] named PositiveReal, ...), which autodoc shows by name
    (
        r"py:class",
        r"NoneType|FieldInfo|Field|Ge|Gt|Le|Lt|Strict|AllowInfNan|Artist|PositiveReal"
        r"|NonNegativeReal|FiniteReal|ModelFraction|Fraction|VehicleId|Seed|Pair|Motor"
        r"|ProgressFn|ModelInput|FigureJob|.*\|.*",
    ),
    (r"py:mod", r"tokenize"),
    # module constants: autodoc documents a module's functions and classes, not its data
    (r"py:data", r".*"),
    # our private names (a leading underscore): not part of the reference by design
    (r"py:.*", r"(formation_dfd\.)?([\w.]+\.)?_[A-Za-z]\w*"),
]

# autodoc / autosummary
autosummary_generate = True
autosummary_imported_members = False
# Each object on the page of the module that defines it (a package's re-exports are not
# documented twice), constants without a docstring too (docstrings refer to them)
autodoc_default_options = {
    "members": True,
    "undoc-members": True,
    "show-inheritance": True,
    "ignore-module-all": True,
}
autodoc_member_order = "bysource"
# Signatures without their module's path: the page is the module's, its title says which
# (formation_dfd.simulation.engine.simulate(...) took half the column before the arguments)
add_module_names = False
# The page's table of contents names a method without its class (it is listed under it):
# TelemetryThresholds.block_flight was cut at the window's edge at 1280 px
toc_object_entries_show_parents = "hide"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True
# numpydoc: parameter types are free text ("array, shape (n, 12), m"), not references
numpydoc_xref_param_type = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = False
numpydoc_validation_checks: set[str] = set()

# myst-parser: the user guide's Markdown as written
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

# sphinx-gallery: only the gallery's own folder runs (examples/rotorpy_*.py, a peer
# simulator's scripts, are neither in it nor matched)
sphinx_gallery_conf = {
    "examples_dirs": str(HERE.parent / "examples" / "gallery"),
    "gallery_dirs": "gallery",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"rotorpy|__init__\.py",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": False,
    "only_warn_on_example_error": False,
    "matplotlib_animations": False,
}

# HTML
html_theme = "pydata_sphinx_theme"
html_title = f"formation-dfd {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
}
html_static_path = ["_static"]
html_css_files = ["reference.css"]  # module pages' titles kept inside the column (the file says why)
html_show_sourcelink = False

# linkcheck: internal links only (the network reaches no site but the package registries)
linkcheck_ignore = [r"https?://.*"]
