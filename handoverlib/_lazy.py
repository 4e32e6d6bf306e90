"""Package exports imported on first use.

A stage package names what it exports, module by module; :func:`lazy_exports` gives it the
module ``__getattr__`` (PEP 562) that imports a name's submodule when the name is first read.
Importing one light submodule (a settings dataclass, a constant) then does not load the whole
stage: a notebook's kernel or a command that only reads a profile starts without PyTorch or
scikit-learn.
"""
from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping, Sequence


def lazy_exports(package: str, exports: Mapping[str, Sequence[str]]
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """The ``__getattr__``, ``__dir__`` and ``__all__`` of ``package`` exporting ``exports``
    (submodule -> names); ``__dir__`` lists the exports too, so a notebook's tab completion
    offers them before their first use."""
    module_of = {name: module for module, names in exports.items() for name in names}

    def __getattr__(name: str):
        if name in module_of:
            return getattr(importlib.import_module(f"{package}.{module_of[name]}"), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(module_of))

    return __getattr__, __dir__, sorted(module_of)
