"""A study on disk (synthetic or recorded): its description, objects, sessions and truth.

Layout (the user guide's study-layout page says what each file holds)::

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

from handoverlib import config
from handoverlib.errors import HandoverError
from handoverlib.frames.objects import ObjectLibrary, load_objects


#: Where each split's captures lie in a study.
CAPTURE_FOLDERS = {"train": "captures", "test": "test-captures", "test-tagged": "test-captures-tagged"}
#: Where a twin keeps its new objects' references (the tags of ``test-tagged`` captures give their frames).
TEST_OBJECTS = "test-objects"


class StudyError(HandoverError):
    """A folder that is not a study, or a study missing a part that was asked for."""


def read_yaml_mapping(path: Path) -> dict:
    """A study's YAML file (``study.yaml``, ``session.yaml``) as a mapping; a bad one is a
    :class:`StudyError` naming the file (and the line)."""
    return config.read_yaml_mapping(path, StudyError)


def same_person(a, b) -> bool:
    """Whether two participant ids of a ``session.yaml`` name one person: the same once spaces
    around them and case are set aside, and numbers read as numbers (``1`` and ``'01'``)."""
    x, y = (str(v).strip().casefold() for v in (a, b))
    if x.isdecimal() and y.isdecimal() and x.isascii() and y.isascii():
        return int(x) == int(y)
    return x == y


def _frame_order(path: Path) -> tuple:
    return (0, int(path.stem), "") if path.stem.isdecimal() and path.stem.isascii() else (1, 0, path.stem)


@dataclass(frozen=True)
class Session:
    """One recording: its folder, who gives and who receives, and whether its frames are stored
    mirrored (``session.yaml``'s ``mirrored``; None: the source's default,
    :func:`~handoverlib.study.sources.frames_mirrored`)."""

    name: str
    folder: Path
    giver: str
    receiver: str
    mirrored: bool | None = None

    def frames(self) -> list[Path]:
        """The session's colour frames in order."""
        return sorted((self.folder / "rgb").glob("*.jpg"))


def depth_of(registered: Path) -> Path:
    """The raw depth file of a registered colour capture: ``<shot>/registered/<n>.jpg`` has its
    depth at ``<shot>/depth/<n>`` (the Kinect captures' layout, the thesis's and the twin's)."""
    registered = Path(registered)
    return registered.parent.parent / "depth" / registered.stem


@dataclass(frozen=True)
class Study:
    """A study folder; parts are read when first asked for."""

    root: Path

    def __post_init__(self):
        object.__setattr__(self, "root", Path(self.root))     # a str is taken too, as by open()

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
            mirrored = meta.get("mirrored")
            out.append(Session(folder.name, folder, str(meta.get("giver", "")).strip(),
                               str(meta.get("receiver", "")).strip(), mirrored if isinstance(mirrored, bool) else None))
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
        """Object name -> (registered colour, raw depth) pairs; ``split`` is "train", "test" or
        "test-tagged" (a twin's test captures shot again with the objects' tags on)."""
        if split not in CAPTURE_FOLDERS:
            raise StudyError(f"no capture split {split!r}: use {', '.join(CAPTURE_FOLDERS)}")
        folder = self.root / CAPTURE_FOLDERS[split]
        out = {}
        for obj in sorted(p for p in folder.glob("*") if p.is_dir()):
            pairs = [(c, depth_of(c)) for c in sorted((obj / "registered").glob("*.jpg"), key=_frame_order)]
            out[obj.name.replace("-", " ")] = pairs
        return out
