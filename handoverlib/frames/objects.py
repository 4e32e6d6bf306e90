"""Reference objects: the thesis's ``objects.db``, reference images and masks.

Conventions
-----------
* Reference images and masks are stored **mirrored** (as the Kinect saw them); they are flipped
  horizontally on reading, and every coordinate here (tag corners, centres) is in the flipped
  image, in pixels, x to the right and y down.
* ``objects.db`` holds one line per object::

      path:tag_id:(x0,y0)(x1,y1)(x2,y2)(x3,y3):(tag_cx,tag_cy):(obj_cx,obj_cy)

  with the corners in the AprilTag library's order. The path is relative to wherever the db was
  written (the thesis used its repository root); it is resolved by file name next to the db.
* Masks are JPEG: a pixel is object when its grey value is above 155.
"""
from __future__ import annotations

import logging
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from handoverlib import thesis
from handoverlib.errors import HandoverError, ObjectsDatabaseError
from handoverlib.files import write_text_atomically
from handoverlib.imageio import decode_image, read_bounded, read_image, write_image

log = logging.getLogger(__name__)

AreaMethod = Literal["contour", "bounding-box"]

_POINT = r"\(\s*([-+0-9.eE]+)\s*,\s*([-+0-9.eE]+)\s*\)"
_LINE = re.compile(rf"^(?P<path>[^:]+):(?P<tag>\d+):(?P<corners>(?:{_POINT}){{4}}):"
                   rf"(?P<tag_centre>{_POINT}):(?P<centre>{_POINT})\s*$")


@dataclass(frozen=True)
class ObjectRecord:
    """One line of ``objects.db``.

    Attributes
    ----------
    path : str
        Image path as written in the db (only its file name is used to find the image).
    tag_id : int
        AprilTag id on the object.
    tag_corners : ndarray, shape (4, 2)
        Tag corners in the flipped reference image, px, AprilTag order.
    tag_centre : ndarray, shape (2,)
        Tag centre, px.
    centre : ndarray, shape (2,)
        Object centre of mass, px (the thesis stores it rounded to whole pixels).
    """

    path: str
    tag_id: int
    tag_corners: np.ndarray
    tag_centre: np.ndarray
    centre: np.ndarray


@dataclass(frozen=True)
class MaskProperties:
    """Shape of an object mask, from its largest external contour (px, px²)."""

    centre: np.ndarray          # centre of mass from image moments, (x, y)
    contour_area: float         # cv2.contourArea of the largest contour (the thesis's text)
    bbox_area: float            # w x h of its bounding box (the thesis's code)
    diagonal: float             # diagonal of the bounding box
    bbox: tuple[int, int, int, int]  # x, y, w, h
    contour: np.ndarray = field(repr=False)

    def area(self, method: AreaMethod = "contour") -> float:
        """Object area by ``method``: ``"contour"`` (text, default) or ``"bounding-box"`` (code)."""
        if method == "contour":
            return self.contour_area
        if method == "bounding-box":
            return self.bbox_area
        raise ValueError(f"unknown area method {method!r}: use 'contour' or 'bounding-box'")


