"""A new study's folder: the layout with commented ``study.yaml`` and ``session.yaml`` to fill in
(``handover study init``). Nothing is overwritten: a folder that already holds files is refused.
"""
from __future__ import annotations

from pathlib import Path

from handoverlib.errors import HandoverError
from handoverlib.files import write_text_atomically

STUDY_YAML = """\
# The study's description (handoverlib reads name, objects and test_objects).
name: {name}

# Every tagged object handed over in the recordings: its AprilTag id (tag36h11) -> its name.
# Each needs a reference object in objects/: <tag>.jpg, <tag>_mask.jpg and a line of
# objects/objects.db (handoverlib.frames.objects.write_object_library writes the db from them;
# the user guide's own-recordings page shows how).
objects:
  2: hammer
  15: can

# Objects never handed over, photographed only (test-captures/<name>/): id -> [name, class].
# The class is the label a classifier trained on the clustering's classes should give them.
test_objects: {{}}
"""

SESSION_YAML = """\
# One handover session: who gives and who receives (participant ids; two different people).
giver: p01
receiver: p02
# The frames are rgb/*.jpg (mirrored, as the Kinect stores them), a video file, or a ROS bag
# (a .bag file, or a ROS 2 bag folder). A bag with several image topics needs its colour one:
# colour_topic: /camera/color/image_raw/compressed
"""

README = """\
A handoverlib study (handover study init). Fill in study.yaml, then:

  objects/                  reference objects: <tag>.jpg, <tag>_mask.jpg, objects.db
  recordings/<session>/     session.yaml and rgb/*.jpg (or a video, or a ROS bag)
  captures/<object>/        registered/<n>.jpg + depth/<n>: RGB-D captures of each object
  test-captures/<object>/   the same, of objects never handed over

handover study check {name} lists every problem before a run.
"""


def init_study(folder: str | Path, name: str | None = None) -> list[Path]:
    """Write a study skeleton into ``folder`` (made when missing); returns the files written.

    Raises
    ------
    HandoverError
        ``folder`` exists and is not an empty folder.
    """
    folder = Path(folder)
    if folder.exists() and (not folder.is_dir() or any(folder.iterdir())):
        raise HandoverError(f"{folder}: already exists and is not an empty folder; give a new one")
    name = name or folder.resolve().name
    for part in ("objects", "recordings/session-01/rgb", "captures", "test-captures"):
        (folder / part).mkdir(parents=True, exist_ok=True)
    return [write_text_atomically(folder / "study.yaml", STUDY_YAML.format(name=name)),
            write_text_atomically(folder / "recordings" / "session-01" / "session.yaml", SESSION_YAML),
            write_text_atomically(folder / "README.txt", README.format(name=folder))]
