"""The cluster explorer as a web page of its own: notebook 05 served by Voilà (``make explore``).

``handover explore --profile NAME [--port 8866]`` validates the profile, writes the page's
notebook (:func:`write_page`: ``notebooks/05_explore_clusters.py`` converted by jupytext to
``reports/explore/<profile>/05_explore_clusters.ipynb``, its ``profile`` parameter injected by
papermill as the runner injects it, its cells tagged ``report-only`` left out) and serves it with
Voilà (:func:`voila_command`): the analyst sees the text and the widgets, never the code, and every
visit runs the notebook in a kernel of its own, started in the page's folder (the workspace is
found from there, or from ``$HANDOVER_WORKSPACE``, which the server passes on).

The page's front end is Voilà's, built on JupyterLab 4.2 modules; it loads only the extensions the
explorer's widgets need (:data:`PAGE_EXTENSIONS`), not every one installed for JupyterLab, and it
is drawn with the ``handover`` template (:data:`TEMPLATE_ROOT`), Voilà's own without the links to a
CDN, so the page needs nothing from outside the machine.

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
#: The tag of the notebook's cells that save what the report needs and that the page leaves out.
REPORT_ONLY = "report-only"
#: The page's Voilà template: ``<TEMPLATE_ROOT>/voila/templates/handover``, found through
#: ``$JUPYTER_PATH`` (:func:`server_environment`).
TEMPLATE = "handover"
TEMPLATE_ROOT = Path(__file__).resolve().parent / "jupyter"
#: The front-end extensions the page loads: ipywidgets' manager (its modules), Voilà's widget
#: manager and anywidget's (the scatter's FigureWidget). Voilà otherwise loads every installed
#: JupyterLab extension, and jupytext's fails there (#RUNTIME-012: no ``@jupyterlab/docmanager``
#: in Voilà's front end), a SEVERE console error.
PAGE_EXTENSIONS = ("@jupyter-widgets/jupyterlab-manager", "@voila-dashboards/widgets-manager8", "anywidget")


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
    BusyError
        Another run is writing the page (one at a time, :func:`~handoverlib.files.output_lock`).
    """
    import papermill

    from handoverlib.files import LOCK_NAME, output_lock
    from handoverlib.workflow.runner import read_notebook

    workspace = workspace or Workspace.find()
    loaded = load_profile(profile, workspace, overrides=overrides)
    reports_dir = Path(reports_dir) if reports_dir is not None else workspace.reports / "explore"
    page = reports_dir.resolve() / loaded.name / Path(EXPLORER_NOTEBOOK).with_suffix(".ipynb").name
    named = loaded.path.parent.resolve() == workspace.params.resolve()
    parameters = {"profile": loaded.name if named else str(loaded.path.resolve()),
                  "reports_dir": str(reports_dir.resolve())}
    if overrides:
        parameters["overrides"] = overrides
    notebook = read_notebook(workspace.notebooks / EXPLORER_NOTEBOOK)
    notebook.cells = [c for c in notebook.cells if REPORT_ONLY not in c.metadata.get("tags", [])]
    notebook.metadata["title"] = "Cluster explorer"         # the browser tab's
    with output_lock(page.parent / LOCK_NAME, f"the explorer page of profile {loaded.name!r} ({page.parent})"):
        papermill.execute_notebook(notebook, str(page),
                                   parameters=parameters, prepare_only=True, kernel_name="python3",
                                   progress_bar=False)
    return page


def voila_command(page: str | Path, port: int = DEFAULT_PORT, ip: str = "localhost",
                  port_retries: int | None = None) -> list[str]:
    """The Voilà command serving ``page`` on ``ip:port`` without opening a browser, with the
    ``handover`` template and only :data:`PAGE_EXTENSIONS` (tracebacks shown on the page: the
    analyst sees why a choice failed). ``port_retries=0``: fail when the port is taken instead of
    trying the next ones. Run it with :func:`server_environment`, which finds the template."""
    voila = Path(sys.executable).with_name("voila")
    cmd = [str(voila)] if voila.is_file() else [sys.executable, "-m", "voila"]
    cmd += [str(page), f"--port={port}", "--no-browser", f"--Voila.ip={ip}", "--show_tracebacks=True",
            f"--template={TEMPLATE}", *(f"--VoilaConfiguration.extension_allowlist={name}" for name in PAGE_EXTENSIONS)]
    if port_retries is not None:
        cmd.append(f"--Voila.port_retries={port_retries}")
    return cmd


def server_environment(workspace: Workspace) -> dict[str, str]:
    """The server's environment: the kernels find the workspace wherever the page lies, and Voilà
    finds the page's template (:data:`TEMPLATE_ROOT` first on ``$JUPYTER_PATH``)."""
    jupyter_path = os.pathsep.join(p for p in (str(TEMPLATE_ROOT), os.environ.get("JUPYTER_PATH")) if p)
    return {**os.environ, "HANDOVER_WORKSPACE": str(workspace.root), "JUPYTER_PATH": jupyter_path}


def serve(page: str | Path, workspace: Workspace, port: int = DEFAULT_PORT, ip: str = "localhost"):
    """Become the Voilà server of ``page`` (this process is replaced: Ctrl-C and signals reach Voilà,
    which shuts its kernels down; the exit status is Voilà's)."""
    cmd = voila_command(page, port, ip)
    os.execve(cmd[0], cmd, server_environment(workspace))
