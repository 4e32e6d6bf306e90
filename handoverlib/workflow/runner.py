"""Run the notebooks of ``notebooks/`` headless with papermill, parameters from a profile.

``handover figures --profile NAME`` (what ``make figures`` calls):

1. loads and validates the profile (a broken one stops here, before any notebook, naming the key);
2. makes its study ready (generates the twin, assembles the thesis-assets study);
3. executes every notebook in name order into ``reports/<profile>/``, each writing its figures and
   tables under ``reports/<profile>/<section>/`` (the notebook's stem without its number). A
   notebook whose inputs are unchanged since its last successful run is skipped: its stamp
   (``reports/<profile>/.stamps/<notebook>.json``) holds a hash of the notebook, the profile
   values it reads, the study's files (links followed), the folders the profile names, the thesis
   assets and the source of every package module the notebook runs (:func:`source_fingerprint`),
   and the files the run produced (all must still be there, and not from a run with overrides).
   A notebook that runs starts from an empty section folder. The first failing notebook stops
   the run, naming the notebook and the cell;
4. writes ``comparison.csv`` (every number the thesis reports, ours and the difference) and
   ``index.html`` (every figure and table in thesis order), and a screenshot of the page when a
   Chromium is installed.

The report folder is checked writable before step 2, and one run at a time writes it (its lock,
:func:`~handoverlib.files.output_lock`: a second run refuses by name). Ctrl-C stops the running
notebook's kernel too (it runs in a session of its own, which Ctrl-C does not reach) without
waiting for its cell, and leaves that notebook unstamped.
"""
from __future__ import annotations

import ast
import hashlib
import json
import logging
import os
import re
import shutil
import subprocess
import time
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from handoverlib import __version__
from handoverlib.config import to_mapping
from handoverlib.errors import HandoverError
from handoverlib.files import LOCK_NAME, check_writable, output_lock, write_text_atomically
from handoverlib.workflow.notebook import OVERRIDDEN
from handoverlib.workflow.profiles import Profile, load_profile, prepare_study
from handoverlib.workflow.workspace import Workspace

log = logging.getLogger(__name__)

PACKAGE_DIR = Path(__file__).resolve().parent.parent


class NotebookFailed(HandoverError):
    """A notebook raised while executing; the message names the notebook and the cell."""


@dataclass(frozen=True)
class NotebookRun:
    notebook: Path
    output: Path
    seconds: float
    skipped: bool = False
    applies: bool = True
    selected: bool = True


def encrypted_kernel_manager() -> type:
    """A kernel manager whose kernels talk to the runner over CurveZMQ-encrypted sockets where the
    kernel supports it (ipykernel does): the kernel then has no plain-TCP transport to warn about
    on every run.

    The asynchronous manager (nbclient's own default): its client waits for a cell's reply without
    blocking the event loop, so Ctrl-C shuts the kernel down at once; a blocking client would wait
    in its poll until the cell ended (an hour of training) before the runner could stop."""
    from jupyter_client.manager import AsyncKernelManager
    from traitlets import default

    class EncryptedKernelManager(AsyncKernelManager):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            _KERNELS.add(self)

        @default("transport_encryption")
        def _encrypted(self) -> str:
            return "auto"

    return EncryptedKernelManager


#: The kernels the runner's managers started (:func:`stop_kernels` ends them on Ctrl-C).
_KERNELS: "weakref.WeakSet" = weakref.WeakSet()


def stop_kernels() -> None:
    """End every kernel the runner started that is still running. A kernel runs in a session of
    its own, so Ctrl-C does not reach it, and when the runner stops without shutting it down it
    would run its cell to the end (an hour of training) in the background."""
    for manager in list(_KERNELS):
        process = getattr(getattr(manager, "provisioner", None), "process", None)
        if process is None or process.poll() is not None:
            continue
        try:
            process.kill()
            process.wait(timeout=10)
        except (OSError, subprocess.SubprocessError):
            continue
        try:
            manager.cleanup_connection_file()
        except (OSError, AttributeError):
            pass


def section_name(notebook: Path) -> str:
    """A notebook's output folder: its stem without the order prefix (``02_clustering`` -> ``clustering``)."""
    head, _, rest = notebook.stem.partition("_")
    return rest if head.isdigit() and rest else notebook.stem


def notebook_files(folder: Path) -> list[Path]:
    """The notebooks of a folder, in run order: ``NN_name.py`` (jupytext py:percent)."""
    return sorted(p for p in folder.glob("*.py") if p.stem.split("_", 1)[0].isdigit())


def read_notebook(path: Path):
    """A jupytext notebook file as an ``nbformat`` notebook."""
    import jupytext

    return jupytext.read(path)


