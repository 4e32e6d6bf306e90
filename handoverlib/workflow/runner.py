"""Run the notebooks of ``notebooks/`` headless with papermill, parameters from a profile.

``handover figures --profile NAME`` (what ``make figures`` calls):

1. loads and validates the profile (a broken one stops here, before any notebook, naming the key);
2. makes its study ready (generates the twin, assembles the thesis-assets study);
3. executes every notebook in name order into ``reports/<profile>/``, each writing its figures and
   tables under ``reports/<profile>/<section>/`` (the notebook's stem without its number). A
   notebook whose inputs are unchanged since its last successful run is skipped: its stamp
   (``reports/<profile>/.stamps/<notebook>.json``) holds a hash of the notebook, the profile
   values it reads, the study's files (links followed), the folders the profile names, the thesis
   assets and the library's source, and the files the run produced (all must still be there).
   A notebook that runs starts from an empty section folder. The first failing notebook stops
   the run, naming the notebook and the cell;
4. writes ``comparison.csv`` (every number the thesis reports, ours and the difference) and
   ``index.html`` (every figure and table in thesis order), and a screenshot of the page when a
   Chromium is installed.
"""
from __future__ import annotations

import hashlib
import json
import logging
import os
import re
import shutil
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from handoverlib import __version__
from handoverlib.errors import HandoverError
from handoverlib.workflow.profiles import REPO_ROOT, load_profile, prepare_study, twin_dir

log = logging.getLogger(__name__)

NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
REPORTS_DIR = REPO_ROOT / "reports"
PACKAGE_DIR = Path(__file__).resolve().parent


class NotebookFailed(HandoverError):
    """A notebook raised while executing; the message names the notebook and the cell."""


@dataclass(frozen=True)
class NotebookRun:
    notebook: Path
    output: Path
    seconds: float
    skipped: bool = False
    applies: bool = True


def section_name(notebook: Path) -> str:
    """A notebook's output folder: its stem without the order prefix (``02_clustering`` -> ``clustering``)."""
    head, _, rest = notebook.stem.partition("_")
    return rest if head.isdigit() and rest else notebook.stem


def notebook_parameters(profile: str, params: dict, out_dir: Path, notebook: Path, study_dir: Path) -> dict:
    """What papermill injects: the profile's keys, its name, its study folder, the twin's folder
    (None when the profile has no twin) and the notebook's output folder."""
    twin = twin_dir(profile)
    return {**params, "profile": profile, "study_dir": str(study_dir),
            "twin_dir": str(twin) if (twin / "study.yaml").is_file() and "study" in params else None,
            "output_dir": str(out_dir / section_name(notebook))}


# ----------------------------------------------------------------------------- stamps
def parameters_read(notebook: Path, names: set[str]) -> set[str]:
    """The injected parameters a notebook's code refers to (its ``parameters`` cell excluded)."""
    cells = json.loads(notebook.read_text())["cells"]
    code = "\n".join("".join(c["source"]) for c in cells
                     if c["cell_type"] == "code" and "parameters" not in c.get("metadata", {}).get("tags", []))
    used = set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", code))
    return names & used


def tree_fingerprint(folder: Path, content: tuple[str, ...] = ("study.yaml",)) -> str:
    """A hash of a folder's files, symbolic links followed (an assembled study is made of them):
    path, size and modification time of each file, and the content of the files named in
    ``content`` (rewritten on every run, but rarely changed). A single file is hashed the same way."""
    digest = hashlib.sha256()
    folder = Path(folder)
    if not folder.exists():
        return "absent"
    if folder.is_file():
        stat = folder.stat()
        return hashlib.sha256(f"{stat.st_size}:{stat.st_mtime_ns}".encode()).hexdigest()
    for root, dirs, files in os.walk(folder, followlinks=True):
        dirs.sort()
        for name in sorted(files):
            path = Path(root) / name
            try:
                stat = path.stat()
            except OSError:                  # a dangling link
                continue
            digest.update(path.relative_to(folder).as_posix().encode())
            digest.update(path.read_bytes() if name in content else f"{stat.st_size}:{stat.st_mtime_ns}".encode())
    return digest.hexdigest()