@dataclass(frozen=True)
class ReferenceObject:
    """A reference object: its ground-truth pose image, mask and tag, flipped (unmirrored).

    ``image`` is BGR ``uint8``; ``mask`` is ``uint8`` with 0 (background) and 255 (object).
    """

    tag_id: int
    name: str
    image: np.ndarray = field(repr=False)
    mask: np.ndarray = field(repr=False)
    tag_corners: np.ndarray
    tag_centre: np.ndarray
    db_centre: np.ndarray
    shape: MaskProperties = field(repr=False)
    image_path: Path | None = None
    code_shape: MaskProperties | None = field(default=None, repr=False)

    @property
    def author_shape(self) -> MaskProperties:
        """The mask's shape as the author's Python measured it (:func:`author_mask_properties`);
        ``shape`` when the object was built without it."""
        return self.code_shape if self.code_shape is not None else self.shape

    @property
    def centre(self) -> np.ndarray:
        """Centre of mass of the mask's largest contour in the flipped image, px (x, y).

        The thesis's own ``objects.db`` stores centres measured on the *mirrored*, unthresholded
        mask (see :func:`thesis_db_centre`): x is mirrored and thin objects move by up to 5 px.
        ``db_centre`` keeps the stored value for the ``thesis-code`` features.
        """
        return self.shape.centre

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) of the reference image, px."""
        return self.image.shape[1], self.image.shape[0]


#: Largest ``objects.db`` read, bytes (the thesis's is 1.6 kB).
MAX_DB_BYTES = 1024 * 1024


def _parse_point(text: str, where: str) -> np.ndarray:
    try:
        values = np.array([float(v) for v in re.findall(r"[-+0-9.eE]+", text)], dtype=np.float64)
    except ValueError:
        values = np.array([np.nan])
    if not np.all(np.isfinite(values)):
        raise ObjectsDatabaseError(f"{where}: not a point of finite numbers: {text[:40]!r}")
    return values


def parse_objects_line(line: str, *, where: str = "objects.db") -> ObjectRecord:
    """Parse one ``objects.db`` line; raise :class:`ObjectsDatabaseError` naming ``where``.

    Only the file name of the image path is kept: ``../../etc/passwd`` names ``passwd`` next to
    the db, and a name without an image extension is refused.
    """
    match = _LINE.match(line.strip())
    if not match:
        raise ObjectsDatabaseError(f"{where}: not an objects.db line: {line.strip()[:80]!r}")
    name = Path(match["path"].replace("\\", "/")).name
    if Path(name).suffix.lower() not in (".jpg", ".jpeg", ".png"):
        raise ObjectsDatabaseError(f"{where}: the image path {match['path'][:80]!r} is not a .jpg or .png file")
    corners = _parse_point(match["corners"], where).reshape(4, 2)
    return ObjectRecord(path=match["path"], tag_id=int(match["tag"]), tag_corners=corners,
                        tag_centre=_parse_point(match["tag_centre"], where),
                        centre=_parse_point(match["centre"], where))


def read_objects_db(path: str | Path) -> list[ObjectRecord]:
    """Read every record of an ``objects.db`` file, in file order.

    Raises
    ------
    ObjectsDatabaseError
        Missing file, not a regular file or larger than :data:`MAX_DB_BYTES`, not UTF-8 text, a
        malformed line (its number is named) or a tag id listed twice.
    """
    path = Path(path)
    data = read_bounded(path, MAX_DB_BYTES, error=ObjectsDatabaseError)
    try:
        lines = data.decode("utf-8-sig").splitlines()
    except UnicodeDecodeError as exc:
        raise ObjectsDatabaseError(f"{path}: not UTF-8 text (byte {exc.start}): is it an objects.db?") from exc
    records = [parse_objects_line(line, where=f"{path}:{n}")
               for n, line in enumerate(lines, start=1) if line.strip()]
    if not records:
        raise ObjectsDatabaseError(f"{path}: lists no object")
    seen: set[int] = set()
    for record in records:
        if record.tag_id in seen:
            raise ObjectsDatabaseError(f"{path}: tag {record.tag_id} is listed twice")
        seen.add(record.tag_id)
    return records


def _fmt(value: float) -> str:
    return format(float(value), ".6g")   # what the thesis's C++/Python streams wrote


def format_objects_line(record: ObjectRecord) -> str:
    """One ``objects.db`` line for ``record`` (object centre written as whole pixels, like the thesis)."""
    corners = "".join(f"({_fmt(x)},{_fmt(y)})" for x, y in record.tag_corners)
    tag_centre = f"({_fmt(record.tag_centre[0])},{_fmt(record.tag_centre[1])})"
    centre = f"({int(round(record.centre[0]))},{int(round(record.centre[1]))})"
    return f"{record.path}:{record.tag_id}:{corners}:{tag_centre}:{centre}"


def write_objects_db(records: list[ObjectRecord], path: str | Path) -> None:
    """Write ``records`` as an ``objects.db`` file in the thesis's format."""
    write_text_atomically(path, "".join(format_objects_line(r) + "\n" for r in records))