# ----------------------------------------------------------------------------- stamps
def parameters_read(notebook, names: set[str]) -> set[str]:
    """The profile's top-level keys a notebook depends on: the names its code uses (import lines
    and its ``parameters`` cell left out), and those its metadata ``handover.reads`` declares for
    what it reads through a library call (the classes of notebook 03 come from the clustering)."""
    used = set(notebook.metadata.get("handover", {}).get("reads", []))
    for cell in notebook.cells:
        if cell.cell_type != "code" or "parameters" in cell.metadata.get("tags", []):
            continue
        used |= _names_used(cell.source)
    return names & used


def _names_used(source: str) -> set[str]:
    """Names and attribute names a cell's code uses, not counting what it imports."""
    try:
        tree = ast.parse(source)
    except SyntaxError:                  # a cell with IPython magics: every word counts
        return set(re.findall(r"[A-Za-z_][A-Za-z0-9_]*", source))
    used = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            used.add(node.id)
        elif isinstance(node, ast.Attribute):
            used.add(node.attr)
        elif isinstance(node, ast.keyword) and node.arg:
            used.add(node.arg)
    return used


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


def source_fingerprint(notebook) -> str:
    """A hash of the package's modules the notebook runs: those its code imports and, through
    theirs, every module they import (the application's too: a notebook's tables come from the
    registry and the pipeline). Editing a module no notebook reaches (the runner, the page, the
    command line) re-runs nothing."""
    digest = hashlib.sha256()
    for path in sorted(module_closure(_imports_of(c.source for c in notebook.cells if c.cell_type == "code"))):
        digest.update(path.relative_to(PACKAGE_DIR).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _imports_of(sources) -> set[str]:
    """The ``handoverlib`` modules some code imports (``from a.b import c``: ``a.b``, and ``a.b.c``
    when that is a module)."""
    names = set()
    for source in sources:
        try:
            tree = ast.parse(source)
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("handoverlib"):
                names.add(node.module)
                names.update(f"{node.module}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import):
                names.update(a.name for a in node.names if a.name.startswith("handoverlib"))
    return names


def _module_file(name: str) -> Path | None:
    base = PACKAGE_DIR.parent.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def module_closure(names: set[str]) -> set[Path]:
    """The files of ``names`` and of everything they import within the package, with the
    ``__init__`` of every package on the way (and the modules a lazy ``_EXPORTS`` table names)."""
    seen: set[Path] = set()
    todo = list(names)
    while todo:
        name = todo.pop()
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            path = _module_file(".".join(parts[:i]))
            if path is None or path in seen:
                continue
            seen.add(path)
            text = path.read_text()
            todo += _imports_of([text])
            if path.name == "__init__.py":
                todo += [f"{'.'.join(parts[:i])}.{m}" for m in _lazy_exports(text)]
    return seen


def _lazy_exports(text: str) -> set[str]:
    """The submodules a package's ``_EXPORTS = {submodule: names}`` table
    (:func:`handoverlib._lazy.lazy_exports`) imports on first use."""
    for node in ast.parse(text).body:
        if (isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "_EXPORTS" for t in node.targets)
                and isinstance(node.value, ast.Dict)):
            return {k.value for k in node.value.keys if isinstance(k, ast.Constant)}
    return set()


def notebook_key(path: Path, notebook, values: dict[str, Any], inputs: dict[str, str]) -> tuple[str, list[str]]:
    """The stamp key of one notebook run, and the profile keys it depends on."""
    read = sorted(parameters_read(notebook, set(values)))
    payload = {"notebook": hashlib.sha256(path.read_bytes()).hexdigest(),
               "values": {k: values[k] for k in read}, "inputs": inputs}
    return hashlib.sha256(json.dumps(payload, sort_keys=True, default=str).encode()).hexdigest(), read


def sections_used(notebook, files: Sequence[Path], out_dir: Path) -> dict[str, str]:
    """The stamp keys of the sections whose outputs a notebook reads (its metadata ``handover.uses``:
    section names, e.g. notebook 07 reads notebook 03's final model): a new run of one of them
    makes the notebook's key new too."""
    uses = notebook.metadata.get("handover", {}).get("uses", [])
    by_section = {section_name(f): f for f in files}
    return {f"section {name}": _read_stamp(_stamp_path(out_dir, by_section[name])).get("key", "")
            for name in uses if name in by_section}


def not_applicable(notebook, profile: Profile) -> list[str]:
    """What a notebook needs that the profile lacks (its metadata ``handover.requires``: names of
    :class:`Profile` attributes that must not be None, e.g. ``twin_dir``)."""
    requires = notebook.metadata.get("handover", {}).get("requires", [])
    return [name for name in requires if getattr(profile, name) is None]


def _stamp_path(out_dir: Path, notebook: Path) -> Path:
    return out_dir / ".stamps" / f"{notebook.stem}.json"


def _read_stamp(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


# ----------------------------------------------------------------------------- runner
def run_notebooks(profile: str | Path, workspace: Workspace | None = None, reports_dir: Path | None = None, *,
                  force: bool = False, page: bool = True, only: Sequence[str] | None = None) -> list[NotebookRun]:
    """Execute every notebook of the workspace's ``notebooks/`` in name order for ``profile``.

    Each runs as JupyterLab runs it: its kernel starts in ``notebooks/``, and papermill injects
    only ``profile`` (and ``reports_dir``).

    Parameters
    ----------
    profile : str or Path
        A name in ``params/`` or a YAML file.
    workspace : Workspace, optional
        Default: found from the working directory.
    reports_dir : Path, optional
        Default: the workspace's ``reports/``; the run writes ``<reports_dir>/<profile>/``.
    force : bool
        Run every notebook even when its stamp says it is up to date.
    page : bool
        Write ``comparison.csv``, ``index.html`` and its screenshot at the end.
    only : sequence of str, optional
        Run only these notebooks (file names, stems or section names: ``classification``); the
        others' outputs are left as they are, and the page shows what is there.

    Raises
    ------
    ProfileError
        The profile is broken (checked before any notebook runs).
    NotebookFailed
        A notebook raised; executed notebooks up to it are kept.
    OutputError
        The report folder cannot be written (checked before any work).
    BusyError
        Another run is writing this profile's report (one run at a time, :func:`~handoverlib.files.output_lock`).
    """
    workspace = workspace or Workspace.find()
    reports_dir = Path(reports_dir) if reports_dir is not None else workspace.reports
    loaded = load_profile(profile, workspace)
    files = notebook_files(workspace.notebooks)
    chosen = _chosen(files, only)
    out_dir = check_writable(reports_dir / loaded.name)     # a read-only report folder, named before any work
    with output_lock(out_dir / LOCK_NAME, f"the report of profile {loaded.name!r} ({out_dir})"):
        return _run_notebooks(profile, loaded, workspace, reports_dir, out_dir, files, chosen, force, page)


def _run_notebooks(profile, loaded: Profile, workspace: Workspace, reports_dir: Path, out_dir: Path,
                   files: list[Path], chosen: list[Path], force: bool, page: bool) -> list[NotebookRun]:
    """:func:`run_notebooks`' work, in its checked report folder whose lock it holds."""
    import papermill

    start = time.perf_counter()
    study_dir = prepare_study(loaded)
    prepared = NotebookRun(Path("(study: twin generated or checked, assets assembled)"), study_dir,
                           time.perf_counter() - start)
    log.info("%-40s %7.1f s", "study ready", prepared.seconds)
    inputs = {"study": tree_fingerprint(study_dir), "thesis_data": tree_fingerprint(workspace.thesis_data),
              **{key: tree_fingerprint(path) for key, path in loaded.named_paths().items()}}
    values = to_mapping(loaded.settings)
    # what JupyterLab's Run All sees, but for the profile: the report folder only when not the workspace's
    parameters = {"profile": str(loaded.path if Path(str(profile)).suffix in (".yaml", ".yml") else loaded.name)}
    if reports_dir.resolve() != workspace.reports.resolve():
        parameters["reports_dir"] = str(reports_dir.resolve())      # the kernel starts in notebooks/
    runs = []
    for path in files:
        output = out_dir / f"{path.stem}.ipynb"
        if path not in chosen:
            runs.append(NotebookRun(path, output, 0.0, skipped=True, selected=False))
            continue
        notebook = read_notebook(path)
        missing = not_applicable(notebook, loaded)
        section = out_dir / section_name(path)
        if missing:                        # what an earlier run left would pass for this profile's
            shutil.rmtree(section, ignore_errors=True)
            _stamp_path(out_dir, path).unlink(missing_ok=True)
            output.unlink(missing_ok=True)
            runs.append(NotebookRun(path, output, 0.0, skipped=True, applies=False))
            log.info("%-40s does not apply to this profile (it has no %s)", path.name, ", ".join(missing))
            continue
        key, read = notebook_key(path, notebook, values, {**inputs, "library": source_fingerprint(notebook),
                                                          **sections_used(notebook, files, out_dir)})
        stamp_path = _stamp_path(out_dir, path)
        stamp = _read_stamp(stamp_path)
        produced = (all((out_dir / f).is_file() for f in stamp.get("outputs", []))
                    and not (section / OVERRIDDEN).exists())
        if not force and stamp.get("key") == key and output.is_file() and produced:
            runs.append(NotebookRun(path, output, float(stamp.get("seconds", 0.0)), skipped=True))
            log.info("%-40s unchanged (last run %.1f s)", path.name, runs[-1].seconds)
            continue
        # the stamp goes first and the section's old files with it: an interrupted run leaves no
        # stamp over half-written outputs, and no file of an earlier setting is left to be shown
        stamp_path.unlink(missing_ok=True)
        if section.is_dir():
            shutil.rmtree(section)
        start = time.perf_counter()
        log.info("running %s (reads %s)", path.name, ", ".join(read))
        try:
            papermill.execute_notebook(notebook, str(output), kernel_name="python3", language="python", progress_bar=False,
                                       parameters=parameters, cwd=str(workspace.notebooks),
                                       kernel_manager_class=encrypted_kernel_manager(),
                                       shutdown_kernel="immediate")    # Ctrl-C waits for no cell to end
        except KeyboardInterrupt:               # Ctrl-C: the kernel, in a session of its own, is stopped too
            stop_kernels()
            raise
        except papermill.PapermillExecutionError as exc:
            raise NotebookFailed(f"{path.name}, cell {exc.exec_count}: {exc.ename}: {exc.evalue} "
                                 f"(executed notebook kept at {output})") from exc
        except Exception as exc:           # a dead kernel, a timeout: still name the notebook
            raise NotebookFailed(f"{path.name}: {type(exc).__name__}: {exc} (executed notebook kept at "
                                 f"{output})") from exc
        seconds = time.perf_counter() - start
        runs.append(NotebookRun(path, output, seconds))
        outputs = sorted(p.relative_to(out_dir).as_posix() for p in section.rglob("*") if p.is_file()) \
            if section.is_dir() else []
        write_text_atomically(stamp_path, json.dumps({"key": key, "seconds": seconds, "reads": read, "outputs": outputs,
                                                     "finished": time.strftime("%Y-%m-%d %H:%M:%S")}, indent=1))
        log.info("%-40s %7.1f s", path.name, seconds)
    ran = sum(r.seconds for r in runs if not r.skipped)
    log.info("%-40s %7.1f s -> %s", "total (notebooks run)", ran, out_dir)
    if page:
        index = write_report_page(out_dir, loaded, [prepared, *runs])
        log.info("report: %s", index)
    return runs


def _chosen(files: list[Path], only: Sequence[str] | None) -> list[Path]:
    """The notebooks of ``files`` that ``only`` names (all of them without it)."""
    if only is None:
        return files
    only = [only] if isinstance(only, str) else list(only)
    names = {n: p for p in files for n in (p.name, p.stem, section_name(p))}
    unknown = [n for n in only if n not in names]
    if unknown:
        raise HandoverError(f"no notebook {', '.join(map(repr, unknown))}: choose from "
                            f"{', '.join(section_name(p) for p in files)}")
    return [p for p in files if p in {names[n] for n in only}]


def stage_table(runs: list[NotebookRun]) -> pd.DataFrame:
    def status(r: NotebookRun) -> str:
        return ("not selected" if not r.selected else "not applicable" if not r.applies
                else "unchanged" if r.skipped else "ran")

    return pd.DataFrame([{"notebook": r.notebook.name, "status": status(r),
                          "seconds": round(r.seconds, 1)} for r in runs], columns=["notebook", "status", "seconds"])


def package_version(root: Path) -> str:
    """``__version__`` and the git commit of the checkout at ``root`` when there is one."""
    try:
        commit = subprocess.run(["git", "-C", str(root), "describe", "--always", "--dirty"],
                                capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{__version__} ({commit})" if commit else __version__


def write_report_page(out_dir: Path, profile: Profile, runs: list[NotebookRun]) -> Path:
    """``comparison.csv``, ``comparison.html``, ``index.html`` and, with Chromium, ``index.png``."""
    from handoverlib.thesis import reference_results
    from handoverlib.workflow.browser import find_chromium, screenshot
    from handoverlib.workflow.comparison import comparison_table
    from handoverlib.workflow.index_page import write_index

    thesis_data = profile.workspace.thesis_data
    comparison = comparison_table(out_dir, reference_results(thesis_data))
    write_text_atomically(out_dir / "comparison.csv", comparison.to_csv(index=False))
    write_text_atomically(out_dir / "comparison.html", comparison.round(3).to_html(index=False, na_rep="", border=0))
    stages = stage_table(runs)
    write_text_atomically(out_dir / "stages.csv", stages.to_csv(index=False))
    figures = thesis_data / "published-figures"
    index = write_index(out_dir, profile=profile.name, description=profile.settings.description,
                        version=package_version(profile.workspace.root), stages=stages, comparison=comparison,
                        thesis_figures=figures if figures.is_dir() else None,
                        profile_text=profile.path.read_text() if profile.path.is_file() else "")
    (out_dir / "index.png").unlink(missing_ok=True)
    if find_chromium():
        try:
            screenshot(index, out_dir / "index.png")
        except (HandoverError, OSError) as exc:
            log.warning("no screenshot of the report: %s", exc)
    else:
        log.info("no Chromium found: index.png not written")
    return index
