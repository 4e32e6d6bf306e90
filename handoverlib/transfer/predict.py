"""The handover setting of a new object from one registered RGB-D photograph.

:func:`predict_settings`: segment the object (depth above the table, colour where depth is
missing: :func:`~handoverlib.rgbd.segmentation.segment_by_depth`), name its class with the
trained network, find its frame by matching its silhouette with its class's training objects
(:func:`~handoverlib.transfer.frame.align_frame`), and place the class's learned setting on it
(:func:`~handoverlib.transfer.place.place_setting`). A capture that cannot give a setting is a
named rejection (:class:`NoDepthError`, :class:`NoObjectError`, :class:`TwoObjectsError`),
recorded with its reason; the others go on.

Where the capture shows a tag of a new object whose reference is given (``objects``), the
object's frame is its reference's, carried by the tag (:func:`~handoverlib.transfer.tagged.tag_frame`):
``frame`` is then "tag" and the end is known. Otherwise (``frame`` "shape") the end comes with
the probability that it is right (:class:`~handoverlib.transfer.ends.EndCalibration`, from the
training objects left out one at a time) and is said only above the calibrated threshold; below
it the prediction holds both candidate settings, one per end, and the robot must confirm which
(show the tag, or ask).
"""
from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from handoverlib.errors import CaptureError, HandoverError
from handoverlib.rgbd.capture import RGBDCapture
from handoverlib.rgbd.mask import object_mask as prepared_image_mask
from handoverlib.rgbd.prepare import capture_input, crop_box
from handoverlib.rgbd.segmentation import SegmentationConfig, other_objects, segment_by_depth
from handoverlib.transfer.frame import (Alignment, FrameError, ObjectFrame, align_frame, candidate_frames,
                                        frame_template, similarity)
from handoverlib.transfer.learn import SettingsModel
from handoverlib.transfer.place import PlacedSetting, place_setting, place_thesis_mean
from handoverlib.transfer.tagged import TagFrame, tag_frame

log = logging.getLogger(__name__)

#: Below this share of pixels with a depth reading a capture has no depth to segment.
MIN_DEPTH_SHARE = 0.05
#: A segmented region larger than this share of the picture is the scene (a mat, a table's edge), not the object.
MAX_OBJECT_SHARE = 1 / 8
#: Fewer pixels of a tagged object's silhouette than this inside the picture: too little of it is seen to place a setting.
MIN_TAGGED_AREA_PX = 200


class NoDepthError(CaptureError):
    """A capture with (almost) no depth readings."""


class NoObjectError(CaptureError):
    """Nothing on the table large enough to be an object."""


class TwoObjectsError(CaptureError):
    """More than one object in the picture: whose setting is meant is not known."""


@dataclass(frozen=True)
class SettingPrediction:
    """The setting predicted for one capture (see :meth:`to_dict` for the JSON).

    ``setting`` is ours (the class's learned setting); ``baselines`` the thesis's class mean
    drawn in the frame of the class's most similar training object, and that object's own
    setting, both in the same frame as ours. ``frame_source`` is "tag" (the frame carried from
    the object's reference by its tag, ``tag_id``) or "shape" (from the silhouette). ``end_said``:
    the end is known (always with a tag) or its probability ``end_probability`` reaches the
    calibrated threshold; when it is not, ``other_end`` is ours placed with the other end up and
    the robot must confirm which of the two is meant.
    """

    capture: str
    cls: str
    probability: float
    class_objects: tuple[str, ...]
    alignment: Alignment = field(repr=False)
    setting: PlacedSetting = field(repr=False)
    baselines: dict[str, PlacedSetting] = field(repr=False)
    mask: np.ndarray = field(repr=False)
    frame_source: str = "shape"
    end_said: bool = False
    end_probability: float = 0.5
    other_end: PlacedSetting | None = field(default=None, repr=False)
    tag_id: int | None = None

    def to_dict(self) -> dict:
        """The prediction as JSON types: px in the unmirrored capture (x right, y down),
        degrees clockwise on screen."""
        frame = self.alignment.frame
        out = {"capture": self.capture, "class": self.cls, "probability": round(self.probability, 4),
               "class_objects": list(self.class_objects), "frame": self.frame_source,
               **({"tag": self.tag_id} if self.tag_id is not None else {}),
               **_setting_dict(self.setting),
               "object_frame": {"centre_px": _rounded(frame.centre), "up_deg": round(frame.angle_deg, 2),
                                "length_px": round(frame.length, 1), "width_px": round(frame.width, 1)},
               "end": {"said": self.end_said, "probability_right": round(self.end_probability, 3),
                       "confidence": round(self.alignment.confidence, 3),
                       "most_similar_object": self.alignment.match, "match_score": round(self.alignment.score, 3)},
               "confirm": None if self.end_said else "end uncertain: show the tag or ask which end (both candidates given)"}
        if not self.end_said and self.other_end is not None:
            out["candidates"] = [{"up_deg": round(frame.angle_deg, 2), **_setting_dict(self.setting)},
                                 {"up_deg": round(frame.turned(2).angle_deg, 2), **_setting_dict(self.other_end)}]
        out["coordinates"] = "unmirrored capture px, x right, y down; degrees clockwise on screen"
        return out