#: Modules that draw the report or time things, not what a notebook computes: editing them re-runs nothing.
NOT_RESULTS = {"report.py", "index_page.py", "comparison.py", "browser.py", "bench.py", "cli.py"}


def source_fingerprint() -> str:
    """A hash of the library's source (the report's own modules left out): a change to the code
    re-runs every notebook."""
    digest = hashlib.sha256()
    for path in sorted(PACKAGE_DIR.rglob("*.py")):
        if path.name in NOT_RESULTS and path.parent == PACKAGE_DIR:
            continue
        digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def named_inputs(params: dict) -> dict[str, str]:
    """Fingerprints of the folders and files a profile names besides the study (objects, prepared
    test images, weights): their contents, not only their paths, are inputs."""
    from handoverlib.workflow.profiles import resolve_path

    section = params.get("classification") or {}
    named = {"objects_dir": params.get("objects_dir"), "prepared_test": section.get("prepared_test"),
             "weights": section.get("weights")}
    return {key: tree_fingerprint(resolve_path(value)) for key, value in named.items() if value}


def notebook_key(notebook: Path, parameters: dict[str, Any], inputs: dict[str, str]) -> tuple[str, list[str]]:
    """The stamp key of one notebook run, and the parameter names it depends on."""
    read = sorted(parameters_read(notebook, set(parameters)))
    payload = {"notebook": hashlib.sha256(notebook.read_bytes()).hexdigest(),
               "parameters": {k: parameters[k] for k in read}, "inputs": inputs}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest(), read


def _requires(notebook: Path) -> list[str]:
    """Parameters a notebook needs set (its metadata ``handover.requires``)."""
    return json.loads(notebook.read_text()).get("metadata", {}).get("handover", {}).get("requires", [])


def _stamp_path(out_dir: Path, notebook: Path) -> Path:
    return out_dir / ".stamps" / f"{notebook.stem}.json"


