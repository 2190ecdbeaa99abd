"""Sphinx configuration of the documentation site; `scripts/build_docs.py` builds it (with the
executed example notebooks) and fails on any warning, a broken reference included."""

from __future__ import annotations

import importlib
import sys
from typing import Any

# the package is imported as installed (or from PYTHONPATH), never from the checkout's
# python/ folder, which has no compiled core
import bearingrs

project = "bearingrs"
author = "the bearingrs developers"
release = version = bearingrs.__version__

extensions = ["myst_nb", "sphinx.ext.autodoc", "numpydoc"]

# the paper's LaTeX source and the figures are files, not pages
exclude_patterns = ["paper", "figures", "_build"]
root_doc = "index"

# Markdown (MyST): $...$ math in the notebooks, anchors for the guide's section links
myst_enable_extensions = ["dollarmath"]
myst_heading_anchors = 3

# notebooks are executed before the build (scripts/build_docs.py), by the same code the
# tests use; the site shows exactly the outputs that run produced
nb_execution_mode = "off"
# a warning printed by an example is a defect of the example, not something to publish
nb_output_stderr = "warn"

# the docstrings are NumPy style with Sphinx roles; numpydoc renders parameter types as
# written ("(m, 2) array-like of float") instead of turning every word into a link
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
autodoc_member_order = "bysource"
# signatures give names and defaults; the types are the docstrings' own words (numpy's
# ArrayLike would otherwise be spelled out as the whole union it stands for)
autodoc_typehints = "none"
# the module pages (docs/api/) list inherited members, so that a value's `replace` and a
# model's matrices appear on every class a user holds, but not what Python's own bases
# (exceptions, sequences) give

# every cross-reference must resolve: a role naming something that is not documented is a
# warning, and the build fails on warnings
nitpicky = True
# no inventory of other projects is available offline, so their names are not links
nitpick_ignore_regex = [
    (
        r"py:.*",
        r"(numpy|matplotlib|pandas|xarray|dask|distributed|networkx|control|scipy|concurrent"
        r"|os|pathlib|collections|types|typing|io|tqdm)(\..*)?",
    ),
    (r"py:.*", r"(ArrayLike|NDArray|Figure|Axes|DataFrame|Path|PathLike|Callable|Iterator)"),
]

html_theme = "furo"
html_title = f"bearingrs {release}"
html_static_path: list[str] = []


def _documented_home(app: Any, env: Any, node: Any, contnode: Any) -> Any:
    """Resolves a reference to the page where the object is documented.

    Users write ``bearingrs.Scenario``; docstrings name ``InvalidInput`` inside a module that
    imports it. Each object is documented once, on the page of the public module that
    defines or re-exports it (``bearingrs.scenario.Scenario``), so a reference by any other
    public path is sent there when it names the same object."""
    if node.get("refdomain") != "py":
        return None
    parts = node["reftarget"].split(".")
    found = _lookup(parts, node.get("py:module"))
    if found is None:
        return None
    head, obj, tail = found
    domain = env.get_domain("py")
    for modname in sorted(domain.modules):
        module = sys.modules.get(modname)
        name = f"{modname}.{head}"
        if module is not None and getattr(module, head, None) is obj and name in domain.objects:
            target = ".".join([name, *tail])
            return domain.resolve_xref(
                env, node["refdoc"], app.builder, node["reftype"], target, node, contnode
            )
    return None


def _lookup(parts: list[str], context: str | None) -> tuple[str, Any, list[str]] | None:
    """``(name, object, rest)`` of a dotted reference: the first attribute after the longest
    importable module prefix, or a name in the module the reference is written in."""
    for k in range(len(parts) - 1, 0, -1):
        try:
            module = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        if hasattr(module, parts[k]):
            return parts[k], getattr(module, parts[k]), parts[k + 1 :]
        return None
    module = sys.modules.get(context or "")
    if module is not None and hasattr(module, parts[0]):
        return parts[0], getattr(module, parts[0]), parts[1:]
    return None


def setup(app: Any) -> None:
    app.connect("missing-reference", _documented_home)
