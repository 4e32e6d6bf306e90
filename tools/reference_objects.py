"""How well ``handover objects add`` remakes the thesis's 15 hand-made reference objects from the
Kinect shots they were cut from (``../shared/thesis-data/captures``).

    .venv/bin/python tools/reference_objects.py ../shared/thesis-data [--csv FILE]

For every shot of a published object: the made mask's IoU with the author's, after the made
reference is warped onto the author's by the homography of the two tags' corners (he cut his crops
by hand), the distance of the made centre from the author's (px), the view the shot was judged to
be, and the largest distance between the ``objects.db`` corners written and those a detector finds
in the written reference image. Then per object the median over its shots, and the summary the
issue asks for (median IoU over the 15 objects; the least IoU of the top-down ones; the median
centre distance).
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from handoverlib.frames.objects import load_objects
from handoverlib.frames.tags import TagDetector
from handoverlib.rgbd.reference import (ReferenceRejected, add_to_objects, compare_to_reference, make_reference,
                                        read_shot)


def shot_table(thesis_data: Path) -> pd.DataFrame:
    """One row per shot of a published object: capture, object, view, iou, centre_px, corners_px, rejected."""
    author = load_objects(thesis_data / "objects")
    shots = pd.read_csv(thesis_data / "captures" / "captures.csv", dtype={"capture": str})
    rows = []
    with TagDetector() as detector, tempfile.TemporaryDirectory() as tmp:
        for _, row in shots.iterrows():
            tag = int(row["tag_id"])
            if tag not in author:
                continue
            out = {"capture": row["capture"], "object": row["object"], "tag": tag}
            try:
                made = make_reference(read_shot(thesis_data / "captures" / row["capture"]), detector, tag_id=tag)
            except ReferenceRejected as exc:
                rows.append({**out, "rejected": exc.reason})
                continue
            add_to_objects(tmp, made, detector, replace=True)
            written = load_objects(tmp)[tag]                 # the db as written, parsed again
            redetected = [d for d in detector.detect(written.image) if d.tag_id == tag][0]
            ref = author[tag]
            score = compare_to_reference(made.tag_corners, made.mask, made.centre,
                                         ref.tag_corners, ref.mask, ref.shape.centre)
            rows.append({**out, "view": made.view, **score, "rejected": "",
                         "corners_px": float(np.abs(redetected.corners - written.tag_corners).max())})
    return pd.DataFrame(rows)


def summary(table: pd.DataFrame) -> tuple[pd.DataFrame, dict]:
    """Per object (median over its shots) and the acceptance numbers."""
    kept = table[table["rejected"] == ""]
    per_object = kept.groupby("object").agg(view=("view", "first"), shots=("iou", "size"),
                                            iou=("iou", "median"), centre_px=("centre_px", "median"))
    top = per_object[per_object["view"] == "top-down"]
    return per_object, {"objects": len(per_object), "median_iou": float(per_object["iou"].median()),
                        "least_top_down_iou": float(top["iou"].min()),
                        "median_centre_px": float(per_object["centre_px"].median()),
                        "largest_corner_px": float(kept["corners_px"].max()),
                        "rejected_shots": int((table["rejected"] != "").sum())}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("thesis_data", type=Path)
    parser.add_argument("--csv", help="write every shot's row here")
    args = parser.parse_args(argv)
    table = shot_table(args.thesis_data)
    if args.csv:
        table.to_csv(args.csv, index=False)
    per_object, numbers = summary(table)
    print(table.round(3).to_string(index=False))
    print(per_object.round(3).to_string())
    print(", ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}" for k, v in numbers.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
