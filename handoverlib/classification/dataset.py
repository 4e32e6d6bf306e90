"""The classification data set: augmented RG-D images, balancing and folds (thesis 3.4, 4.2).

An image set is a table with one row per image and a parallel ``uint8`` array
(N, 227, 227, 3) (RG-D, channel 0 = depth, see :mod:`handoverlib.rgbd`). Columns:

``photo``   source photograph, ``"<object>/<capture>"``: every augmented copy of one photograph
            shares it
``object``  object name
``class``   handover class (from the clustering, or the labels of the test objects)
``copy``    augmentation index within the photograph (0 = the plain crop by default)
plus how it was made: ``method`` (tag or depth location), ``centre_x``, ``centre_y`` (unmirrored
capture px), ``flip``, ``angle_deg``, ``dx``, ``dy``, ``jpeg_quality`` (0: no JPEG round trip).

Row indices returned by :func:`balance` and :func:`split_folds` are **positions** (for
``table.iloc`` / ``images[...]``), not index labels.

Two facts of the thesis reproduced as switches:

* balancing equalised images per class and per object, not the number of objects per class; its
  conclusion asks for the latter (``by="objects"``);
* its folds cut the augmented copies of one photograph across training and validation
  (``leakage_free=False``), which makes validation accuracy a near-duplicate test. The default
  splits by photograph.
"""
from __future__ import annotations

import logging
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd
from sklearn.model_selection import KFold, StratifiedGroupKFold
from tqdm.auto import tqdm

from handoverlib.classification.augment import AugmentConfig, augment_with, sample_params
from handoverlib.errors import DatasetError, HandoverError
from handoverlib.frames.objects import ReferenceObject
from handoverlib.rgbd.prepare import PREPARED_SIZE, rgd_full
from handoverlib.rgbd.capture import RGBDCapture, read_capture
from handoverlib.rgbd.locate import locate_in_capture
from handoverlib.study.layout import Study
from handoverlib.frames.tags import TagDetector

log = logging.getLogger(__name__)

BalanceBy = Literal["class_and_object", "objects"]
CaptureSource = Study | Mapping[str, Sequence[tuple[Path, Path] | RGBDCapture]]
COLUMNS = ("photo", "object", "class", "copy", "method", "centre_x", "centre_y", "flip", "angle_deg", "dx", "dy",
           "jpeg_quality")


@dataclass(frozen=True)
class ImageSet:
    """Images and their table (row ``i`` describes ``images[i]``); ``rejected``: photo, reason."""

    table: pd.DataFrame
    images: np.ndarray = field(repr=False)
    rejected: pd.DataFrame = field(default_factory=lambda: pd.DataFrame(columns=["photo", "reason"]))

    def __len__(self) -> int:
        return len(self.table)

    def subset(self, rows: Sequence[int] | np.ndarray) -> ImageSet:
        """The rows at positions ``rows`` (e.g. from :func:`balance`), table index reset."""
        rows = np.asarray(rows, dtype=np.intp)
        return ImageSet(self.table.iloc[rows].reset_index(drop=True), self.images[rows], self.rejected)


# ----------------------------------------------------------------------------- building
def _captures_of(source, split: str) -> tuple[Mapping[str, Sequence], Mapping[int, ReferenceObject] | None]:
    if isinstance(source, Study):
        try:
            references = source.objects
        except HandoverError as exc:
            log.warning("no reference objects (%s): locating by depth only", exc)
            references = None
        return source.captures(split), references
    return source, None


def _photo_name(obj: str, item) -> str:
    return (item.name or obj) if isinstance(item, RGBDCapture) else f"{obj}/{Path(item[0]).stem}"


def _photo(obj: str, item) -> tuple[str, RGBDCapture]:
    name = _photo_name(obj, item)
    return name, item if isinstance(item, RGBDCapture) else read_capture(*item, name=name)


def _rows(photo: str, obj: str, cls: str, loc, params) -> list[dict]:
    return [{"photo": photo, "object": obj, "class": cls, "copy": i, "method": loc.method,
             "centre_x": float(loc.centre[0]), "centre_y": float(loc.centre[1]), **p.to_dict()}
            for i, p in enumerate(params)]


