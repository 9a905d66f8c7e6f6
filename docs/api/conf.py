"""Sphinx configuration of the API reference, built from the package's docstrings.

Build: ``sphinx-build -W -n --keep-going -b html docs/api build/docs`` (``pip install -e ".[dev]"``).
``-W -n`` makes warnings and unresolved cross-references errors, so a broken ``:func:`` in a
docstring fails the build (``.ci/run`` builds it).
"""

import importlib.metadata
import os

os.environ.setdefault("MUJOCO_GL", "egl")  # importing the package must not need a display

project = "ipe-gym"
release = importlib.metadata.version("ipe-gym")
version = release
author = "ipe-gym contributors"

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]

# a package page lists what the package defines, not the names its __init__ re-exports (each is on its
# module's page), so every object is described once and every reference has one target
autodoc_default_options = {"members": True, "undoc-members": True, "show-inheritance": True, "ignore-module-all": True}
# an override without a docstring shows none, not its base class's (Gymnasium's, with references to it)
autodoc_inherit_docstrings = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"  # annotations in the signature; Args sections describe the parameters
autodoc_typehints_format = "short"
napoleon_google_docstring = True
napoleon_numpy_docstring = False


html_theme = "alabaster"
html_title = f"ipe-gym {release} API reference"
exclude_patterns = ["_build"]


# the libraries whose objects the pages name (base classes, docstrings): no intersphinx inventory can be
# fetched here, so references to them stay unlinked text
EXTERNAL = ("numpy", "gymnasium", "torch", "mujoco", "pydantic", "scipy", "matplotlib", "pyarrow",
            "stable_baselines3", "numba", "ray", "minari", "concurrent", "collections", "typing", "pathlib", "argparse")


def _only_our_references(app, domain, node):
    """Nitpicky mode checks the references a docstring writes (``:func:`x```, ``:class:`y```) to
    ipe_gym's own objects: those must resolve. The references Sphinx makes from type annotations (no
    ``refexplicit``; mypy checks the annotations) and those into other libraries are left unlinked."""
    if "refexplicit" not in node or node["reftarget"].split(".")[0] in EXTERNAL:
        return True  # handled: no warning
    return None


def _write_module_pages(app):
    """One page per module of the package, written before the build reads its sources (into
    docs/api/generated/, which git ignores), so a new module gets its page without an edit here. The
    pages name modules by their dotted path for automodule, which imports the module itself: a package
    that re-exports a function under its module's name (ipe_gym.learning.accuracy) cannot hide it."""
    import pkgutil
    from pathlib import Path

    import ipe_gym

    out = Path(app.srcdir) / "generated"
    out.mkdir(exist_ok=True)
    names = ["ipe_gym"] + sorted(m.name for m in pkgutil.walk_packages(ipe_gym.__path__, "ipe_gym.")
                                 if not m.name.rsplit(".", 1)[-1].startswith("_"))
    pages = {f"{name}.rst": f"{name}\n{'=' * len(name)}\n\n.. automodule:: {name}\n" for name in names}
    for stale in out.glob("*.rst"):
        if stale.name not in pages:
            stale.unlink()
    for filename, text in pages.items():
        path = out / filename
        if not path.exists() or path.read_text() != text:  # unchanged pages keep Sphinx's cache valid
            path.write_text(text)


def setup(app):
    app.connect("builder-inited", _write_module_pages)
    app.connect("warn-missing-reference", _only_our_references)
