"""Measure, one by one, what each difference between the two conventions does to a study's frames.

``python tools/convention_effects.py STUDY_DIR [OBJECTS_DIR]`` prints the numbers behind the table of
``docs/conventions.md``: for every frame where both conventions find a handover, each step is run
the author's way and the corrected way with everything else held the same (the author's pose and
crop), and the difference is measured. Use a twin rendered with the real objects (what
``tests/test_thesis_code_oracle.py`` renders) to compare with the table.
"""
from __future__ import annotations

import sys

import cv2
import numpy as np
import pandas as pd

from handoverlib.frames.extract import ExtractionConfig, Observation, analyse_frame
from handoverlib.frames.features import object_centre
from handoverlib.frames.grasp import grasp_from_contour, mask_regions, segment_skin, warp_mask_into_crop
from handoverlib.frames.tags import TagDetector, detect_in_roi, detect_masked_full_frame
from handoverlib.imageio import read_image
from handoverlib.study.layout import Study


def _grasp(crop, H, mask, warp: str, back: str, remask: bool, anchor: str, skin):
    """The grasp with each segmentation choice set on its own ("thesis-code" or "corrected")."""
    warped = warp_mask_into_crop(mask, H, crop.shape[0], warp)
    masked = cv2.bitwise_and(crop, crop, mask=warped)
    size = mask.shape[1], mask.shape[0]
    if back == "thesis-code":
        from handoverlib.frames.geometry import warp_perspective_fixed_point
        image = warp_perspective_fixed_point(masked, cv2.invert(H)[1], size)
    else:
        image = cv2.warpPerspective(masked, H, size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP)
    if remask:
        image = cv2.bitwise_and(image, image, mask=mask)
    regions = mask_regions(segment_skin(image, skin, anchor))
    return grasp_from_contour(regions[0]) if regions else None


def frame_effects(study: Study) -> pd.DataFrame:
    objects = study.objects
    rows = []
    code, text = ExtractionConfig(convention="thesis-code"), ExtractionConfig()
    with TagDetector() as detector:
        for session in study.sessions:
            for path in session.frames():
                frame = read_image(path, mirrored=True)
                a_code, a_text = analyse_frame(frame, objects, detector, code), analyse_frame(frame, objects, detector, text)
                row = {"session": session.name, "frame": path.name,
                       "tags_differ": {t.tag_id for t in detect_in_roi(detector, frame)}
                       != {t.tag_id for t in detect_masked_full_frame(detector, frame)},
                       "code": isinstance(a_code.result, Observation), "text": isinstance(a_text.result, Observation)}
                if row["code"] and row["text"]:
                    pose, obj = a_code.pose, a_code.reference
                    g = a_code.result.grasp
                    variants = {"anchor": ("thesis-code", "thesis-code", False, "corrected"),
                                "remask": ("thesis-code", "thesis-code", True, "thesis-code"),
                                "nearest_warp": ("corrected", "thesis-code", False, "thesis-code"),
                                "opencv_warp": ("thesis-code", "corrected", False, "thesis-code")}
                    for name, choice in variants.items():
                        other = _grasp(pose.crop, pose.homography_crop, obj.mask, *choice, code.skin)
                        row[f"{name}_shift_px"] = (np.nan if other is None
                                                   else float(np.hypot(*(other.centre - g.centre))))
                    row["rotation_diff_deg"] = abs(np.degrees(a_code.result.rotation - a_text.result.rotation))
                    row["tag"] = obj.tag_id
                rows.append(row)
    return pd.DataFrame(rows)


def object_effects(objects) -> pd.DataFrame:
    rows = []
    for obj in objects.values():
        rows.append({"object": obj.name, "area_ratio_code_vs_text": obj.author_shape.bbox_area / obj.shape.contour_area,
                     "bbox_unthresholded_vs_thresholded": obj.author_shape.bbox_area / obj.shape.bbox_area,
                     "diagonal_ratio": obj.author_shape.diagonal / obj.shape.diagonal,
                     "centre_db_vs_author_px": float(np.hypot(*(obj.db_centre - object_centre(obj, "thesis-code")))),
                     "centre_author_vs_text_px": float(np.hypot(*(object_centre(obj, "thesis-code") - obj.centre)))})
    return pd.DataFrame(rows)


def main(argv: list[str]) -> int:
    study = Study.open(argv[0])
    frames, objects = frame_effects(study), object_effects(study.objects)
    both = frames[frames["code"] & frames["text"]]
    print(f"{len(frames)} frames; handover under thesis-code {frames['code'].sum()}, corrected {frames['text'].sum()}, "
          f"both {len(both)}; the ROI crop and the masked full frame find different tags on {frames['tags_differ'].sum()}")
    print(f"rotation, thesis-code vs corrected: median {both['rotation_diff_deg'].median():.2f} deg, "
          f"90th percentile {both['rotation_diff_deg'].quantile(0.9):.2f} deg")
    for name in ("anchor", "remask", "nearest_warp", "opencv_warp"):
        shift = both[f"{name}_shift_px"]
        print(f"grasp centre moved by switching only {name:12s}: median {shift.median():.2f} px, "
              f"on {(shift > 10).mean():.1%} of frames by more than 10 px (another region), largest {shift.max():.0f} px")
    print(objects.round(3).to_string(index=False))
    print(objects.drop(columns="object").median().round(3).to_string())
    if len(argv) > 1:                 # an objects folder of its own: the thesis's (its db centres are mirrored)
        from handoverlib.frames.objects import load_objects
        print(f"\n{argv[1]}:")
        print(object_effects(load_objects(argv[1])).round(3).to_string(index=False))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
