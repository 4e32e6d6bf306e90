"""Run the notebooks of ``notebooks/`` headless with papermill, parameters from a profile.

``handover figures --profile NAME`` (what ``make figures`` calls) executes every notebook in
name order into ``reports/<profile>/``, each writing its figures and tables under
``reports/<profile>/<section>/`` (the notebook's stem without its number), and stops at the first failing notebook, naming it and
the cell.
"""
from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

from .errors import HandoverError
from .params import REPO_ROOT, load_profile, resolve_study_dir, synth_config

log = logging.getLogger(__name__)

NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
REPORTS_DIR = REPO_ROOT / "reports"


class NotebookFailed(HandoverError):
    """A notebook raised while executing; the message names the notebook and the cell."""


@dataclass(frozen=True)
class NotebookRun:
    notebook: Path
    output: Path
    seconds: float


def notebook_parameters(profile: str, params: dict, out_dir: Path, notebook: Path) -> dict:
    """What papermill injects: the profile's keys, its name, its resolved study folder and the
    notebook's output folder."""
    return {**params, "profile": profile, "study_dir": str(resolve_study_dir(params, profile)),
            "output_dir": str(out_dir / section_name(notebook))}


def section_name(notebook: Path) -> str:
    """A notebook's output folder: its stem without the order prefix (``02_clustering`` -> ``clustering``)."""
    head, _, rest = notebook.stem.partition("_")
    return rest if head.isdigit() and rest else notebook.stem


def run_notebooks(profile: str, notebooks_dir: Path = NOTEBOOKS_DIR,
                  reports_dir: Path = REPORTS_DIR) -> list[NotebookRun]:
    """Execute every ``*.ipynb`` of ``notebooks_dir`` in name order for ``profile``.

    Raises
    ------
    ProfileError
        The profile is broken (checked before any notebook runs).
    NotebookFailed
        A notebook raised; executed notebooks up to it are kept.
    """
    import papermill

    params = load_profile(profile)
    if params.get("study_dir") is None and "study" in params:
        from .synth.study import ensure_study
        ensure_study(synth_config(params), resolve_study_dir(params, profile), name=f"synthetic-{profile}")
    out_dir = reports_dir / profile
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = []
    for notebook in sorted(notebooks_dir.glob("*.ipynb")):
        output = out_dir / notebook.name
        start = time.perf_counter()
        log.info("running %s", notebook.name)
        try:
            papermill.execute_notebook(
                str(notebook), str(output), kernel_name="python3", progress_bar=False,
                parameters=notebook_parameters(profile, params, out_dir, notebook), cwd=str(REPO_ROOT))
        except papermill.PapermillExecutionError as exc:
            raise NotebookFailed(f"{notebook.name}, cell {exc.exec_count}: {exc.ename}: {exc.evalue} "
                                 f"(executed notebook kept at {output})") from exc
        runs.append(NotebookRun(notebook, output, time.perf_counter() - start))
        print(f"{notebook.name:40s} {runs[-1].seconds:7.1f} s")
    print(f"{'total':40s} {sum(r.seconds for r in runs):7.1f} s -> {out_dir}")
    return runs
