"""The application on top of the library: profiles, the workspace, the pipeline for a profile,
the notebook runner and its stamps, the result registry, the report page, the command line and
the explorer's widget app. Nothing in the library imports this package (a layering test).

The names below are imported on first use, so ``handoverlib.workflow.workspace`` (what the
benchmarks and a frame-level script need) loads without the classification stage and torch.
"""
from handoverlib._lazy import lazy_exports

_EXPORTS = {"profiles": ("Profile", "ProfileConfig", "load_profile", "prepare_study"),
            "workspace": ("Workspace", "WorkspaceError")}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