def _read_stamp(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


# ----------------------------------------------------------------------------- runner
def run_notebooks(profile: str, notebooks_dir: Path = NOTEBOOKS_DIR, reports_dir: Path = REPORTS_DIR, *,
                  force: bool = False, page: bool = True) -> list[NotebookRun]:
    """Execute every ``*.ipynb`` of ``notebooks_dir`` in name order for ``profile``.

    Parameters
    ----------
    profile : str
        A name in ``params/`` or a YAML file.
    force : bool
        Run every notebook even when its stamp says it is up to date.
    page : bool
        Write ``comparison.csv``, ``index.html`` and its screenshot at the end.

    Raises
    ------
    ProfileError
        The profile is broken (checked before any notebook runs).
    NotebookFailed
        A notebook raised; executed notebooks up to it are kept.
    """
    import papermill

    from handoverlib.thesis import thesis_data_dir

    name = Path(profile).stem
    params = load_profile(profile)
    start = time.perf_counter()
    study_dir = prepare_study(params, name)
    prepared = NotebookRun(Path("(study: twin generated or checked, assets assembled)"), study_dir,
                           time.perf_counter() - start)
    print(f"{'study ready':40s} {prepared.seconds:7.1f} s")
    out_dir = reports_dir / name
    out_dir.mkdir(parents=True, exist_ok=True)
    inputs = {"study": tree_fingerprint(study_dir), "thesis_data": tree_fingerprint(thesis_data_dir()),
              "library": source_fingerprint(), **named_inputs(params)}
    runs = []
    for notebook in sorted(notebooks_dir.glob("*.ipynb")):
        output = out_dir / notebook.name
        parameters = notebook_parameters(name, params, out_dir, notebook, study_dir)
        missing = [p for p in _requires(notebook) if parameters.get(p) is None]
        if missing:
            runs.append(NotebookRun(notebook, output, 0.0, skipped=True, applies=False))
            print(f"{notebook.name:40s} does not apply to this profile ({', '.join(missing)} is None)")
            continue
        key, read = notebook_key(notebook, parameters, inputs)
        stamp_path = _stamp_path(out_dir, notebook)
        stamp = _read_stamp(stamp_path)
        section = out_dir / section_name(notebook)
        produced = all((out_dir / f).is_file() for f in stamp.get("outputs", []))
        if not force and stamp.get("key") == key and output.is_file() and produced:
            runs.append(NotebookRun(notebook, output, float(stamp.get("seconds", 0.0)), skipped=True))
            print(f"{notebook.name:40s} unchanged (last run {runs[-1].seconds:.1f} s)")
            continue
        # the stamp goes first and the section's old files with it: an interrupted run leaves no
        # stamp over half-written outputs, and no file of an earlier setting is left to be shown
        stamp_path.unlink(missing_ok=True)
        if section.is_dir():
            shutil.rmtree(section)
        start = time.perf_counter()
        log.info("running %s (reads %s)", notebook.name, ", ".join(read))
        try:
            papermill.execute_notebook(str(notebook), str(output), kernel_name="python3", progress_bar=False,
                                       parameters=parameters, cwd=str(REPO_ROOT))
        except papermill.PapermillExecutionError as exc:
            raise NotebookFailed(f"{notebook.name}, cell {exc.exec_count}: {exc.ename}: {exc.evalue} "
                                 f"(executed notebook kept at {output})") from exc
        except Exception as exc:           # a dead kernel, a timeout: still name the notebook
            raise NotebookFailed(f"{notebook.name}: {type(exc).__name__}: {exc} (executed notebook kept at "
                                 f"{output})") from exc
        seconds = time.perf_counter() - start
        runs.append(NotebookRun(notebook, output, seconds))
        stamp_path.parent.mkdir(exist_ok=True)
        outputs = sorted(p.relative_to(out_dir).as_posix() for p in section.rglob("*") if p.is_file()) \
            if section.is_dir() else []
        stamp_path.write_text(json.dumps({"key": key, "seconds": seconds, "reads": read, "outputs": outputs,
                                          "finished": time.strftime("%Y-%m-%d %H:%M:%S")}, indent=1))
        print(f"{notebook.name:40s} {seconds:7.1f} s")
    ran = sum(r.seconds for r in runs if not r.skipped)
    print(f"{'total (notebooks run)':40s} {ran:7.1f} s -> {out_dir}")
    if page:
        from handoverlib.workflow.profiles import profile_path
        index = write_report_page(out_dir, name, params, [prepared, *runs], profile_path(profile))
        print(f"report: {index}")
    return runs


def stage_table(runs: list[NotebookRun]) -> pd.DataFrame:
    status = lambda r: "not applicable" if not r.applies else "unchanged" if r.skipped else "ran"  # noqa: E731
    return pd.DataFrame([{"notebook": r.notebook.name, "status": status(r),
                          "seconds": round(r.seconds, 1)} for r in runs], columns=["notebook", "status", "seconds"])


def package_version() -> str:
    """``__version__`` and the git commit of the checkout when there is one."""
    try:
        commit = subprocess.run(["git", "-C", str(REPO_ROOT), "describe", "--always", "--dirty"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{__version__} ({commit})" if commit else __version__


def write_report_page(out_dir: Path, profile: str, params: dict, runs: list[NotebookRun],
                      profile_file: Path | None = None) -> Path:
    """``comparison.csv``, ``comparison.html``, ``index.html`` and, with Chromium, ``index.png``."""
    from handoverlib.workflow.browser import find_chromium, screenshot
    from handoverlib.workflow.comparison import comparison_table
    from handoverlib.workflow.index_page import write_index
    from handoverlib.thesis import reference_results, thesis_data_dir

    comparison = comparison_table(out_dir, reference_results())
    comparison.to_csv(out_dir / "comparison.csv", index=False)
    (out_dir / "comparison.html").write_text(comparison.round(3).to_html(index=False, na_rep="", border=0))
    stages = stage_table(runs)
    stages.to_csv(out_dir / "stages.csv", index=False)
    figures = thesis_data_dir() / "published-figures"
    index = write_index(out_dir, profile=profile, description=params.get("description", ""),
                        version=package_version(), stages=stages, comparison=comparison,
                        thesis_figures=figures if figures.is_dir() else None,
                        profile_text=profile_file.read_text() if profile_file and profile_file.is_file() else "")
    (out_dir / "index.png").unlink(missing_ok=True)
    if find_chromium():
        try:
            screenshot(index, out_dir / "index.png")
        except (HandoverError, OSError) as exc:
            log.warning("no screenshot of the report: %s", exc)
    else:
        log.info("no Chromium found: index.png not written")
    return index
