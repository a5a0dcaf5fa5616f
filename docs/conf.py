"""Sphinx configuration: the steerfeel documentation and API reference.

Build (warnings are errors, as in .ci/run)::

    python -m sphinx -W --keep-going -b html docs OUTDIR

The pages are the Markdown files of docs/ (through myst-parser); the API
reference (docs/api/) is generated from the numpydoc docstrings by autosummary,
one page per room, the way python-control and pvlib publish theirs.
"""

import inspect
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # document the checkout, installed or not
os.environ.setdefault("MPLBACKEND", "Agg")  # importing steerfeel.plots must not open a window

import steerfeel  # noqa: E402

project = "steerfeel"
author = "steerfeel contributors"
copyright = "steerfeel contributors, BSD-3-Clause"
release = version = getattr(steerfeel, "__version__", "0.1.0")

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
root_doc = "index"
templates_path = ["_templates"]
# docs/fit.toml is a settings file (linked from README), not a page; _build is a local build directory
exclude_patterns = ["_build", "fit.toml", "Thumbs.db", ".DS_Store"]

# -- autodoc / autosummary -------------------------------------------------
autosummary_generate = True  # write docs/api/generated/*.rst (not committed; .gitignore)
autosummary_ignore_module_all = False  # a module's public API is its __all__
autosummary_imported_members = False  # a package page lists its modules, not its re-exports
autodoc_default_options = {"show-inheritance": True}
autodoc_typehints = "none"  # the types are in the numpydoc Parameters sections
autodoc_member_order = "bysource"

# -- numpydoc ----------------------------------------------------------------
numpydoc_show_class_members = False  # the class template documents members itself
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False  # types are prose ("float [s]"), not references to resolve
numpydoc_validation_checks = set()  # numpydoc's style checks are not (yet) gating

# -- MyST (the docs/*.md pages) ------------------------------------------------
myst_enable_extensions = ["dollarmath", "colon_fence"]
myst_heading_anchors = 3  # README and the pages link to "page.md#section" anchors

# -- no internet: no intersphinx ---------------------------------------------
intersphinx_mapping = {}

# -- warnings ----------------------------------------------------------------
# Each suppression is named and justified; everything else is an error under -W.
suppress_warnings = [
    # A module docstring's References section is the bibliography of the whole module: its
    # entries are cited by the functions and classes below ("eq. (4) of [1]_"), not by the module
    # docstring itself, and docutils checks citations per docstring.
    "ref.citation",
]


# -- module-level references ---------------------------------------------------
# The house style (docs: STYLE.md) cites numbered references defined once, in the module
# docstring's References section; numpydoc resolves citations per docstring. This hook, run
# before numpydoc, copies the cited entries of the module's References into each docstring that
# cites them without defining them, and unlinks the citations of the first paragraph (autosummary
# shows it alone in its tables, without the References).
_CITE = re.compile(r"\[(\w+)\]_")
_DEFINE = re.compile(r"^\s*\.\. \[(\w+)\]")


def _module_references(module_name):
    """The ``.. [n]`` entries of a module docstring's References section, by label."""
    module = sys.modules.get(module_name)
    lines = inspect.cleandoc(getattr(module, "__doc__", None) or "").splitlines()
    refs, label, inside = {}, None, False
    for i, line in enumerate(lines):
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if nxt.strip() and set(nxt.strip()) == {"-"} and line.strip():
            inside, label = line.strip() == "References", None
            continue
        if not inside or (line.strip() and set(line.strip()) == {"-"}):
            continue
        m = _DEFINE.match(line)
        if m:
            label = m.group(1)
            refs[label] = [line]
        elif label is not None and (not line.strip() or line.startswith(" ")):
            refs[label].append(line)
        else:
            label = None
    return refs


def _defining_module(name):
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        if ".".join(parts[:k]) in sys.modules:
            return ".".join(parts[:k])
    return None


def _add_module_references(app, what, name, obj, options, lines):
    if what == "module":
        return
    defined = {m.group(1) for line in lines if (m := _DEFINE.match(line))}
    cited = [c for line in lines for c in _CITE.findall(line) if c not in defined]
    if not cited:
        return
    refs = _module_references(_defining_module(name) or "")
    # the first paragraph (the autosummary line): plain "[1]" text
    for i, line in enumerate(lines):
        if not line.strip():
            break
        lines[i] = _CITE.sub(lambda m: f"[{m.group(1)}]" if m.group(1) not in defined else m.group(0), line)
    entries = [refs[c] for c in dict.fromkeys(cited) if c in refs]
    if not entries:
        return
    while lines and not lines[-1].strip():
        lines.pop()
    lines.extend(["", "References", "----------"] + [e for entry in entries for e in entry] + [""])


# -- HTML --------------------------------------------------------------------
html_theme = "alabaster"
html_title = "steerfeel"
html_static_path = []


def setup(app):
    app.connect("autodoc-process-docstring", _add_module_references, priority=400)  # numpydoc: 500
