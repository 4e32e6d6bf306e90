"""The application on top of the library: profiles, the workspace, the pipeline for a profile,
the notebook runner and its stamps, the result registry, the report page, the command line and
the explorer's widget app. Nothing in the library imports this package (a layering test).

The names below are imported on first use, so ``handoverlib.workflow.workspace`` (what the
benchmarks and a frame-level script need) loads without the classification stage and torch.
"""
import importlib

_EXPORTS = {"Profile": "profiles", "ProfileSettings": "profiles", "load_profile": "profiles",
            "prepare_study": "profiles", "Workspace": "workspace", "WorkspaceError": "workspace"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"handoverlib.workflow.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'handoverlib.workflow' has no attribute {name!r}")
