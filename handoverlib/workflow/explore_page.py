"""The cluster explorer as a web page of its own: notebook 05 served by Voilà (``make explore``).

``handover explore --profile NAME [--port 8866]`` validates the profile, writes the page's
notebook (:func:`write_page`: ``notebooks/05_explore_clusters.py`` converted by jupytext to
``reports/explore/<profile>/05_explore_clusters.ipynb``, its ``profile`` parameter injected by
papermill as the runner injects it) and serves it with Voilà (:func:`voila_command`): the analyst
sees the text and the widgets, never the code, and every visit runs the notebook in a kernel of
its own, started in the page's folder (the workspace is found from there, or from
``$HANDOVER_WORKSPACE``, which the server passes on).

Why a converted copy rather than the ``.py`` itself: Voilà as a program (``voila FILE``) reads
files with its own contents manager, so jupytext's ``TextFileContentsManager`` given as
``--ServerApp.contents_manager_class`` is not used (the ``.py`` is answered as a plain file), and
with ``--VoilaConfiguration.extension_language_mapping`` a ``.py`` runs as one script cell whose
widgets are never displayed. (Voilà as a Jupyter server extension does open it through jupytext's
manager, under ``/voila/render/``, but then no parameter can be injected.)
"""
from __future__ import annotations

import os
import sys
from pathlib import Path

from handoverlib.workflow.profiles import load_profile
from handoverlib.workflow.workspace import Workspace

#: The notebook the page shows.
EXPLORER_NOTEBOOK = "05_explore_clusters.py"
#: Voilà's usual port.
DEFAULT_PORT = 8866


def write_page(profile: str | Path, workspace: Workspace | None = None, reports_dir: str | Path | None = None,
               overrides: dict | None = None) -> Path:
    """Write the explorer's page notebook for ``profile``; returns its path.

    Parameters
    ----------
    profile : str or Path
        A name in ``params/`` or a YAML file (validated here, before any server starts).
    workspace : Workspace, optional
        Default: found from the working directory.
    reports_dir : str or Path, optional
        Where the page goes: ``<reports_dir>/<profile>/05_explore_clusters.ipynb``; also the
        notebook's ``reports_dir`` (what it saves lands beside the page). Default: the
        workspace's ``reports/explore``.
    overrides : dict, optional
        Values over the profile's (the notebook's ``overrides`` parameter).

    Raises
    ------
    ProfileError
        The profile is broken.
    """
    import papermill

    from handoverlib.workflow.runner import read_notebook

    workspace = workspace or Workspace.find()
    loaded = load_profile(profile, workspace, overrides=overrides)
    reports_dir = Path(reports_dir) if reports_dir is not None else workspace.reports / "explore"
    page = reports_dir.resolve() / loaded.name / Path(EXPLORER_NOTEBOOK).with_suffix(".ipynb").name
    page.parent.mkdir(parents=True, exist_ok=True)
    named = loaded.path.parent.resolve() == workspace.params.resolve()
    parameters = {"profile": loaded.name if named else str(loaded.path.resolve()),
                  "reports_dir": str(reports_dir.resolve())}
    if overrides:
        parameters["overrides"] = overrides
    papermill.execute_notebook(read_notebook(workspace.notebooks / EXPLORER_NOTEBOOK), str(page),
                               parameters=parameters, prepare_only=True, kernel_name="python3",
                               progress_bar=False)
    return page


def voila_command(page: str | Path, port: int = DEFAULT_PORT, ip: str = "localhost",
                  port_retries: int | None = None) -> list[str]:
    """The Voilà command serving ``page`` on ``ip:port`` without opening a browser (tracebacks shown
    on the page: the analyst sees why a choice failed). ``port_retries=0``: fail when the port is
    taken instead of trying the next ones."""
    voila = Path(sys.executable).with_name("voila")
    cmd = [str(voila)] if voila.is_file() else [sys.executable, "-m", "voila"]
    cmd += [str(page), f"--port={port}", "--no-browser", f"--Voila.ip={ip}", "--show_tracebacks=True"]
    if port_retries is not None:
        cmd.append(f"--Voila.port_retries={port_retries}")
    return cmd


def server_environment(workspace: Workspace) -> dict[str, str]:
    """The server's environment: the kernels find the workspace wherever the page lies."""
    return {**os.environ, "HANDOVER_WORKSPACE": str(workspace.root)}


def serve(page: str | Path, workspace: Workspace, port: int = DEFAULT_PORT, ip: str = "localhost"):
    """Become the Voilà server of ``page`` (this process is replaced: Ctrl-C and signals reach Voilà,
    which shuts its kernels down; the exit status is Voilà's)."""
    cmd = voila_command(page, port, ip)
    os.execve(cmd[0], cmd, server_environment(workspace))
