"""The repository a run works in: every path of the application, anchored at one root.

The library takes paths as arguments; the application builds a :class:`Workspace` at its edge
(the command line, the runner, a notebook's first cell) and asks it where things are. Found from
the working directory upwards, it is the same folder whether a notebook's kernel starts in
``notebooks/`` (JupyterLab) or at the root (papermill, the runner).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from handoverlib.errors import HandoverError

#: A folder holding both is a workspace.
MARKERS = ("params", "notebooks")


class WorkspaceError(HandoverError):
    """No workspace (a folder with ``params/`` and ``notebooks/``) at or above the given folder."""


@dataclass(frozen=True)
class Workspace:
    """Where a checkout keeps its profiles, notebooks, generated data and reports.

    Attributes
    ----------
    root : Path
        The repository root (absolute).
    thesis_data : Path
        The thesis's published assets: ``$HANDOVER_THESIS_DATA``, else ``<root>/../shared/thesis-data``,
        else ``<root>/data/thesis-assets`` (what ``make thesis-assets`` downloads) when only that
        exists. It may not exist; callers check.
    """

    root: Path
    thesis_data: Path

    @classmethod
    def at(cls, root: str | Path) -> "Workspace":
        """The workspace rooted at ``root``."""
        root = Path(root).resolve()
        return cls(root, default_thesis_data(root))

    @classmethod
    def find(cls, start: str | Path | None = None) -> "Workspace":
        """The workspace at or above ``start`` (default: ``$HANDOVER_WORKSPACE``, else the working directory).

        Raises
        ------
        WorkspaceError
            No folder at or above ``start`` holds ``params/`` and ``notebooks/``.
        """
        if start is None and os.environ.get("HANDOVER_WORKSPACE"):
            return cls.at(os.environ["HANDOVER_WORKSPACE"])
        here = Path(start or Path.cwd()).resolve()
        for folder in (here, *here.parents):
            if all((folder / m).is_dir() for m in MARKERS):
                return cls.at(folder)
        raise WorkspaceError(f"{here}: no handoverlib workspace here or above (a folder with "
                             f"{' and '.join(m + '/' for m in MARKERS)}); set HANDOVER_WORKSPACE")

    # ------------------------------------------------------------------ folders
    @property
    def params(self) -> Path:
        return self.root / "params"

    @property
    def notebooks(self) -> Path:
        return self.root / "notebooks"

    @property
    def data(self) -> Path:
        return self.root / "data"

    @property
    def reports(self) -> Path:
        return self.root / "reports"

    def profile_names(self) -> list[str]:
        """The profiles in ``params/``."""
        return sorted(p.stem for p in self.params.glob("*.yaml"))

    def profile_file(self, name_or_path: str | Path) -> Path:
        """``params/<name>.yaml`` for a profile name, or the path itself when it names a YAML file."""
        path = Path(name_or_path)
        if path.suffix in (".yaml", ".yml"):
            return path if path.is_absolute() else Path.cwd() / path
        return self.params / f"{name_or_path}.yaml"

    def twin_dir(self, profile: str) -> Path:
        """Where a profile's synthetic twin is generated."""
        return self.data / "synthetic" / profile

    def assembled_study_dir(self, profile: str) -> Path:
        """Where a profile's study is assembled from the thesis assets."""
        return self.data / "studies" / profile

    def extraction_dir(self, profile: str, variant: str = "auto") -> Path:
        """Where a profile's extraction is cached: ``data/extracted/<profile>/<variant>``
        (``auto``: filter and per-giver skin; ``thesis``: every flagged frame, fixed skin range;
        ``auto-<convention>``: as ``auto``, under the convention the profile does not use)."""
        return self.data / "extracted" / profile / variant

    def report_dir(self, profile: str) -> Path:
        return self.reports / profile

    @property
    def thesis_code(self) -> Path:
        """The thesis author's code (an oracle, never imported): ``$HANDOVER_THESIS_CODE``, else
        ``<root>/../shared/thesis-code``. It may not exist; callers check."""
        return Path(os.environ.get("HANDOVER_THESIS_CODE") or self.root.parent / "shared" / "thesis-code")

    def resolve(self, value: str | Path) -> Path:
        """A path a profile names: ``thesis-data/...`` inside :attr:`thesis_data`, else relative to the root."""
        text = str(value)
        if text == "thesis-data" or text.startswith("thesis-data/"):
            return self.thesis_data / text[len("thesis-data/"):]
        return self.root / text


def default_thesis_data(root: Path) -> Path:
    """See :attr:`Workspace.thesis_data`."""
    env = os.environ.get("HANDOVER_THESIS_DATA")
    if env:
        return Path(env)
    shared = root.parent / "shared" / "thesis-data"
    downloaded = root / "data" / "thesis-assets"
    return downloaded if not shared.is_dir() and downloaded.is_dir() else shared