def build_image_set(source: CaptureSource, classes: Mapping[str, str],
                    config: AugmentConfig = AugmentConfig(), rng: np.random.Generator | int | None = 0, *,
                    references: Mapping[int, ReferenceObject] | None = None, detector: TagDetector | None = None,
                    split: str = "train", size: int = PREPARED_SIZE, depth_method: str = "max",
                    progress: bool = True) -> ImageSet:
    """Locate, convert to RG-D and augment every photograph of the objects in ``classes``.

    Parameters
    ----------
    source : Study or mapping object -> captures
        A :class:`~handoverlib.study.Study` (its ``captures(split)`` and reference objects) or a
        mapping from object name to ``(colour path, depth path)`` pairs or :class:`RGBDCapture`\\ s.
    classes : mapping object -> class
        The class of each object (the clustering's assignment). Objects not in it are left out
        (the thesis dropped its single-object classes this way).
    config : AugmentConfig
        Copies per photograph, flips, rotations, jitter.
    rng : Generator or int
        Seed of the augmentation; each photograph gets its own child generator, so the images of
        one photograph do not depend on the others.
    references, detector
        Reference objects and a tag detector for
        :func:`~handoverlib.rgbd.locate.locate_in_capture`; only the reference with the
        photographed object's name is used. Without them: depth only.
    size : int
        Output side, px; the crop is taken at the capture's native scale.
    depth_method : {"max", "table"}
        Depth normalisation (:func:`~handoverlib.rgbd.prepare.normalise_depth`).
    progress : bool
        Show a tqdm bar over photographs.

    A photograph where no object is found is recorded in ``rejected``, not raised.

    Raises
    ------
    DatasetError
        No image could be made.
    """
    captures, study_refs = _captures_of(source, split)
    references = references if references is not None else study_refs
    wanted = [(obj, item) for obj, items in captures.items() if obj in classes for item in items]
    missing = sorted(set(classes) - set(captures))
    if missing:
        log.warning("no captures of %s", ", ".join(missing))
    children = np.random.default_rng(rng).spawn(len(wanted))
    rows, images, rejected = [], [], []
    for (obj, item), child in tqdm(list(zip(wanted, children)), desc="RG-D images", unit="photo",
                                   disable=not progress):
        # the test objects have no reference of their own (a namesake training object's is not theirs)
        refs = {t: r for t, r in (references or {}).items() if r.name == obj} if split == "train" else {}
        try:
            photo, capture = _photo(obj, item)
            loc = locate_in_capture(capture, refs, detector)
        except HandoverError as exc:           # unreadable, wrong size, no object found: recorded
            photo = _photo_name(obj, item)
            log.info("%s rejected: %s", photo, exc)
            rejected.append({"photo": photo, "reason": str(exc)})
            continue
        full = rgd_full(capture, depth_method, centre=loc.centre, window=size)
        params = sample_params(config.copies, child, config)
        images.append(augment_with(full, params, centre=loc.centre, size=size, config=config))
        rows += _rows(photo, obj, classes[obj], loc, params)
    if not rows:
        raise DatasetError(f"no images made from {len(wanted)} photographs of {len(classes)} classes")
    log.info("%d images from %d photographs (%d rejected)", len(rows), len(wanted) - len(rejected), len(rejected))
    return ImageSet(pd.DataFrame(rows, columns=list(COLUMNS)), np.concatenate(images),
                    pd.DataFrame(rejected, columns=["photo", "reason"]))


# ----------------------------------------------------------------------------- balancing
def _check_classes(table: pd.DataFrame, classes: Sequence[str] | None) -> list[str]:
    if len(table) == 0:
        raise DatasetError("cannot balance an empty table")
    if table["class"].isna().any():
        raise DatasetError(f"{int(table['class'].isna().sum())} images have no class")
    present = sorted(table["class"].unique())
    if classes is None:
        return present
    empty = [c for c in classes if c not in present]
    if empty:
        raise DatasetError(f"class(es) {empty} have no images (present: {present})")
    return list(classes)


