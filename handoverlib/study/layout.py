"""A study on disk (synthetic or recorded): its description, objects, sessions and truth.

Layout (DESIGN.md)::

    study.yaml                         name, camera, tag family, objects, test objects + classes
    objects/objects.db ...             reference objects (thesis format)
    recordings/<session>/rgb/*.jpg     colour frames; session.yaml: giver, receiver
    captures/<object>/registered/*.jpg + depth/*, test-captures/<object>/...
    truth/*.csv                        synthetic studies only
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import pandas as pd
import yaml

from handoverlib.errors import HandoverError
from handoverlib.frames.objects import ObjectLibrary, load_objects


class StudyError(HandoverError):
    """A folder that is not a study, or a study missing a part that was asked for."""


#: Largest ``study.yaml`` or ``session.yaml`` read, bytes.
MAX_YAML_BYTES = 1024 * 1024


def read_yaml_mapping(path: Path) -> dict:
    """A YAML file that must hold a mapping (an empty file is an empty one).

    Raises
    ------
    StudyError
        Not a regular file or too large, not UTF-8, not YAML (the line is named) or not a mapping.
    """
    from handoverlib.imageio import read_bounded

    data = read_bounded(path, MAX_YAML_BYTES, error=StudyError)
    try:
        value = yaml.safe_load(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise StudyError(f"{path}: not UTF-8 text (byte {exc.start})") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise StudyError(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', None) or exc}") from exc
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise StudyError(f"{path}: must be a mapping of keys to values, not a {type(value).__name__}")
    return value


def _frame_order(path: Path) -> tuple:
    return (0, int(path.stem), "") if path.stem.isdigit() else (1, 0, path.stem)


@dataclass(frozen=True)
class Session:
    name: str
    folder: Path
    giver: str
    receiver: str

    def frames(self) -> list[Path]:
        """The session's colour frames in order."""
        return sorted((self.folder / "rgb").glob("*.jpg"))


@dataclass(frozen=True)
class Study:
    """A study folder; parts are read when first asked for."""

    root: Path

    @classmethod
    def open(cls, root: str | Path) -> "Study":
        """Open a study folder, its ``study.yaml`` read and checked now (a bad one is named before any work).

        Raises
        ------
        StudyError
            No such folder, no ``study.yaml``, or a ``study.yaml`` that is not a
            YAML mapping or whose ``objects`` are not integer tag ids.
        """
        root = Path(root)
        if not root.is_dir():
            raise StudyError(f"{root}: not a study (not a folder)")
        if not (root / "study.yaml").exists():
            raise StudyError(f"{root}: not a study (no study.yaml)")
        study = cls(root)
        study.object_names                          # noqa: B018 - reads and checks study.yaml
        return study

    @cached_property
    def description(self) -> dict:
        return read_yaml_mapping(self.root / "study.yaml")

    @property
    def name(self) -> str:
        return self.description.get("name", self.root.name)

    @cached_property
    def object_names(self) -> dict[int, str]:
        """Tag id -> object name, from ``study.yaml``'s ``objects`` (checked: integer ids)."""
        listed = self.description.get("objects") or {}
        if not isinstance(listed, dict):
            raise StudyError(f"{self.root / 'study.yaml'}: objects must map tag ids to names")
        try:
            return {int(k): str(v) for k, v in listed.items()}
        except (TypeError, ValueError) as exc:
            raise StudyError(f"{self.root / 'study.yaml'}: objects: tag ids must be integers ({exc})") from exc

    @cached_property
    def objects(self) -> ObjectLibrary:
        return load_objects(self.root / "objects", self.object_names)

    @cached_property
    def sessions(self) -> list[Session]:
        out = []
        for folder in sorted(p for p in (self.root / "recordings").glob("*") if p.is_dir()):
            meta = read_yaml_mapping(folder / "session.yaml") if (folder / "session.yaml").exists() else {}
            out.append(Session(folder.name, folder, str(meta.get("giver", "")), str(meta.get("receiver", ""))))
        return out

    def truth(self, table: str) -> pd.DataFrame:
        """A ground-truth table (``frames``, ``handovers``, ``objects``, ``participants``, ``captures``)."""
        path = self.root / "truth" / f"{table}.csv"
        if not path.is_file():
            raise StudyError(f"{self.root}: no truth table {table!r} (only synthetic studies have truth)")
        try:
            return pd.read_csv(path)
        except (ValueError, UnicodeDecodeError, pd.errors.ParserError) as exc:
            raise StudyError(f"{path}: not a readable truth table ({exc})") from exc

    def captures(self, split: str = "train") -> dict[str, list[tuple[Path, Path]]]:
        """Object name -> (registered colour, raw depth) pairs; ``split`` is "train" or "test"."""
        folder = self.root / ("captures" if split == "train" else "test-captures")
        out = {}
        for obj in sorted(p for p in folder.glob("*") if p.is_dir()):
            pairs = [(c, obj / "depth" / c.stem) for c in sorted((obj / "registered").glob("*.jpg"), key=_frame_order)]
            out[obj.name.replace("-", " ")] = pairs
        return out
