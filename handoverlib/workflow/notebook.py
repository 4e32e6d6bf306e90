"""What a notebook's first cell opens: its profile, its study, and the section it writes.

Every notebook starts with::

    # parameters (papermill injects profile, and reports_dir under the runner)
    profile = "default"
    reports_dir = None
    overrides = {}

    nb = open_section(profile, "clustering", reports_dir=reports_dir, overrides=overrides)

and then reads its settings from ``nb.settings``, its study from ``nb.study``, and saves each
figure and table through ``nb.figure``/``nb.table`` under the registry's key, and each scalar
result through ``nb.record``. Paths resolve through the :class:`~handoverlib.workflow.workspace.Workspace`
found from the working directory, so the notebook runs the same from ``notebooks/`` (JupyterLab)
and from the root.
"""
from __future__ import annotations

import json
import logging
from functools import cached_property
from pathlib import Path
from typing import Any

import pandas as pd

from handoverlib.files import write_text_atomically
from handoverlib.workflow.comparison import RESULTS_FILE, comparison_table, read_results
from handoverlib.workflow.profiles import Profile, load_profile, prepare_study
from handoverlib.workflow.registry import COMPARISONS, item
from handoverlib.workflow.workspace import Workspace

log = logging.getLogger(__name__)

#: Left in a section by a notebook run with ``overrides`` (JupyterLab): the runner runs it again.
OVERRIDDEN = ".overrides.json"
#: Where a quiet section's log records go (:func:`open_section`), in its output folder.
LOG_FILE = "log.txt"


class Section:
    """One notebook's view of its run: profile, study, output folder and the result registry.

    Parameters
    ----------
    profile : Profile
    name : str
        The report section (``"clustering"``): the output folder and the registry's section.
    reports_dir : Path, optional
        Default: the workspace's ``reports/``; outputs go to ``<reports_dir>/<profile>/<name>/``.
    quiet : bool
        No progress bars while the study is prepared and extracted (an app's notebook: the
        explorer's page shows its widgets only).
    """

    def __init__(self, profile: Profile, name: str, reports_dir: str | Path | None = None, quiet: bool = False):
        self.profile = profile
        self.name = name
        self.quiet = quiet
        root = Path(reports_dir) if reports_dir is not None else profile.workspace.reports
        self.report_dir = root / profile.name
        self.output_dir = self.report_dir / name
        self.output_dir.mkdir(parents=True, exist_ok=True)

    def __repr__(self) -> str:
        return f"Section({self.name!r}, profile={self.profile.name!r}, output_dir={str(self.output_dir)!r})"

    # ------------------------------------------------------------------ inputs
    @property
    def workspace(self) -> Workspace:
        return self.profile.workspace

    @property
    def settings(self):
        """The profile's :class:`~handoverlib.workflow.profiles.ProfileConfig`."""
        return self.profile.settings

    @cached_property
    def study(self):
        """The profile's :class:`~handoverlib.study.Study`, generated or assembled first when needed."""
        from handoverlib.study import Study

        return Study.open(prepare_study(self.profile, progress=not self.quiet))

    @cached_property
    def twin(self):
        """The profile's synthetic twin (None when it has none)."""
        from handoverlib.study import Study

        if self.profile.twin_dir is None:
            return None
        self.study                                  # prepares it
        return Study.open(self.profile.twin_dir)

    def extraction(self, progress: bool | None = None):
        """The study's filtered, calibrated extraction (cached per session in the profile's
        ``data/extracted/<profile>/auto``, shared by every notebook and the command line); a
        progress bar unless ``progress`` is False (None: unless the section is quiet)."""
        from handoverlib.workflow.pipeline import profile_extraction

        progress = not self.quiet if progress is None else progress
        return profile_extraction(self.study, self.profile, progress)

    @cached_property
    def reference(self) -> dict | None:
        """The thesis's ``reference-results.yaml`` (None when the assets are absent)."""
        from handoverlib.thesis import reference_results

        return reference_results(self.workspace.thesis_data)

    def thesis(self, path: str, default: Any = None) -> Any:
        """A number the thesis published (a dotted path into ``reference-results.yaml``), for
        drawing beside ours; ``default`` where absent."""
        from handoverlib.workflow.registry import lookup

        value = lookup(self.reference or {}, path)
        return default if value is None else value

    # ------------------------------------------------------------------ outputs
    def figure(self, key: str, fig, data: pd.DataFrame | None = None, index: bool = True, show: bool = True):
        """Save a registered figure (PNG + SVG), and the numbers drawn in it as ``<key>.csv``; returns ``fig``.

        ``show=False``: close the figure once saved, so the cell does not draw it (a figure the
        report needs and the notebook's page does not show).
        """
        from handoverlib.plots import save_figure

        entry = item(key, self.name)
        if entry.kind != "figure":
            raise ValueError(f"{key!r} is a table: save it with Section.table(key, table)")
        save_figure(fig, self.output_dir, entry.key)
        if data is not None:
            data.to_csv(self.output_dir / f"{entry.key}.csv", index=index)
        if not show:
            import matplotlib.pyplot as plt

            plt.close(fig)
        return fig

    def table(self, key: str, table: pd.DataFrame, index: bool = True) -> pd.DataFrame:
        """Save a registered table as ``<key>.csv``; returns ``table``."""
        entry = item(key, self.name)
        if entry.kind != "table":
            raise ValueError(f"{key!r} is a figure: save it with Section.figure(key, fig, data=table)")
        table.to_csv(self.output_dir / f"{entry.key}.csv", index=index)
        return table

    def path(self, name: str) -> Path:
        """A file of this section that is not a report item (a model, the full samples table)."""
        return self.output_dir / name

    def log(self, message: str) -> None:
        """Log a line of the notebook's own (INFO, logger ``handoverlib.notebooks.<section>``): in
        the cell's output, or in ``log.txt`` when the section is quiet."""
        logging.getLogger(f"handoverlib.notebooks.{self.name}").info("%s", message)

    def record(self, **values: Any) -> None:
        """Record scalar results in ``results.json`` (merged with what the section recorded before)."""
        results = read_results(self.output_dir)
        results.update(json.loads(json.dumps(values, default=_plain)))
        path = self.output_dir / RESULTS_FILE
        write_text_atomically(path, json.dumps(results, indent=1, sort_keys=True))

    @property
    def results(self) -> dict:
        return read_results(self.output_dir)

    def comparison(self) -> pd.DataFrame:
        """This section's rows of ``comparison.csv``: the thesis's number, ours, the difference."""
        sections = {c.report_section for c in COMPARISONS if c.section == self.name}
        table = comparison_table(self.report_dir, self.reference)
        return table[table["section"].isin(sections)].reset_index(drop=True)