def _take(rows: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.choice(rows, size=n, replace=False) if n < len(rows) else rows


def balance(table: pd.DataFrame, by: BalanceBy = "class_and_object", rng: np.random.Generator | int | None = 0,
            *, classes: Sequence[str] | None = None) -> np.ndarray:
    """Row positions of a balanced subset, sorted.

    Parameters
    ----------
    table : DataFrame
        With columns ``object`` and ``class``.
    by : {"class_and_object", "objects"}
        ``"class_and_object"`` (the thesis): every object is cut down to the smallest object's
        number of images, then every class to the smallest class's total, taken evenly from its
        objects (the remainder, when it does not divide, goes to randomly chosen objects). Equal
        images per class, equal images per object within a class; a class with more objects still
        has more *kinds* of image (the bias of Table 4.6).
        ``"objects"`` (what the thesis's conclusion asks for): every class keeps as many objects as
        the class with fewest (randomly chosen: filter the table first for a hand-made choice,
        as the thesis did when it dropped the scalpel and the pen), then every object the smallest
        object's number of images: equal objects per class and equal images per object and class.
    rng : Generator or int
        Which images (and objects) are kept.
    classes : sequence of str, optional
        The classes expected; one without images is an error.

    Raises
    ------
    DatasetError
        An empty table, an image without class, or an expected class without images.
    """
    classes = _check_classes(table, classes)
    table = table.reset_index(drop=True)          # index = row position
    table = table[table["class"].isin(classes)]
    rng = np.random.default_rng(rng)
    groups = {(c, o): g.index.to_numpy() for (c, o), g in table.groupby(["class", "object"], sort=True)}
    per_class = {c: sorted(o for cc, o in groups if cc == c) for c in classes}
    if by == "objects":
        k = min(len(v) for v in per_class.values())
        per_class = {c: sorted(rng.choice(v, size=k, replace=False).tolist()) for c, v in per_class.items()}
        m = min(len(groups[c, o]) for c, v in per_class.items() for o in v)
        quota = {(c, o): m for c, v in per_class.items() for o in v}
    elif by == "class_and_object":
        m = min(len(r) for r in groups.values())
        total = min(len(v) * m for v in per_class.values())
        quota = {}
        for c, objs in per_class.items():
            base, extra = divmod(total, len(objs))
            lucky = set(rng.choice(objs, size=extra, replace=False).tolist()) if extra else set()
            quota.update({(c, o): base + (o in lucky) for o in objs})
    else:
        raise ValueError(f"unknown balancing {by!r}: use 'class_and_object' or 'objects'")
    keep = [_take(groups[key], n, rng) for key, n in sorted(quota.items())]
    return np.sort(np.concatenate(keep)) if keep else np.zeros(0, np.intp)


def counts(table: pd.DataFrame, rows: Sequence[int] | None = None) -> pd.DataFrame:
    """Images per (class, object) of ``table`` (or of its ``rows``), for checking a balance."""
    t = table if rows is None else table.iloc[np.asarray(rows, np.intp)]
    return t.groupby(["class", "object"]).size().rename("images").reset_index()


# ----------------------------------------------------------------------------- folds
def split_folds(table: pd.DataFrame, k: int = 5, *, leakage_free: bool = True,
                seed: int = 0) -> list[tuple[np.ndarray, np.ndarray]]:
    """``k`` (train positions, validation positions) pairs for cross-validation.

    Parameters
    ----------
    table : DataFrame
        With ``photo`` and ``class`` columns (e.g. a balanced subset, index reset).
    k : int
        Number of folds (the thesis: 5).
    leakage_free : bool
        ``True`` (default): split by source photograph, stratified by class
        (:class:`~sklearn.model_selection.StratifiedGroupKFold` with ``groups=photo``): no
        augmented copy of a validation photograph is in training. ``False``: the thesis's split,
        a shuffled :class:`~sklearn.model_selection.KFold` over images, which puts copies of one
        photograph on both sides.
    seed : int
        Shuffling seed.

    Raises
    ------
    DatasetError
        Fewer photographs (or, for the thesis split, images) than folds, or an empty fold.
    """
    if k < 2:
        raise DatasetError(f"need at least 2 folds, not {k}")
    if leakage_free:
        n_photos = table["photo"].nunique()
        if n_photos < k:
            raise DatasetError(f"{n_photos} photographs cannot make {k} leakage-free folds")
        splitter = StratifiedGroupKFold(n_splits=k, shuffle=True, random_state=seed)
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="The least populated class")
            folds = list(splitter.split(np.zeros(len(table)), table["class"].to_numpy(), table["photo"].to_numpy()))
    else:
        if len(table) < k:
            raise DatasetError(f"{len(table)} images cannot make {k} folds")
        folds = list(KFold(n_splits=k, shuffle=True, random_state=seed).split(np.zeros(len(table))))
    if any(len(v) == 0 or len(t) == 0 for t, v in folds):
        raise DatasetError(f"a fold came out empty: {[len(v) for _, v in folds]} validation images")
    return [(np.sort(t), np.sort(v)) for t, v in folds]


def leaked_photos(table: pd.DataFrame, train_idx: Sequence[int], val_idx: Sequence[int]) -> list[str]:
    """Photographs with images on both sides of a split (empty for a leakage-free split), sorted."""
    photos = table["photo"].to_numpy()
    both = set(photos[np.asarray(train_idx, np.intp)]) & set(photos[np.asarray(val_idx, np.intp)])
    return sorted(both)
