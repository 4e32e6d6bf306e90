"""Facts of the thesis study: object names and the extraction settings of the author's code.

These are the experiment's constants (what the thesis used), never its results; results live in
``thesis-data/reference-results.yaml`` and are only ever shown next to ours.
"""
from __future__ import annotations

from pathlib import Path

#: AprilTag id -> name of the 15 objects handed over in the recordings.
TRAINING_OBJECTS: dict[int, str] = {
    2: "hammer", 3: "pen", 4: "scalpel", 5: "scissors", 12: "knife", 14: "screwdriver",
    15: "can", 16: "box", 17: "cutters", 18: "tube", 19: "pitcher", 20: "glass",
    21: "bottle", 22: "brush", 23: "cup",
}

#: Id -> name of the 12 objects only photographed (Table 4.3); their classes are labels, not facts
#: the pipeline may read, so they live in the study description, not here.
TEST_OBJECTS: dict[int, str] = {
    100: "beer glass", 101: "bottle", 102: "carafe", 103: "cup", 104: "fork", 105: "glass",
    106: "knife", 107: "scissors", 108: "spatula", 109: "spoon", 110: "wine glass",
    111: "wooden spoon",
}

TAG_FAMILY = "tag36h11"
FRAME_SIZE = (1920, 1080)          # Kinect v2 colour, (width, height)
OBJECT_CROP = 500                  # side of the square crop around the tag, px
MASK_THRESHOLD = 155               # JPEG masks: > 155 is object
SKIN_YCRCB_MIN = (80, 133, 77)
SKIN_YCRCB_MAX = (255, 173, 127)
SKIN_KERNEL = (4, 4)


def reference_results(folder: Path) -> dict | None:
    """The thesis's published numbers (``reference-results.yaml``), or None when the assets are absent.

    Only ever shown next to ours, in comparison tables and figures.
    """
    from handoverlib.config import read_yaml_mapping
    from handoverlib.errors import HandoverError

    path = Path(folder) / "reference-results.yaml"
    if not path.is_file():
        return None
    return read_yaml_mapping(path, HandoverError)
