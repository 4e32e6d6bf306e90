"""How well the new-object segmentation finds the twin's objects: IoU of each capture's
segmented silhouette with its true one (the reference mask, tagged or not as photographed,
warped by ``truth/captures.csv``'s homography), for the training and the test captures.

    .venv/bin/python tools/segmentation_iou.py data/synthetic/default

prints the median IoU per split and per object; ``--csv FILE`` writes every capture's row. A
rejected capture (no object, two objects) has no IoU and is counted apart.

    .venv/bin/python tools/segmentation_iou.py --real ../shared/thesis-data

does the same on the thesis's real Kinect shots (``captures/``): the true silhouette is the
reference mask of the object's tag (``objects/``), warped by the tag found in the shot (as
``locate_by_tag`` does); shots whose tag is not found, or not a reference object's, are left out.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from handoverlib.rgbd.locate import locate_by_tag
from handoverlib.rgbd.capture import read_capture
from handoverlib.errors import CaptureError
from handoverlib.frames.objects import load_objects
from handoverlib.frames.tags import TagDetector
from handoverlib.study import Study
from handoverlib.synth.catalogue import TEST, TRAINING
from handoverlib.synth.drawing import render_object
from handoverlib.transfer.predict import object_mask


def capture_ious(study: Study) -> pd.DataFrame:
    """One row per capture of both splits: split, object, capture, IoU (NaN when rejected)."""
    truth = study.truth("captures").set_index(["split", "object", "capture"])
    specs = {("test", s.name): s for s in TEST} | {("train", s.name): s for s in TRAINING}
    rendered, rows = {}, []
    for split in ("train", "test"):
        for name, pairs in study.captures(split).items():
            for colour, depth in pairs:
                true = truth.loc[(split, name, int(colour.stem))]
                spec = specs[(split, name)]
                obj = rendered.setdefault(spec.tag_id, render_object(spec))
                reference = obj.as_photographed(bool(true["tagged"])).mask
                capture = read_capture(colour, depth)
                H = np.array(str(true["homography"]).split(), np.float64).reshape(3, 3)
                silhouette = cv2.warpPerspective(reference, H, capture.depth.shape[::-1]) > 127
                try:
                    found = object_mask(capture) > 0
                    iou = (found & silhouette).sum() / (found | silhouette).sum()
                except CaptureError:
                    iou = np.nan
                rows.append({"split": split, "object": name, "capture": int(colour.stem), "iou": float(iou)})
    return pd.DataFrame(rows)


def real_capture_ious(thesis_data: Path) -> pd.DataFrame:
    """One row per real shot whose tag is found: capture, object, IoU (NaN when rejected), and
    the rejection's name."""
    references = load_objects(thesis_data / "objects")
    rows = []
    with TagDetector() as detector:
        for _, shot in pd.read_csv(thesis_data / "captures" / "captures.csv", dtype={"capture": str}).iterrows():
            tag = int(shot["tag_id"])
            if tag not in references:
                continue
            folder = thesis_data / "captures"
            capture = read_capture(folder / "registered" / f"{shot['capture']}.jpg", folder / "depth" / shot["capture"])
            located = locate_by_tag(capture, {tag: references[tag]}, detector)
            if located is None:
                continue
            silhouette, rejected = located.mask > 0, ""
            try:
                found = object_mask(capture) > 0
                iou = (found & silhouette).sum() / (found | silhouette).sum()
            except CaptureError as exc:
                iou, rejected = np.nan, type(exc).__name__
            rows.append({"capture": shot["capture"], "object": shot["object"], "iou": float(iou), "rejected": rejected})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("twin", nargs="?", help="a twin study folder (with truth/captures.csv)")
    parser.add_argument("--real", type=Path, metavar="THESIS_DATA", help="the thesis's assets: score its real shots instead")
    parser.add_argument("--csv", help="write every capture's row here")
    args = parser.parse_args(argv)
    if args.real is not None:
        table = real_capture_ious(args.real)
        if args.csv:
            table.to_csv(args.csv, index=False)
        print(table.round(3).to_string(index=False))
        print(f"median IoU {table['iou'].median():.3f} over {len(table)} shots, {int(table['iou'].isna().sum())} rejected")
        return 0
    if args.twin is None:
        parser.error("give a twin study folder or --real")
    table = capture_ious(Study.open(args.twin))
    if args.csv:
        table.to_csv(args.csv, index=False)
    by_split = table.groupby("split")["iou"]
    print(pd.DataFrame({"median_iou": by_split.median(), "rejected": by_split.apply(lambda v: int(v.isna().sum()))})
          .round(3).to_string())
    print(table.groupby(["object", "split"])["iou"].median().unstack().round(2).to_string())
    return 0


if __name__ == "__main__":
    sys.exit(main())
