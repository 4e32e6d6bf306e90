"""The application on top of the library: profiles, the workspace, the pipeline for a profile,
the notebook runner and its stamps, the result registry, the report page, the command line and
the explorer's widget app. Nothing in the library imports this package (a layering test)."""
from handoverlib.workflow.profiles import Profile, ProfileSettings, load_profile, prepare_study
from handoverlib.workflow.workspace import Workspace, WorkspaceError

__all__ = ["Profile", "ProfileSettings", "Workspace", "WorkspaceError", "load_profile", "prepare_study"]
