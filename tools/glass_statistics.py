"""How the twin's glass looks next to the thesis's real glass test images, in image
statistics of the prepared 227x227 RG-D images (no classifier, no score):

* ``contrast_px``: pixels of the central 120x120 px whose green or red differs from the local
  background (:func:`~handoverlib.rgbd.mask.backgrounds`) by more than 24
  levels (the descriptor mask's colour threshold): how visible the glass is in colour;
* ``holes_px`` and ``largest_hole_px``: pixels whose depth reads 30 or more levels nearer than
  the local table (a missing reading after the JPEG round trip) and the largest connected clump
  of them;
* ``mask_px``: the area of the descriptor model's mask
  (:func:`~handoverlib.rgbd.mask.object_mask`): the whole glass when its outline
  is whole, a fragment when the outline is broken;
* ``noise``: the colour's noise, grey levels
  (:func:`~handoverlib.rgbd.mask.colour_noise`: the larger robust standard
  deviation, 1.4826 x the median absolute deviation, of green and red around their local
  background).

    .venv/bin/python tools/glass_statistics.py data/synthetic/default ../shared/thesis-data/test-images-sample

The twin's test captures of the beer glass, carafe, glass and wine glass are prepared as a
model prepares a raw capture (:func:`~handoverlib.rgbd.prepare.capture_input` at
the located object, JPEG at quality 95, like the thesis's files); the real images are read as
they are. Prints one row per image and the medians per source; a twin capture whose glass is
not found is left out with a warning.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from handoverlib.rgbd.mask import backgrounds, colour_difference, colour_noise, object_mask
from handoverlib.rgbd.prepare import capture_input
from handoverlib.rgbd.locate import locate_in_capture
from handoverlib.rgbd.capture import read_capture
from handoverlib.rgbd.prepare import read_prepared
from handoverlib.errors import CaptureError
from handoverlib.study import Study

GLASS = ("beer glass", "carafe", "glass", "wine glass")
REAL_NAMES = ("beerglass", "carrafe", "glass", "wineglass")
log = logging.getLogger("glass_statistics")


def glass_statistics(image: np.ndarray) -> dict[str, float]:
    """The statistics of the module for one prepared RG-D image (channel 0 = depth)."""
    background = backgrounds(image)
    contrast = colour_difference(image, background)
    nearer = (background[..., 0].astype(np.int16) - image[..., 0]) >= 30
    n, _, stats, _ = cv2.connectedComponentsWithStats(nearer.astype(np.uint8), connectivity=8)
    return {"contrast_px": int((contrast[53:173, 53:173] > 24).sum()), "holes_px": int(nearer.sum()),
            "largest_hole_px": int(stats[1:, cv2.CC_STAT_AREA].max()) if n > 1 else 0,
            "mask_px": int(object_mask(image, background=background).sum()),
            "noise": round(colour_noise(image, background), 2)}


def twin_rows(study: Study) -> list[dict]:
    rows = []
    for name, pairs in study.captures("test").items():
        if name not in GLASS:
            continue
        for colour, depth in pairs:
            capture = read_capture(colour, depth)
            try:
                centre = locate_in_capture(capture, {}, None).centre
            except CaptureError as exc:         # the glass not found: no prepared image
                log.warning("%s", exc)
                continue
            image = capture_input(capture, centre, {"jpeg_quality": 95})
            rows.append({"source": "twin", "image": f"{name}/{colour.stem}", **glass_statistics(image)})
    return rows


def real_rows(folder: Path) -> list[dict]:
    return [{"source": "real", "image": path.name, **glass_statistics(read_prepared(path))}
            for path in sorted(folder.glob("*.jpg")) if path.name.split("_")[0].removeprefix("new-") in REAL_NAMES]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("twin", help="a twin study folder")
    parser.add_argument("real", help="a folder of the thesis's prepared test images")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    table = pd.DataFrame(twin_rows(Study.open(args.twin)) + real_rows(Path(args.real)))
    print(table.to_string(index=False))
    print(table.groupby("source")[["contrast_px", "holes_px", "largest_hole_px", "mask_px", "noise"]]
          .agg(["median", "mean", "min", "max"]).T)
    return 0


if __name__ == "__main__":
    sys.exit(main())