def _rounded(a) -> list:
    return np.round(np.asarray(a, np.float64), 2).tolist()


def _setting_dict(s: PlacedSetting) -> dict:
    """A placed setting's JSON: the rotation to apply, where the object's up then points, the grasp and the receiver's part."""
    return {"rotation_deg": round(s.rotation_deg, 2), "presented_deg": round(s.presented_deg, 2),
            "grasp": {"box_px": _rounded(s.grasp_box), "centre_px": _rounded(s.grasp_centre),
                      **{k: round(float(v), 4) for k, v in s.grasp_frame.items()}},
            "receiver_region": {"box_px": _rounded(s.receiver_box) if s.receiver_box is not None else None}}


@dataclass(frozen=True)
class Rejection:
    """A capture that gave no setting, and why."""

    capture: str
    error: str
    reason: str


def object_mask(capture: RGBDCapture, config: SegmentationConfig = SegmentationConfig(),
                preprocessing: Mapping = MappingProxyType({})) -> np.ndarray:
    """The one object's 0/255 mask in ``capture``.

    ``preprocessing`` is the classifier's (:attr:`SavedModel.preprocessing`): where the depth
    segmentation takes too much of the scene, the object is segmented in the prepared square
    at the middle made as the classifier's inputs are (:func:`central_object_mask`).

    Raises
    ------
    NoDepthError, TwoObjectsError, NoObjectError
    """
    valid = float((capture.depth > 0).mean())
    if valid < MIN_DEPTH_SHARE:
        raise NoDepthError(f"{capture.name}: {valid:.1%} of the pixels have a depth reading (at least "
                           f"{MIN_DEPTH_SHARE:.0%} needed)")
    mask = segment_by_depth(capture.depth, config, colour=capture.colour)
    if (mask > 0).mean() > MAX_OBJECT_SHARE:
        mask = central_object_mask(capture, preprocessing)
    area = int((mask > 0).sum())
    if area < 8 * config.min_area_px:
        raise NoObjectError(f"{capture.name}: no object found on the table (nothing stands out in depth or colour)")
    others = other_objects(capture.depth, mask, config, colour=capture.colour)
    if others:
        raise TwoObjectsError(f"{capture.name}: {len(others) + 1} separate objects stand out of the table "
                              f"({', '.join(str(a) for a in [area, *others])} px): photograph one at a time")
    return mask


def capture_from_prepared(image: np.ndarray, name: str = "", max_depth_mm: float = 2400.0) -> RGBDCapture:
    """An approximate capture from a prepared RG-D image (B = depth as ``255 * depth / max``, G
    and R = colour), for images whose raw capture was never published (the thesis's test
    images): depth back in mm assuming the capture's farthest reading was ``max_depth_mm`` (the
    floor beyond the table), blue taken as green. Good enough to segment and frame the object;
    not a measurement."""
    depth = image[..., 0].astype(np.float32) * (max_depth_mm / 255.0)
    colour = np.dstack([image[..., 1], image[..., 1], image[..., 2]])
    return RGBDCapture(np.ascontiguousarray(colour), depth, name)