def binarize_mask(mask: np.ndarray, threshold: int = thesis.MASK_THRESHOLD) -> np.ndarray:
    """Grey (JPEG) mask -> ``uint8`` 0/255: object where the value is above ``threshold``."""
    if mask.ndim == 3:
        mask = cv2.cvtColor(mask, cv2.COLOR_BGR2GRAY)
    return np.where(mask > threshold, 255, 0).astype(np.uint8)


def largest_contour(binary: np.ndarray) -> np.ndarray | None:
    """Largest external contour of a 0/255 image by area, or ``None`` when there is none."""
    contours, _ = cv2.findContours(binary, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    if not contours:
        return None
    return max(contours, key=cv2.contourArea)


def mirrored_centre(centre: np.ndarray, width: int) -> np.ndarray:
    """A point's coordinates in the mirrored image of ``width`` px: ``(width - 1 - x, y)``."""
    return np.array([width - 1 - centre[0], centre[1]], np.float64)


def thesis_db_centre(stored_mask: np.ndarray) -> np.ndarray:
    """The object centre as the thesis's ``objects.db`` holds it, recomputed from a mask file.

    Reverse-engineered from the published db (it reproduces all 15 stored centres within 1.5 px):
    the author took the mask as stored (mirrored, not flipped) and unthresholded (any grey
    value above 0 is object), the moments of its largest contour, truncated to whole pixels.
    ``stored_mask`` is the grey mask exactly as read from disk.
    """
    return np.floor(mask_properties(binarize_mask(stored_mask, 0)).centre)


def author_mask_properties(stored_mask: np.ndarray) -> MaskProperties:
    """The mask's shape as the author's Python (``handoverdata/object.py``) measured it.

    The mask file read in colour, flipped, converted to grey and **not thresholded** (every grey
    level above 0 is object); the largest contour's bounding box gives the area (``w x h``) and
    the diagonal, and its centroid truncated to whole pixels the centre. ``stored_mask`` is the
    file as decoded in colour (BGR), still mirrored.
    """
    grey = cv2.cvtColor(cv2.flip(stored_mask, 1), cv2.COLOR_BGR2GRAY) if stored_mask.ndim == 3 else cv2.flip(stored_mask, 1)
    shape = mask_properties(binarize_mask(grey, 0))
    return replace(shape, centre=np.trunc(shape.centre))


def mask_properties(mask: np.ndarray) -> MaskProperties:
    """Centre of mass, areas and diagonal of a binary mask's largest contour.

    Raises
    ------
    ObjectsDatabaseError
        The mask is empty (no object pixel).
    """
    contour = largest_contour(mask)
    if contour is None or cv2.contourArea(contour) <= 0:
        raise ObjectsDatabaseError("object mask is empty: no contour above the threshold")
    moments = cv2.moments(contour)
    centre = np.array([moments["m10"] / moments["m00"], moments["m01"] / moments["m00"]])
    x, y, w, h = cv2.boundingRect(contour)
    return MaskProperties(centre=centre, contour_area=float(cv2.contourArea(contour)),
                          bbox_area=float(w * h), diagonal=float(np.hypot(w, h)),
                          bbox=(x, y, w, h), contour=contour)


def _resolve(db_dir: Path, record_path: str, suffix: str = "") -> Path:
    name = Path(record_path.replace("\\", "/")).name
    if suffix:
        name = f"{Path(name).stem}{suffix}{Path(name).suffix}"
    return db_dir / name


class ObjectLibrary(Mapping[int, ReferenceObject]):
    """The reference objects of a study, by tag id (a read-only mapping)."""

    def __init__(self, objects: Mapping[int, ReferenceObject]):
        self._objects = dict(objects)

    def __getitem__(self, tag_id: int) -> ReferenceObject:
        return self._objects[tag_id]

    def __iter__(self) -> Iterator[int]:
        return iter(self._objects)

    def __len__(self) -> int:
        return len(self._objects)

    def __repr__(self) -> str:
        names = ", ".join(f"{t}:{o.name}" for t, o in self._objects.items())
        return f"ObjectLibrary({names})"


def load_objects(db_path: str | Path, names: Mapping[int, str] | None = None,
                 *, mask_threshold: int = thesis.MASK_THRESHOLD) -> ObjectLibrary:
    """Load ``objects.db`` with its reference images ``<tag>.jpg`` and masks ``<tag>_mask.jpg``.

    Parameters
    ----------
    db_path : path-like
        The ``objects.db`` file, or the folder holding it.
    names : mapping, optional
        Tag id -> object name; defaults to the thesis's names, then ``"tag-<id>"``.
    mask_threshold : int
        Grey level above which a mask pixel is object.
    """
    db_path = Path(db_path)
    if db_path.is_dir():
        db_path = db_path / "objects.db"
        if not db_path.exists():
            raise ObjectsDatabaseError(f"{db_path.parent}: an objects folder needs an objects.db (none there)")
    elif not db_path.exists():
        raise ObjectsDatabaseError(f"{db_path}: no such objects folder or objects.db file")
    names = {**thesis.TRAINING_OBJECTS, **(names or {})}
    objects = {}
    for record in read_objects_db(db_path):
        image_path = _resolve(db_path.parent, record.path)
        mask_path = _resolve(db_path.parent, record.path, "_mask")
        try:
            image = read_image(image_path, mirrored=True)
            mask_bytes = read_bounded(mask_path)
            grey = cv2.flip(decode_image(mask_bytes, name=str(mask_path), grayscale=True), 1)
            mask = binarize_mask(grey, mask_threshold)
            shape = mask_properties(mask)
            # the author's C++ reads the mask grey, its Python in colour: one read, both decodes
            code_shape = author_mask_properties(decode_image(mask_bytes, name=str(mask_path)))
        except (HandoverError, cv2.error) as exc:
            raise ObjectsDatabaseError(f"{db_path}: object {record.tag_id}: {exc}") from exc
        if mask.shape != image.shape[:2]:
            raise ObjectsDatabaseError(f"{db_path}: object {record.tag_id}: mask {mask.shape} "
                                       f"and image {image.shape[:2]} differ in size")
        objects[record.tag_id] = ReferenceObject(
            tag_id=record.tag_id, name=names.get(record.tag_id, f"tag-{record.tag_id}"),
            image=image, mask=mask, tag_corners=record.tag_corners, tag_centre=record.tag_centre,
            db_centre=record.centre, shape=shape, image_path=image_path, code_shape=code_shape)
    log.info("loaded %d reference objects from %s", len(objects), db_path)
    return ObjectLibrary(objects)


def save_reference_object(folder: str | Path, tag_id: int, image: np.ndarray,
                          mask: np.ndarray) -> tuple[Path, Path]:
    """Write ``<tag>.jpg`` and ``<tag>_mask.jpg`` into ``folder``, mirrored like the thesis's."""
    folder = Path(folder)
    image_path, mask_path = folder / f"{tag_id}.jpg", folder / f"{tag_id}_mask.jpg"
    write_image(image_path, image, mirrored=True)
    write_image(mask_path, mask, mirrored=True)
    return image_path, mask_path


def record_from_reference(tag_id: int, image: np.ndarray, mask: np.ndarray, detector,
                          path: str | None = None) -> ObjectRecord:
    """The ``objects.db`` record of a flipped reference image, by detecting its tag.

    Raises
    ------
    ObjectsDatabaseError
        The image does not show exactly the tag ``tag_id``, or the mask is empty.
    """
    found = [d for d in detector.detect(image) if d.tag_id == tag_id]
    if len(found) != 1:
        raise ObjectsDatabaseError(f"reference image of tag {tag_id}: found {len(found)} such tags")
    return ObjectRecord(path=path or f"{tag_id}.jpg", tag_id=tag_id, tag_corners=found[0].corners,
                        tag_centre=found[0].centre, centre=mask_properties(mask).centre)


def write_object_library(folder: str | Path, references: Mapping[int, tuple[np.ndarray, np.ndarray]],
                         detector) -> Path:
    """Write flipped reference ``(image, mask)`` pairs as a thesis-format object folder.

    Images and masks are stored mirrored, and ``objects.db`` is made by detecting each tag with
    ``detector``, the way the thesis made its own. Returns the db path.
    """
    folder = Path(folder)
    records = []
    for tag_id, (image, mask) in references.items():
        save_reference_object(folder, tag_id, image, mask)
        records.append(record_from_reference(tag_id, image, mask, detector))
    db = folder / "objects.db"
    write_objects_db(records, db)
    return db
