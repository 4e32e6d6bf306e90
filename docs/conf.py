"""Sphinx configuration of handoverlib's documentation site (``make docs``).

Sphinx with numpydoc and the PyData theme, the scientific-Python convention (NumPy, SciPy,
scikit-learn, scikit-image build theirs so); pages in MyST Markdown, the executed notebooks of the
ci profile rendered by myst-nb without running them again. The API pages are written at build
time from each subpackage's public names (its ``__all__``), so a new export appears by itself.
"""
from __future__ import annotations

import importlib
from pathlib import Path

import handoverlib

DOCS = Path(__file__).resolve().parent
API = DOCS / "api"

project = "handoverlib"
author = "the handoverlib team"
copyright = "2026, the handoverlib team"
version = release = handoverlib.__version__

extensions = [
    "myst_nb",                      # Markdown pages (MyST) and executed notebooks
    "numpydoc",                     # the package's docstring format
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.viewcode",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}   # .rst first: autosummary writes its stubs so
exclude_patterns = ["_build", "**.ipynb_checkpoints", "api/generated/*.rst.tmp"]
myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3
nb_execution_mode = "off"           # the notebooks are those `make figures PROFILE=ci` executed
nb_merge_streams = True

autosummary_generate = True
templates_path = ["_templates"]          # a class page: its docstring and its own members, not str's
autodoc_typehints = "none"          # numpydoc's Parameters sections say the types
autodoc_default_options = {"members": False}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "pydata_sphinx_theme"
html_title = "handoverlib"
html_static_path: list[str] = []
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2, "icon_links": []}
html_show_sourcelink = False

#: The documented packages and top-level modules, in the layers' order (lowest first).
PACKAGES = ["frames", "study", "rgbd", "clustering", "classification", "transfer", "synth", "workflow"]
MODULES = ["errors", "config", "imageio", "files", "plots", "engine", "thesis"]


def _public_names(module) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n, v in vars(module).items() if not n.startswith("_")
                 and getattr(v, "__module__", None) == module.__name__ and callable(v)]
    return sorted(names)


def _qualified(package: str, name: str) -> str:
    """``<module>.<name>`` relative to ``handoverlib.<package>``: where the name is defined (its
    page's address)."""
    value = getattr(importlib.import_module(f"handoverlib.{package}"), name)
    module = getattr(value, "__module__", None) or ""
    prefix = f"handoverlib.{package}."
    return f"{module[len(prefix):]}.{name}" if module.startswith(prefix) else name


def _page(title: str, module: str, names: list[str]) -> str:
    lines = [title, "=" * len(title), "", f".. automodule:: {module}", "   :no-members:", ""]
    if names:
        lines += [".. autosummary::", "   :toctree: generated", "   :nosignatures:", ""]
        lines += [f"   {name}" for name in names]
    return "\n".join(lines) + "\n"


def write_api_pages() -> None:
    """``api/<name>.rst`` for every package and module: its docstring and every public name."""
    API.mkdir(exist_ok=True)
    pages = []
    for package in PACKAGES:
        module = importlib.import_module(f"handoverlib.{package}")
        names = [_qualified(package, n) for n in _public_names(module)]
        (API / f"{package}.rst").write_text(_page(f"handoverlib.{package}", module.__name__, names))
        pages.append(package)
    for name in MODULES:
        module = importlib.import_module(f"handoverlib.{name}")
        names = _public_names(module)
        (API / f"{name}.rst").write_text(_page(f"handoverlib.{name}", module.__name__, names))
        pages.append(name)
    index = ["API reference", "=============", "",
             "Every public name of each subpackage (its ``__all__``) and of the shared modules, in the",
             "layers' order (:doc:`../design`).", "", ".. toctree::", "   :maxdepth: 1", ""]
    (API / "index.rst").write_text("\n".join(index + [f"   {p}" for p in pages]) + "\n")


write_api_pages()          # before autosummary reads them (its own builder-inited handler runs first)