def _plain(value: Any) -> Any:
    """JSON for numpy scalars and arrays."""
    import numpy as np

    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not recordable as JSON: {type(value).__name__}")


def open_section(profile: str | Path, name: str, *, reports_dir: str | Path | None = None,
                 overrides: dict | None = None, workspace: Workspace | None = None, quiet: bool = False) -> Section:
    """A notebook's :class:`Section` for ``profile`` (a name in ``params/`` or a YAML file).

    ``overrides`` are merged over the profile's values (sections key by key), as a notebook's
    parameters cell may give them. The library's log records (INFO and above) show in the cell's
    output; with ``quiet`` (an app's notebook, the explorer: its page shows the app only) they go
    to ``<output folder>/log.txt`` instead, with Python's warnings and other libraries' records
    (WARNING and above), and the study is prepared and extracted without progress bars.
    """
    if not quiet:
        logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("handoverlib").setLevel(logging.INFO)
    workspace = workspace or Workspace.find()
    section = Section(load_profile(profile, workspace, overrides=overrides), name, reports_dir, quiet=quiet)
    if quiet:
        _log_to_file(section.output_dir / LOG_FILE)
    if overrides:                           # not the profile's own results: the runner will redo them
        (section.output_dir / OVERRIDDEN).write_text(json.dumps(overrides, indent=1, default=str))
    return section


def _log_to_file(path: Path) -> None:
    """Send every log record (and Python's warnings) to ``path`` rather than to the cell's output.

    The handler goes on the root logger, so no record falls through to logging's last-resort
    handler (stderr); it replaces the one an earlier run of the cell put there.
    """
    root = logging.getLogger()
    for old in [h for h in root.handlers if getattr(h, "handover_section_log", False)]:
        root.removeHandler(old)
        old.close()
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    handler.handover_section_log = True
    root.addHandler(handler)
    if root.level > logging.WARNING or root.level == logging.NOTSET:
        root.setLevel(logging.WARNING)
    logging.captureWarnings(True)
