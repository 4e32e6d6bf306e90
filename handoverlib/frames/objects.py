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


# ----------------------------------------------------------------------------- the tag's label
#: The white margin printed round a tag's black square, as a share of the square's side (the
#: one-cell quiet zone of an 8-cell tag36h11 square).
TAG_QUIET_ZONE = 1 / 8


def label_region(shape: tuple[int, ...], tag_corners, quiet_zone: float = TAG_QUIET_ZONE,
                 slack: float = 0.06) -> np.ndarray:
    """A tag's label in an image of ``shape``, 0/255: its black square ``tag_corners`` (4, 2 px)
    widened by ``quiet_zone`` of its side each way (the printed margin), and by ``slack`` of it
    more (at least 2 px) for a label cut or stuck a little off and the mask's soft edge."""
    corners = np.asarray(tag_corners, np.float64).reshape(4, 2)
    centre = corners.mean(axis=0)
    region = np.zeros(shape[:2], np.uint8)
    cv2.fillConvexPoly(region, np.round(centre + (corners - centre) * (1 + 2 * quiet_zone)).astype(np.int32), 255)
    side = float(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1).mean())
    margin = max(2, int(round(slack * side)))
    return cv2.dilate(region, np.ones((2 * margin + 1, 2 * margin + 1), np.uint8))


def untagged_silhouette(mask: np.ndarray, tag_corners, quiet_zone: float = TAG_QUIET_ZONE,
                        slack: float = 0.06, reach: int = 3) -> np.ndarray:
    """A reference object's silhouette with its tag's label taken off: the shape a new object,
    which carries no tag, is compared with.

    A tag's label is part of a reference mask, and on a thin tool it is the widest thing on it:
    left in, it would teach that the handle end (where tags sit) is the wide one. The label (the
    tag's black square ``tag_corners`` widened by ``quiet_zone`` of its side on each side, and
    by ``slack`` of it more for a label cut or stuck a little off, and the mask's soft edge: the
    thesis's labels measure 1.29-1.38 sides across) is cleared, and in each of its rows the
    object is drawn again between the edges it has in the nearest row just above and just below
    the label: each run of object pixels interpolated linearly to its match on the other side
    when both rows have as many runs (two handles pass under the label as two), else each side's
    runs carried to the label's middle; one side's where the label sits at the object's end (the object then
    keeps its length through the label). Nothing is drawn outside the tagged mask, and a label
    that lies wholly inside the object leaves the mask as it was.

    Parameters
    ----------
    mask : ndarray, uint8
        0/255 silhouette in the reference pose (the object upright, its length along y).
    tag_corners : array-like, shape (4, 2)
        The tag's black square, px (x, y) in ``mask``.
    quiet_zone : float
        Width of the label's margin round the square, as a share of the square's side.
    slack : float
        What is cleared beyond the label on each side, as a share of the square's side (at least 2 px).
    reach : int
        How many rows beyond the label the object's edges are looked for.

    Returns
    -------
    ndarray, uint8
        The 0/255 silhouette, the shape of ``mask``.

    Raises
    ------
    ValueError
        ``mask`` is not one channel, or ``tag_corners`` not four (x, y) points.
    """
    corners = np.asarray(tag_corners, np.float64)
    if corners.shape != (4, 2) or np.ndim(mask) != 2:
        raise ValueError(f"a one-channel mask and four (x, y) tag corners are needed, not a mask of shape "
                         f"{np.shape(mask)} and corners of shape {corners.shape}")
    region = label_region(mask.shape, corners, quiet_zone, slack) > 0
    region &= mask > 0                     # nothing is drawn where the tagged mask has no object
    body = (mask > 0) & ~region
    rows = np.flatnonzero(region.any(axis=1))
    out = body.copy()
    if rows.size:
        cols = np.flatnonzero(region.any(axis=0))
        above = _runs_near(body, range(rows[0] - 1, rows[0] - 1 - reach, -1), cols)
        below = _runs_near(body, range(rows[-1] + 1, rows[-1] + 1 + reach), cols)
        for i, y in enumerate(rows):
            share = (i + 1) / (rows.size + 1)
            for left, right in _runs_between(above, below, share):
                out[y, left:right + 1] |= region[y, left:right + 1]
    return np.where(out, 255, 0).astype(np.uint8)


def _runs_near(body: np.ndarray, ys, cols: np.ndarray) -> np.ndarray | None:
    """The runs (first, last column) of object pixels over ``cols`` in the first of ``ys`` that has any."""
    for y in ys:
        if not 0 <= y < body.shape[0]:
            continue
        inside = np.concatenate([[False], body[y, cols[0]:cols[-1] + 1], [False]]).astype(np.int8)
        change = np.flatnonzero(np.diff(inside))
        if change.size:
            return cols[0] + np.stack([change[0::2], change[1::2] - 1], axis=1)
    return None


def _runs_between(above: np.ndarray | None, below: np.ndarray | None, share: float) -> np.ndarray:
    """The runs ``share`` of the way from ``above`` to ``below`` (see :func:`untagged_silhouette`)."""
    if above is None or below is None:
        runs = above if below is None else below
        return np.zeros((0, 2), int) if runs is None else runs
    if len(above) == len(below):
        return np.round(above + share * (below - above)).astype(int)
    return above if share < 0.5 else below
