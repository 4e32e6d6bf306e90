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
        root = Path(root)
        if not (root / "study.yaml").is_file():
            raise StudyError(f"{root}: not a study (no study.yaml)")
        return cls(root)

    @cached_property
    def description(self) -> dict:
        return yaml.safe_load((self.root / "study.yaml").read_text()) or {}

    @property
    def name(self) -> str:
        return self.description.get("name", self.root.name)

    @cached_property
    def objects(self) -> ObjectLibrary:
        names = {int(k): v for k, v in (self.description.get("objects") or {}).items()}
        return load_objects(self.root / "objects", names)

    @cached_property
    def sessions(self) -> list[Session]:
        out = []
        for folder in sorted((self.root / "recordings").glob("*")):
            meta = yaml.safe_load((folder / "session.yaml").read_text()) if (folder / "session.yaml").is_file() else {}
            out.append(Session(folder.name, folder, str(meta.get("giver", "")), str(meta.get("receiver", ""))))
        return out

    def truth(self, table: str) -> pd.DataFrame:
        """A ground-truth table (``frames``, ``handovers``, ``objects``, ``participants``, ``captures``)."""
        path = self.root / "truth" / f"{table}.csv"
        if not path.is_file():
            raise StudyError(f"{self.root}: no truth table {table!r} (only synthetic studies have truth)")
        return pd.read_csv(path)

    def captures(self, split: str = "train") -> dict[str, list[tuple[Path, Path]]]:
        """Object name -> (registered colour, raw depth) pairs; ``split`` is "train" or "test"."""
        folder = self.root / ("captures" if split == "train" else "test-captures")
        out = {}
        for obj in sorted(p for p in folder.glob("*") if p.is_dir()):
            pairs = [(c, obj / "depth" / c.stem) for c in sorted((obj / "registered").glob("*.jpg"), key=lambda p: int(p.stem))]
            out[obj.name.replace("-", " ")] = pairs
        return out
