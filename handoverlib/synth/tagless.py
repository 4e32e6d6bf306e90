"""The tag-free observation measured where the truth is known or a tag can check it (issue 41).

Beside :mod:`handoverlib.synth.evaluate` (the twin's truth), for the tag-free twin and for the
thesis's real frames:

* :func:`worst_frames`: the tag-free twin's samples with the largest rotation error against the
  truth, as outlines to draw (found and true).
* :func:`real_shots_without_tags`: the thesis's real Kinect shots of the training objects
  (``thesis-data/captures``) with each tag's label painted over (:func:`paint_over_label`), the
  object found without it, its rotation against the one the tag gives.
* :func:`figure_frames_without_tags`: the thesis's five published handover frames
  (``thesis-data/figure-frames``, drawn over their tags, so no tag detector reads them): the
  object found without a tag, beside the author's drawn extraction output (``<n>_obj.jpg``).

An outline is an ``(n, 2)`` float array of frame px (flipped frame, x right, y down): the
reference's mask outline carried into the frame by a pose's homography.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from handoverlib.frames.geometry import fit_homography, object_rotation
from handoverlib.frames.objects import ObjectLibrary, ReferenceObject, label_region
from handoverlib.frames.tagless import TaglessConfig, TaglessLocator, TaglessPose
from handoverlib.frames.tags import Roi, TagDetector
from handoverlib.imageio import read_image
from handoverlib.study.layout import Study
from handoverlib.study.observation import read_study_frame
from handoverlib.synth.evaluate import angle_difference, evaluate_samples, truth_homography


@dataclass(frozen=True)
class OutlinePanel:
    """A frame with the outlines to draw on it: ``outlines`` is ``(label, outline, colour)``
    (colour a matplotlib colour), ``centre`` the point (x, y, px) to zoom on."""

    title: str
    image: np.ndarray = field(repr=False)
    outlines: tuple[tuple[str, np.ndarray, str], ...]
    centre: tuple[float, float]


def object_outline(obj: ReferenceObject, homography: np.ndarray) -> np.ndarray:
    """The reference's mask outline (its largest contour) carried into the frame by ``homography``."""
    contours, _ = cv2.findContours((obj.mask > 127).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    contour = max(contours, key=cv2.contourArea).reshape(-1, 1, 2).astype(np.float64)
    return cv2.perspectiveTransform(contour, np.asarray(homography, np.float64)).reshape(-1, 2)


def sample_homography(row: pd.Series, obj: ReferenceObject) -> np.ndarray:
    """The reference -> frame homography of a samples-table row, from its tag corners (a tag-free
    sample's are the reference's tag carried by its pose)."""
    corners = np.array([[row[f"tag_x{i}"], row[f"tag_y{i}"]] for i in range(4)], np.float64)
    return fit_homography(obj.tag_corners, corners)


def worst_frames(study: Study, samples: pd.DataFrame, truth: pd.DataFrame, n: int = 6) -> list[OutlinePanel]:
    """The ``n`` samples with the largest rotation error against the truth, each with the outline
    it was found at (orange) and the true one (blue)."""
    errors = evaluate_samples(samples, truth).sort_values("rotation_error_deg", ascending=False).head(n)
    by_name = {o.name: o for o in study.objects.values()}
    panels = []
    for _, row in errors.iterrows():
        obj = by_name[row["object"]]
        found = object_outline(obj, sample_homography(row, obj))
        true = object_outline(obj, truth_homography(row))
        panels.append(OutlinePanel(f"{row['session']} {row['frame']}: {row['object']}, "
                                   f"{row['rotation_error_deg']:.0f} deg off",
                                   read_study_frame(study, row["session"], row["frame"]),
                                   (("found", found, "tab:orange"), ("true", true, "tab:blue")),
                                   tuple(true.mean(axis=0))))
    return panels


def paint_over_label(image: np.ndarray, tag_corners: np.ndarray) -> np.ndarray:
    """A copy of ``image`` with a tag's label (its square, quiet zone and slack:
    :func:`~handoverlib.frames.objects.label_region`) painted over from its surroundings
    (``cv2.inpaint``, Telea): what the object looks like with no tag on it, as near as can be."""
    region = label_region(image.shape, tag_corners)
    return cv2.inpaint(np.ascontiguousarray(image), region, 5, cv2.INPAINT_TELEA)


#: The shots' objects lie on a mat under a lamp and cast a shadow beside them: a pixel darker
#: than the mat within this of its a and b is a shadow (:class:`TaglessConfig` ``segment_shadow_chroma``).
SHOT_SHADOW_CHROMA = 10.0


def shots_roi(shape: tuple[int, ...]) -> Roi:
    """The search region of a capture shot: the middle two-thirds of the frame (the mat the
    objects lie on), not the handover ROI."""
    rows, cols = shape[:2]
    width, height = cols * 2 // 3, rows * 2 // 3
    return Roi(width, height, -width // 2, -height // 2)


def real_shots_without_tags(captures: Path, objects: ObjectLibrary, config: TaglessConfig | None = None
                            ) -> tuple[pd.DataFrame, list[OutlinePanel]]:
    """The object of each real shot found with its tag painted over, against its tag's pose.

    Parameters
    ----------
    captures : Path
        ``thesis-data/captures``: ``rgb/<n>.jpg`` (mirrored Kinect frames) and ``captures.csv``
        (``capture``, ``tag_id``, ``object``).
    objects : ObjectLibrary
        The thesis's reference objects (``thesis-data/objects``).
    config : TaglessConfig, optional
        The locator's settings; None: the defaults with the scale of this rig (the shots are
        taken from above, nearer than a handover): ``prior_scale`` the median of the tags' scale
        against their references over all the shots, one number for the rig, and
        ``scale_range`` and ``segment_scales`` 0.8-1.25 of it; searched in :func:`shots_roi`
        alone, with no arms (``segment_border`` 0) and the shadows beside the objects
        (:data:`SHOT_SHADOW_CHROMA`).

    Each shot is a single shot (no background: the room is estimated from it), with no hands in
    it and its label, painted over, hidden (``locate``'s ``skins=()`` and ``occluded``).

    Returns
    -------
    DataFrame
        One row per shot: ``capture``, ``object``, ``tag_found`` (the tag read on the unpainted
        shot), ``in_library`` (its object among ``objects``; the thesis's tag 13 never was),
        ``located`` (the object found without it), ``found_object``,
        ``rotation_tag_deg``, ``rotation_tagless_deg`` and ``rotation_diff_deg`` (degrees,
        the smaller angle between them; NaN where either is missing), ``reason`` (why not located).
    list of OutlinePanel
        Each located shot, painted, with the outline found without the tag and the tag's.
    """
    table = pd.read_csv(captures / "captures.csv")
    shots, tags = {}, {}
    with TagDetector() as detector:
        for row in table.itertuples():
            image = read_image(captures / "rgb" / f"{row.capture}.jpg", mirrored=True)
            found = [t for t in detector.detect(image) if t.tag_id == row.tag_id]
            shots[row.capture], tags[row.capture] = image, (found[0] if found else None)
    if config is None:
        scales = [np.linalg.norm(t.corners[0] - t.corners[2]) / np.linalg.norm(objects[t.tag_id].tag_corners[0]
                                                                               - objects[t.tag_id].tag_corners[2])
                  for t in tags.values() if t is not None and t.tag_id in objects]
        scale = float(np.median(scales)) if scales else TaglessConfig().prior_scale
        config = TaglessConfig(prior_scale=scale, scale_range=(0.8 * scale, 1.25 * scale),
                               segment_scales=(0.8 * scale, 1.25 * scale), search_margin=0, segment_border=0,
                               segment_shadow_chroma=SHOT_SHADOW_CHROMA)
    rows, panels, locators = [], [], {}
    for row in table.itertuples():
        image, tag = shots[row.capture], tags[row.capture]
        out = {"capture": row.capture, "object": row.object, "tag_found": tag is not None,
               "in_library": int(row.tag_id) in objects, "located": False, "found_object": "",
               "rotation_tag_deg": np.nan, "rotation_tagless_deg": np.nan, "rotation_diff_deg": np.nan, "reason": ""}
        if tag is None or not out["in_library"]:
            out["reason"] = ("the tag is not read on the shot: nothing to compare with" if tag is None else
                             f"tag {row.tag_id}'s object has no reference: nothing to find")
            rows.append(out)
            continue
        obj = objects[tag.tag_id]
        H_tag = fit_homography(obj.tag_corners, tag.corners)
        out["rotation_tag_deg"] = float(np.degrees(object_rotation(H_tag, obj.tag_centre, tag.centre, "corrected")))
        roi = shots_roi(image.shape)
        locator = locators.setdefault(image.shape, TaglessLocator(objects, config, roi))
        painted = paint_over_label(image, tag.corners)
        # no hands on the shots (no colour is a hand's); the label painted over hides the object
        pose = locator.locate(painted, skins=(), occluded=label_region(image.shape, tag.corners) > 0)
        if not isinstance(pose, TaglessPose):
            out["reason"] = f"{pose.reason}: {pose.detail}"
            rows.append(out)
            continue
        found_obj = objects[pose.tag_id]
        out.update(located=True, found_object=found_obj.name, rotation_tagless_deg=pose.rotation_degrees,
                   rotation_diff_deg=float(angle_difference(pose.rotation_degrees, out["rotation_tag_deg"])))
        rows.append(out)
        panels.append(OutlinePanel(f"shot {row.capture}: {row.object} -> {found_obj.name}, "
                                   f"{out['rotation_diff_deg']:.1f} deg", painted,
                                   (("tag-free", object_outline(found_obj, pose.homography), "tab:orange"),
                                    ("tag", object_outline(obj, H_tag), "tab:blue")), tuple(tag.centre)))
    return pd.DataFrame(rows), panels


#: The square the thesis's figure frames carry round the handover region (frame px, flipped
#: frame: 500 x 500 about the middle, drawn 2 px wide), and the region searched: inside its lines.
FIGURE_ROI = Roi(492, 492, -246, -246)


#: The locator's settings for the figure frames: searched inside :data:`FIGURE_ROI` only; the
#: references' scale in them spans both rigs they were cut on (the tools' above the mat, the
#: containers' farther off on the table: the hammer's drawn tag measures 0.58 of its reference's,
#: the bottle's 0.90); and their light is not the references' (:class:`TaglessConfig`
#: ``segment_colour_shift``).
FIGURE_CONFIG = TaglessConfig(search_margin=0, segment_scales=(0.5, 1.0), segment_colour_shift=30.0)


def drawn_tag_corners(image: np.ndarray) -> np.ndarray | None:
    """The corners (4, 2 px) of the tag outline the author's extractor drew on a frame, or None.

    ``draw_detections`` (the author's ``handover.cpp``) draws a detected tag's sides in pure
    green, red and blue (BGR (0, 255, 0), (0, 0, 255), (255, 0, 0)) and its id in (255, 153, 0);
    the green, blue and id pixels (the figures' region square is red too) give the outline's
    smallest enclosing rectangle.
    """
    b, g, r = (image[..., i].astype(np.int16) for i in range(3))
    drawn = (((b > 150) & (g < 90) & (r < 90)) | ((g > 150) & (b < 100) & (r < 100))
             | ((b > 170) & (g > 100) & (g < 200) & (r < 90)))
    ys, xs = np.nonzero(drawn)
    if len(xs) < 20:
        return None
    return cv2.boxPoints(cv2.minAreaRect(np.column_stack([xs, ys]).astype(np.float32))).astype(np.float64)


def figure_frames_without_tags(folder: Path, objects: ObjectLibrary,
                               config: TaglessConfig = FIGURE_CONFIG
                               ) -> tuple[pd.DataFrame, list[tuple[OutlinePanel, np.ndarray | None]]]:
    """The object of each of the thesis's published handover frames found without a tag.

    The tag outline drawn over each (:func:`drawn_tag_corners`) is painted over like a shot's
    label (:func:`paint_over_label`) and counts as hidden; the object is searched inside the
    region square drawn on them (:data:`FIGURE_ROI`) as a single shot, with the thesis's skin
    range for the hands.

    Parameters
    ----------
    folder : Path
        ``thesis-data/figure-frames``: ``<n>_frame.jpg`` (mirrored Kinect frames, their tags
        drawn over) and the author's extraction output ``<n>_obj.jpg``.
    objects : ObjectLibrary
        The thesis's reference objects.
    config : TaglessConfig
        The locator's settings (default :data:`FIGURE_CONFIG`).

    Returns
    -------
    DataFrame
        ``frame``, ``located``, ``found_object``, ``rotation_deg``, ``score``, ``reason``.
    list of (OutlinePanel, ndarray or None)
        Each frame with the outline found (none where missed), and the author's image beside it
        (as stored, BGR; None where absent).
    """
    rows, panels, locator = [], [], None
    for path in sorted(folder.glob("*_frame.jpg")):
        number = path.name.split("_", 1)[0]
        image = read_image(path, mirrored=True)
        locator = locator or TaglessLocator(objects, config, FIGURE_ROI)
        corners = drawn_tag_corners(image)
        hidden = None
        if corners is not None:
            image = paint_over_label(image, corners)
            hidden = label_region(image.shape, corners) > 0
        pose = locator.locate(image, occluded=hidden)
        author = folder / f"{number}_obj.jpg"
        author_image = read_image(author) if author.is_file() else None
        x0, y0, x1, y1 = FIGURE_ROI.bounds(image.shape)
        if isinstance(pose, TaglessPose):
            obj = objects[pose.tag_id]
            outline = object_outline(obj, pose.homography)
            rows.append({"frame": number, "located": True, "found_object": obj.name,
                         "rotation_deg": pose.rotation_degrees, "score": pose.score, "reason": ""})
            panels.append((OutlinePanel(f"frame {number}: {obj.name} found, {pose.rotation_degrees:.0f} deg", image,
                                        (("tag-free", outline, "tab:orange"),), tuple(outline.mean(axis=0))),
                           author_image))
        else:
            rows.append({"frame": number, "located": False, "found_object": "", "rotation_deg": np.nan,
                         "score": np.nan, "reason": f"{pose.reason}: {pose.detail}"})
            panels.append((OutlinePanel(f"frame {number}: {pose.reason}", image, (),
                                        ((x0 + x1) / 2, (y0 + y1) / 2)), author_image))
    return pd.DataFrame(rows), panels