def prepared_object_mask(image: np.ndarray) -> np.ndarray:
    """The 0/255 mask of the object in a prepared RG-D image: the descriptor learner's
    segmentation (:func:`~handoverlib.rgbd.mask.object_mask`), the one that
    reads the thesis's prepared test images."""
    return np.where(prepared_image_mask(image) > 0, 255, 0).astype(np.uint8)


def central_object_mask(capture: RGBDCapture, preprocessing: Mapping = MappingProxyType({})) -> np.ndarray:
    """The object in the prepared square at the middle of ``capture`` (:func:`prepared_object_mask`),
    as a mask of the whole capture: for a scene whose biggest raised thing is not the object (the
    thesis's shots: a cutting mat on a table, the object in its middle). The square is made as
    the classifier's inputs are (``preprocessing``, :func:`~handoverlib.rgbd.prepare.capture_input`:
    its JPEG round trip sets the noise the mask's thresholds scale with)."""
    centre = (capture.colour.shape[1] / 2, capture.colour.shape[0] / 2)
    image = capture_input(capture, centre, preprocessing)
    size = image.shape[0]
    x0, y0 = crop_box(capture.colour.shape, centre, size)
    mask = np.zeros(capture.depth.shape, np.uint8)
    mask[y0:y0 + size, x0:x0 + size] = prepared_object_mask(image)
    return mask


def network_input(saved, capture: RGBDCapture, mask: np.ndarray) -> np.ndarray:
    """The classifier's prepared input for the object of ``mask`` in ``capture``, made as its
    training images were (:func:`~handoverlib.rgbd.prepare.capture_input`)."""
    return capture_input(capture, np.argwhere(mask > 0).mean(axis=0)[::-1], saved.preprocessing)


def predict_settings(saved, settings: SettingsModel, captures: Sequence[RGBDCapture], *,
                     depth_config: SegmentationConfig = SegmentationConfig(),
                     end_threshold: float | None = None, objects=None,
                     images: Sequence[np.ndarray] | None = None) -> tuple[list[SettingPrediction], list[Rejection]]:
    """The handover setting of each capture's object (see the module).

    Parameters
    ----------
    saved : SavedModel
        The trained classifier (:func:`~handoverlib.classification.load_model`).
    settings : SettingsModel
        The learned settings (:func:`~handoverlib.transfer.learn.load_settings`), of the same classes.
    captures : sequence of RGBDCapture
        Unmirrored captures (:func:`~handoverlib.rgbd.capture.read_capture`).
    end_threshold : float, optional
        The raw end confidence (0-1) from which a shape frame's end is said; default: the
        settings' calibrated threshold (:attr:`SettingsModel.end_calibration`).
    objects : ObjectLibrary, optional
        The new objects' references (``handover objects add``): a capture showing one of their
        tags gets its frame from the tag (``frame`` "tag").
    images : sequence of ndarray, optional
        The network's prepared input of each capture, when it is given rather than made from the
        capture (the thesis's prepared test images, :func:`capture_from_prepared`); the object is
        then segmented in it (:func:`prepared_object_mask`).

    Returns
    -------
    predictions, rejections
        One :class:`SettingPrediction` per capture that gave one, one :class:`Rejection` per other.
    """
    unknown = set(saved.classes) - set(settings.classes)
    if unknown:
        raise HandoverError(f"the settings know no class {', '.join(sorted(unknown))} of the model: "
                            "learn them from the same classes")
    from handoverlib.classification.inference import predict_proba     # PyTorch: only once a class is predicted

    located = _tag_frames(captures, objects) if objects is not None and images is None else [None] * len(captures)
    kept, masks, inputs, tags, rejections = [], [], [], [], []
    for i, capture in enumerate(captures):
        try:
            if located[i] is not None:
                mask = located[i].mask
                image = network_input(saved, capture, mask)
            elif images is None:
                mask = object_mask(capture, depth_config, saved.preprocessing)
                image = network_input(saved, capture, mask)
            else:
                mask, image = prepared_object_mask(images[i]), images[i]
                if int((mask > 0).sum()) < 8 * depth_config.min_area_px:
                    raise NoObjectError(f"{capture.name}: no object found in the prepared image")
        except CaptureError as exc:
            rejections.append(Rejection(capture.name, type(exc).__name__, str(exc)))
            log.warning("%s", exc)
            continue
        kept.append(capture)
        masks.append(mask)
        inputs.append(image)
        tags.append(located[i])
    if not kept:
        return [], rejections
    proba = predict_proba(saved.model, np.stack(inputs), 32)
    out = []
    for capture, mask, p, tagged in zip(kept, masks, proba, tags):
        cls = saved.classes[int(p.argmax())]
        try:
            alignment = (tag_alignment(tagged.frame, cls, settings) if tagged is not None
                         else shape_alignment(mask, cls, settings))
        except FrameError as exc:
            rejections.append(Rejection(capture.name, "NoObjectError", str(exc)))
            continue
        ours, baselines = place_class_setting(alignment, cls, settings)
        if tagged is not None:
            said, probability, other = True, 1.0, None
        else:
            calibration = settings.end_calibration
            probability = calibration.probability(alignment.confidence) if calibration is not None else 0.5
            said = (alignment.confidence >= end_threshold if end_threshold is not None
                    else calibration is not None and calibration.said(alignment.confidence))
            other = None if said else place_setting(settings.classes[cls], alignment.frame.turned(2), settings.unit)
        out.append(SettingPrediction(capture.name, cls, float(p.max()), tuple(saved.class_objects.get(cls, [])),
                                     alignment, ours, baselines, mask, "tag" if tagged is not None else "shape",
                                     said, float(probability), other, tagged.tag_id if tagged is not None else None))
    return out, rejections


