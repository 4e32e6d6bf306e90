"""One frame of a study: its row in the extraction's frames table, and the frame observed again.

:func:`frame_row` and :func:`located_row` turn a frame's
:class:`~handoverlib.frames.extract.FrameAnalysis` (or a first pass's kept object image) into its row:
an observation or a rejection, with the cues the handover-moment filter reads. :func:`observe_frame`
and :func:`read_study_frame` read one frame of a study through its source again, and
:func:`observation_panel` draws it as a sample's panel.
"""
from __future__ import annotations

from dataclasses import replace

import cv2
import numpy as np

from handoverlib.frames.extract import (Detector, ExtractionConfig, FrameAnalysis, FrameResult, GraspMeasurement,
                                        Observation, RejectionReason, extract_frame, measure_grasp)
from handoverlib.frames.features import RAW_FEATURES
from handoverlib.frames.grasp import SkinRange, draw_grasp, mask_regions, segment_skin
from handoverlib.frames.objects import ReferenceObject
from handoverlib.frames.tags import TagDetection
from handoverlib.study.layout import Study, StudyError
from handoverlib.study.skin import occluder_pixels
from handoverlib.study.sources import frames_mirrored, read_frame, session_source


# ----------------------------------------------------------------------------- one frame
def frame_row(analysis: FrameAnalysis, settings: ExtractionConfig, rng: np.random.Generator,
              receiver_skin: SkinRange | None = None) -> tuple[dict, np.ndarray]:
    """A frame's row (observation or rejection, plus the filter's cues) and its occluder colours.

    Parameters
    ----------
    analysis : FrameAnalysis
        :func:`~handoverlib.frames.extract.analyse_frame` of the frame with ``settings``.
    settings : ExtractionConfig
        The settings of the analysis; ``settings.skin`` is the giver's skin range.
    rng : numpy.random.Generator
        Samples the occluder pixels (the skin calibration's input).
    receiver_skin : SkinRange, optional
        The receiver's skin range: the two-hands cue counts regions of the giver's or the
        receiver's skin, since after calibration one person's range may not see the other's hand.
    """
    result, pose, obj = analysis.result, analysis.pose, analysis.reference
    if pose is None:
        row = {"status": "rejected", "reason": result.reason.value}
        if result.tag is not None:
            row.update(tag_id=result.tag.tag_id, tag_cx=result.tag.centre[0], tag_cy=result.tag.centre[1])
        return row, np.zeros((0, 3), np.uint8)
    pixels = occluder_pixels(analysis.object_image, obj.image, obj.mask, rng)
    measured = GraspMeasurement(analysis.skin_regions, getattr(result, "grasp", None), getattr(result, "features", None))
    return located_row(pose.tag, obj, pose.rotation, analysis.object_image, settings, receiver_skin, measured), pixels


def located_row(tag: TagDetection, obj: ReferenceObject, rotation: float, object_image: np.ndarray,
                settings: ExtractionConfig, receiver_skin: SkinRange | None = None,
                measured: GraspMeasurement | None = None) -> dict:
    """The row of a frame whose object was located: its pose, then its grasp (or ``no-skin``).

    ``measured`` is :func:`~handoverlib.frames.extract.measure_grasp` of ``object_image`` with
    ``settings``, computed here when not given (the second pass, on a first pass's object image).
    """
    measured = measured or measure_grasp(object_image, obj, rotation, settings)
    row = {"tag_id": obj.tag_id, "object": obj.name, "tag_cx": tag.centre[0], "tag_cy": tag.centre[1],
           "rotation_deg": float(np.degrees(rotation)),
           **{f"tag_{a}{i}": float(tag.corners[i, j]) for i in range(4) for j, a in enumerate("xy")}}
    if measured.grasp is None:
        row.update(status="rejected", reason=RejectionReason.NO_SKIN.value)
        return row
    areas = [cv2.contourArea(c) for c in _hand_regions(object_image, measured.regions, settings, receiver_skin)]
    grasp, features = measured.grasp, measured.features
    row.update(status="observation", reason="", grasp_cx=grasp.centre[0], grasp_cy=grasp.centre[1],
               skin_regions=len(areas), second_region_ratio=float(areas[1] / areas[0]) if len(areas) > 1 else 0.0,
               **{n: getattr(features, n) for n in RAW_FEATURES if n != "tag_id"})
    return row


def _hand_regions(object_image: np.ndarray, regions: tuple[np.ndarray, ...], settings: ExtractionConfig,
                  receiver_skin: SkinRange | None) -> list[np.ndarray]:
    """The skin regions on the object of the giver's or the receiver's skin, largest first
    (``regions``: the giver's)."""
    if receiver_skin is None or receiver_skin == settings.skin:
        return list(regions)
    both = cv2.bitwise_or(segment_skin(object_image, settings.skin, settings.convention),
                          segment_skin(object_image, receiver_skin, settings.convention))
    return mask_regions(both, settings.min_grasp_area)


def observe_frame(study: Study, session: str, frame: str, detector: Detector, skin: SkinRange | None = None,
                  settings: ExtractionConfig = ExtractionConfig(), *,
                  mirrored: bool | None = None) -> tuple[np.ndarray, FrameResult]:
    """One frame of a study through the per-frame chain again (to draw a sample): ``(frame, result)``.

    Parameters
    ----------
    study : Study
    session, frame : str
        The sample's ``session`` and ``frame`` (a file name, or a video frame's ``"%05d"`` index).
    detector : TagDetector
        The caller's detector (one per process).
    skin : SkinRange, optional
        The giver's skin range (None: ``settings.skin``).
    settings : ExtractionConfig
    mirrored : bool, optional
        The recordings are mirrored; None: as the session says
        (:func:`~handoverlib.study.sources.frames_mirrored`).

    Raises
    ------
    StudyError
        The study has no such session.
    UnreadableImageError
        The session has no readable frame of that name.
    """
    image = read_study_frame(study, session, frame, mirrored=mirrored)
    return image, extract_frame(image, study.objects, detector, replace(settings, skin=skin or settings.skin))


def observation_panel(study: Study, session: str, frame: str, detector: Detector, skin: SkinRange | None = None,
                      settings: ExtractionConfig = ExtractionConfig(), *, title: str = "", mirrored: bool | None = None
                      ) -> tuple[tuple | None, FrameResult]:
    """A sample drawn again (:func:`observe_frame`) as one panel of
    :func:`~handoverlib.frames.figures.plot_observations`: ``(title, frame, tag centre, the object
    masked out with its grasp drawn)``; the panel is None when the extraction rejects the frame
    now, and the frame's result says why."""
    image, result = observe_frame(study, session, frame, detector, skin, settings, mirrored=mirrored)
    if not isinstance(result, Observation):
        return None, result
    return (title, image, result.tag.centre, draw_grasp(result.object_image, result.grasp)), result


def read_study_frame(study: Study, session: str, frame: str, *, mirrored: bool | None = None) -> np.ndarray:
    """One frame of a study's session, read through its source (JPEG folder or video), flipped
    when ``mirrored``.

    Raises
    ------
    StudyError
        The study has no such session.
    UnreadableImageError
        The session has no readable frame of that name.
    """
    found = [s for s in study.sessions if s.name == session]
    if not found:
        raise StudyError(f"{study.root}: no session {session!r}")
    source = session_source(found[0].folder)
    return read_frame(source, frame, mirrored=frames_mirrored(found[0].mirrored, source) if mirrored is None else mirrored)
