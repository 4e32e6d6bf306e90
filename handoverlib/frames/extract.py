"""One frame of a handover recording -> one observation, or a rejection with its reason.

The stages (tags -> geometry -> grasp -> features) are chained once, in :func:`analyse_frame`;
:func:`extract_frame` (the ``handover extract-frame`` command) and the study extraction (the
samples table) both call it. Anything wrong with the frame is returned as a :class:`Rejection`,
never raised, so a recording with one bad frame keeps all the others.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, Union

import numpy as np

from handoverlib import thesis
from handoverlib.config import Validated, bounded
from handoverlib.errors import DegenerateHomographyError, UnreadableImageError
from handoverlib.frames.features import HandoverFeatures, handover_features
from handoverlib.frames.geometry import Convention, check_convention, crop_around, fit_homography, object_rotation
from handoverlib.frames.grasp import Grasp, SkinRange, grasp_from_contour, object_in_reference_pose, skin_regions
from handoverlib.imageio import read_image
from handoverlib.frames.objects import ObjectLibrary, ReferenceObject
from handoverlib.frames.tags import Roi, TagDetection, detect_in_roi, detect_masked_full_frame


class RejectionReason(str, enum.Enum):
    """Why a frame gave no observation."""

    UNREADABLE_IMAGE = "unreadable-image"
    FRAME_SIZE_DIFFERS = "frame-size-differs"          # a session's frame of another size than its others
    FRAME_TOO_SMALL = "frame-too-small"
    NO_TAG_IN_ROI = "no-tag-in-roi"
    MULTIPLE_TAGS_IN_ROI = "multiple-tags-in-roi"
    UNKNOWN_TAG = "unknown-tag"
    DEGENERATE_HOMOGRAPHY = "degenerate-homography"
    NO_SKIN = "no-skin"
    CROP_OUTSIDE_FRAME = "crop-outside-frame"          # thesis-code: the author's crop cannot pad
    NO_TAG_IN_CROP = "no-tag-in-crop"                  # thesis-code: the second detection failed
    NO_OBJECT_FOUND = "no-object-found"                # tag-free observation: no known object held in the ROI
    AMBIGUOUS_POSE = "ambiguous-pose"                  # tag-free: another pose (a half turn) fits about as well


@dataclass(frozen=True)
class ExtractionConfig(Validated):
    """Settings of per-frame extraction (defaults: the thesis's, with the corrected conventions).

    Attributes
    ----------
    roi : Roi
        Handover region of interest (350x400 px, relative to the frame centre).
    crop_size : int
        Side of the square crop around the tag the mask is warped into, px.
    skin : SkinRange
        Skin colour range in YCrCb.
    min_grasp_area : float
        Smallest skin contour (px², reference pose) taken as a grasp; 0 keeps any, like the thesis.
    convention : {"corrected", "thesis-code"}
        Rotation method and feature definitions (see :mod:`handoverlib.frames.geometry` and
        :mod:`handoverlib.frames.features`).
    """

    roi: Roi = field(default_factory=Roi)
    crop_size: int = bounded(thesis.OBJECT_CROP, min=16, max=4096)
    skin: SkinRange = field(default_factory=SkinRange)
    min_grasp_area: float = bounded(0.0, min=0, max=4096 ** 2)
    convention: Convention = "corrected"

    def check(self):
        check_convention(self.convention)


@dataclass(frozen=True)
class Observation:
    """What one handover frame says: the tag, the pose, the grasp and the features.

    ``homography`` maps reference-image pixels to frame pixels; ``rotation`` is the in-plane
    rotation in radians (clockwise on screen is positive, y down).
    """

    tag: TagDetection
    object_name: str
    homography: np.ndarray
    rotation: float
    grasp: Grasp
    features: HandoverFeatures
    object_image: np.ndarray = field(repr=False)

    @property
    def rotation_degrees(self) -> float:
        return float(np.degrees(self.rotation))

    def to_dict(self) -> dict:
        return {"status": "observation", "object": self.object_name, "tag": self.tag.to_dict(),
                "homography": self.homography.round(6).tolist(),
                "rotation_degrees": round(self.rotation_degrees, 4),
                "grasp": self.grasp.to_dict(), "features": self.features.to_dict()}


@dataclass(frozen=True)
class Rejection:
    """A frame that gave no observation, with the reason and a readable detail."""

    reason: RejectionReason
    detail: str = ""
    tag: TagDetection | None = None

    def to_dict(self) -> dict:
        out = {"status": "rejected", "reason": self.reason.value, "detail": self.detail}
        if self.tag is not None:
            out["tag"] = self.tag.to_dict()
        return out


FrameResult = Union[Observation, Rejection]


class Detector(Protocol):
    def detect(self, image: np.ndarray) -> list[TagDetection]: ...


@dataclass(frozen=True)
class ObjectPose:
    """Where the object of a frame is: its tag, the crop around it and the reference -> crop pose.

    ``homography_crop`` maps reference-image pixels to crop pixels; ``rotation`` is the object's
    in-plane rotation in radians by the settings' convention.
    """

    tag: TagDetection
    crop: np.ndarray = field(repr=False)
    crop_origin: tuple[int, int]
    homography_crop: np.ndarray
    rotation: float

    @property
    def homography(self) -> np.ndarray:
        """Homography from reference-image pixels to frame pixels."""
        x0, y0 = self.crop_origin
        H = np.array([[1, 0, x0], [0, 1, y0], [0, 0, 1]], np.float64) @ self.homography_crop
        return H / H[2, 2]


def locate_object(frame: np.ndarray, objects: ObjectLibrary, detector: Detector,
                  settings: ExtractionConfig = ExtractionConfig(), *,
                  tags: list[TagDetection] | None = None) -> ObjectPose | Rejection:
    """Find the one known tag in the ROI of a flipped frame and the object's pose from it.

    ``"corrected"`` detects in the ROI cropped out of the frame, crops around the tag with zero
    padding and takes the pose from that detection. ``"thesis-code"`` does what ``handover.cpp``
    does: it detects in the full frame with everything outside the ROI blacked out, crops at the
    tag centre truncated to whole pixels (a crop leaving the frame aborted the author's program:
    ``crop-outside-frame``), detects again inside the crop and takes the pose from the first tag
    found there (none: ``no-tag-in-crop``, where the author's program aborted).

    ``tags``: the tags a caller already found in this frame's ROI (``"corrected"`` only: a
    windowed search of it, :func:`~handoverlib.frames.tags.detect_in_window`); None: detected here.

    Raises
    ------
    ValueError
        ``tags`` given with the ``"thesis-code"`` convention (its detection is the author's).
    """
    thesis_code = check_convention(settings.convention) == "thesis-code"
    if tags is not None and thesis_code:
        raise ValueError("the thesis-code convention detects as the author did: it takes no tags found elsewhere")
    try:
        if tags is None:
            tags = (detect_masked_full_frame if thesis_code else detect_in_roi)(detector, frame, settings.roi)
    except ValueError as exc:
        return Rejection(RejectionReason.FRAME_TOO_SMALL, str(exc))
    if not tags:
        return Rejection(RejectionReason.NO_TAG_IN_ROI)
    if len(tags) > 1:
        ids = ", ".join(str(t.tag_id) for t in tags)
        return Rejection(RejectionReason.MULTIPLE_TAGS_IN_ROI, f"tags {ids}")
    tag = tags[0]
    if tag.tag_id not in objects:
        return Rejection(RejectionReason.UNKNOWN_TAG, f"tag {tag.tag_id} is not in the objects db", tag)
    if thesis_code:
        located = _author_crop(frame, tag, objects, detector, settings.crop_size)
        if isinstance(located, Rejection):
            return located
        crop, origin, crop_tag = located
    else:
        crop, origin = crop_around(frame, tag.centre, settings.crop_size)
        crop_tag = tag.shifted(-origin[0], -origin[1])
    obj = objects[crop_tag.tag_id]
    try:
        H_crop = fit_homography(obj.tag_corners, crop_tag.corners)
    except DegenerateHomographyError as exc:
        return Rejection(RejectionReason.DEGENERATE_HOMOGRAPHY, str(exc), tag)
    theta = object_rotation(H_crop, obj.tag_centre, crop_tag.centre, settings.convention)
    return ObjectPose(tag=tag, crop=crop, crop_origin=origin, homography_crop=H_crop, rotation=theta)


def _author_crop(frame: np.ndarray, tag: TagDetection, objects: ObjectLibrary, detector: Detector,
                 size: int) -> tuple[np.ndarray, tuple[int, int], TagDetection] | Rejection:
    """``handover.cpp``'s ``extract_object``: the crop at the truncated tag centre and the tag
    detected again inside it (crop coordinates)."""
    # cv::Range(int(c - size/2), int(c + size/2)): truncation towards zero on both ends
    x0, y0 = int(tag.centre[0] - size / 2), int(tag.centre[1] - size / 2)
    x1, y1 = int(tag.centre[0] + size / 2), int(tag.centre[1] + size / 2)
    rows, cols = frame.shape[:2]
    if x0 < 0 or y0 < 0 or x1 > cols or y1 > rows or x1 - x0 != size or y1 - y0 != size:
        return Rejection(RejectionReason.CROP_OUTSIDE_FRAME,
                         f"the {size}x{size} crop at ({x0}, {y0}) leaves the {cols}x{rows} frame", tag)
    crop = frame[y0:y0 + size, x0:x0 + size]
    again = detector.detect(crop)
    if not again:
        return Rejection(RejectionReason.NO_TAG_IN_CROP, "the tag was not found again in its crop", tag)
    if again[0].tag_id not in objects:
        return Rejection(RejectionReason.UNKNOWN_TAG, f"tag {again[0].tag_id} (in the crop) is not in the objects db", tag)
    return crop, (x0, y0), again[0]


@dataclass(frozen=True)
class FrameAnalysis:
    """What :func:`analyse_frame` found in one frame: the result and what the chain saw on the way.

    Attributes
    ----------
    result : Observation or Rejection
        The frame's result, as :func:`extract_frame` returns it.
    pose : ObjectPose or None
        The located object; None when the frame was rejected before (no tag, unknown tag, ...).
    reference : ReferenceObject or None
        The reference object of ``pose``.
    object_image : ndarray or None
        The object masked out in reference pose (BGR), also when it shows no skin.
    skin_regions : tuple of ndarray
        The skin regions larger than ``min_grasp_area`` on the object, largest first: the first is
        the grasp.
    """

    result: FrameResult
    pose: ObjectPose | None = None
    reference: ReferenceObject | None = None
    object_image: np.ndarray | None = field(default=None, repr=False)
    skin_regions: tuple[np.ndarray, ...] = field(default=(), repr=False)


def analyse_frame(frame: np.ndarray, objects: ObjectLibrary, detector: Detector,
                  settings: ExtractionConfig = ExtractionConfig(), *,
                  tags: list[TagDetection] | None = None) -> FrameAnalysis:
    """The per-frame chain on one **flipped** BGR frame: tag -> pose -> masked object -> grasp -> features.

    Parameters
    ----------
    frame : ndarray
        BGR ``uint8`` frame, already flipped (unmirrored).
    objects : ObjectLibrary
        Reference objects by tag id.
    detector : TagDetector
        Any object with ``detect(image) -> list[TagDetection]``; one per process.
    settings : ExtractionConfig
    tags : list of TagDetection, optional
        The tags already found in the frame's ROI (:func:`locate_object`); None: detected here.

    Returns
    -------
    FrameAnalysis
        The observation or rejection, and the pose, masked object and skin regions behind it.
    """
    pose = locate_object(frame, objects, detector, settings, tags=tags)
    if isinstance(pose, Rejection):
        return FrameAnalysis(pose)
    obj = objects[pose.tag.tag_id]
    object_image = object_in_reference_pose(pose.crop, pose.homography_crop, obj.mask, settings.convention)
    measured = measure_grasp(object_image, obj, pose.rotation, settings)
    if measured.grasp is None:
        result = Rejection(RejectionReason.NO_SKIN, f"no skin region on the {obj.name}", pose.tag)
    else:
        result = Observation(tag=pose.tag, object_name=obj.name, homography=pose.homography,
                             rotation=pose.rotation, grasp=measured.grasp, features=measured.features,
                             object_image=object_image)
    return FrameAnalysis(result, pose, obj, object_image, measured.regions)


@dataclass(frozen=True)
class GraspMeasurement:
    """The skin stage on a masked object: its skin regions (largest first), and the grasp and
    features of the largest (None when there is no skin)."""

    regions: tuple[np.ndarray, ...]
    grasp: Grasp | None
    features: HandoverFeatures | None


def measure_grasp(object_image: np.ndarray, obj: ReferenceObject, rotation: float,
                  settings: ExtractionConfig = ExtractionConfig()) -> GraspMeasurement:
    """Skin regions, grasp and features of the object seen in reference pose.

    The last stage of :func:`analyse_frame`; the study extraction also runs it alone, on the
    object images of its first pass, to measure the grasps again with a giver's calibrated skin
    range without decoding the frames a second time.

    Parameters
    ----------
    object_image : ndarray
        BGR ``uint8`` image of the reference's size, the object in reference pose
        (:func:`~handoverlib.frames.grasp.object_in_reference_pose`).
    obj : ReferenceObject
    rotation : float
        The object's in-plane rotation, radians (:attr:`ObjectPose.rotation`).
    settings : ExtractionConfig
        ``skin``, ``min_grasp_area`` and ``convention`` are used.
    """
    regions = tuple(skin_regions(object_image, settings.skin, settings.min_grasp_area, settings.convention))
    if not regions:
        return GraspMeasurement(regions, None, None)
    grasp = grasp_from_contour(regions[0])
    return GraspMeasurement(regions, grasp, handover_features(obj, grasp, rotation, settings.convention))


def extract_frame(frame: np.ndarray, objects: ObjectLibrary, detector: Detector,
                  settings: ExtractionConfig = ExtractionConfig()) -> FrameResult:
    """The handover observation of one **flipped** BGR frame, or its rejection.

    :func:`analyse_frame`'s result; the parameters are the same.
    """
    return analyse_frame(frame, objects, detector, settings).result


def extract_frame_file(path: str | Path, objects: ObjectLibrary, detector: Detector,
                       settings: ExtractionConfig = ExtractionConfig(), *,
                       mirrored: bool = True) -> FrameResult:
    """:func:`extract_frame` on an image file (flipped first when ``mirrored``, as Kinect frames are).

    An unreadable, empty or truncated file is a ``unreadable-image`` rejection.
    """
    try:
        frame = read_image(path, mirrored=mirrored)
    except UnreadableImageError as exc:
        return Rejection(RejectionReason.UNREADABLE_IMAGE, str(exc))
    return extract_frame(frame, objects, detector, settings)