def _tag_frames(captures: Sequence[RGBDCapture], objects) -> list[TagFrame | None]:
    """Each capture's :func:`~handoverlib.transfer.tagged.tag_frame` (None: no tag of ``objects``)."""
    from handoverlib.frames.tags import TagDetector

    with TagDetector() as detector:
        located = [tag_frame(c.colour, objects, detector) for c in captures]
    for i, (capture, found) in enumerate(zip(captures, located)):
        if found is not None and int((found.mask > 0).sum()) < MIN_TAGGED_AREA_PX:
            log.warning("%s: tag %d seen, but its object lies outside the picture: its frame is taken from the shape",
                        capture.name, found.tag_id)
            located[i] = None
    return located


def shape_alignment(mask: np.ndarray, cls: str, settings: SettingsModel, *, up=None) -> Alignment:
    """The frame of the object of ``mask`` from its silhouette, matched with class ``cls``'s
    training objects (:func:`~handoverlib.transfer.frame.align_frame`); given ``up`` (a unit
    vector), the candidate frame nearest it instead (a diagnostic with the end and axis known)."""
    alignment = align_frame(mask, settings.templates(cls), end_model=settings.end_model(cls))
    if up is not None:
        alignment = replace(alignment, frame=max(candidate_frames(mask), key=lambda f: float(f.up @ np.asarray(up))))
    return alignment


def tag_alignment(frame: ObjectFrame, cls: str, settings: SettingsModel) -> Alignment:
    """A tag's frame as an :class:`~handoverlib.transfer.frame.Alignment`: the end known
    (confidence 1), the most similar of class ``cls``'s training objects named for the baselines."""
    templates = settings.templates(cls)
    if not templates:
        raise FrameError(f"class {cls} has no training objects to name the most similar of")
    seen = frame_template(frame)
    scores = {o: similarity(seen, t) for o, t in templates.items()}
    match = max(scores, key=scores.get)
    return Alignment(frame, match, scores[match], 1.0, {0: scores[match]})


def place_class_setting(alignment: Alignment, cls: str, settings: SettingsModel
                        ) -> tuple[PlacedSetting, dict[str, PlacedSetting]]:
    """Class ``cls``'s setting and the two baselines placed in ``alignment``'s frame."""
    frame = alignment.frame
    baselines = {"thesis-class-mean": place_thesis_mean(settings.thesis[cls], settings.references[alignment.match],
                                                        frame, settings.unit)}
    if alignment.match in settings.objects:
        baselines["nearest-object"] = place_setting(settings.objects[alignment.match], frame, settings.unit)
    return place_setting(settings.classes[cls], frame, settings.unit), baselines
