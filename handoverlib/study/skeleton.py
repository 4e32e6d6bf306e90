"""A new study's folder: the layout with commented ``study.yaml`` and ``session.yaml`` to fill in
(``handover study init``). Nothing is overwritten: a folder that already holds files is refused.
"""
from __future__ import annotations

import io
from pathlib import Path

from handoverlib.errors import HandoverError
from handoverlib.files import write_text_atomically
from handoverlib.imageio import read_bounded
from handoverlib.study.layout import StudyError

STUDY_YAML = """\
# The study's description (handoverlib reads name, objects and test_objects).
name: {name}

# Every tagged object handed over in the recordings: its AprilTag id (tag36h11) -> its name.
# Each needs a reference object in objects/: <tag>.jpg, <tag>_mask.jpg and a line of
# objects/objects.db. `handover objects add STUDY SHOT --name NAME` makes all three from a
# photograph of the object with its tag, and names it here.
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


def named_object_text(study_yaml: str | Path, tag_id: int, name: str, *, replace: bool = False) -> str:
    """The text of a ``study.yaml`` with ``tag_id: name`` in its ``objects``, its comments and
    order kept; nothing is written (``handover objects add`` writes it once the object is in).

    Raises
    ------
    StudyError
        The file is not YAML, not a mapping (an empty file is an empty study), its ``objects`` is
        not a mapping, or the tag is named already with another name (unless ``replace``).
    """
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError
    from ruamel.yaml.scalarstring import DoubleQuotedScalarString

    study_yaml = Path(study_yaml)
    yaml = YAML()                       # round trip: the user's comments stay
    try:
        data = yaml.load(read_bounded(study_yaml, 1 << 20, error=StudyError).decode("utf-8-sig"))
    except (YAMLError, UnicodeDecodeError) as exc:
        raise StudyError(f"{study_yaml}: not readable YAML ({str(exc)[:200]})") from exc
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise StudyError(f"{study_yaml}: not a YAML mapping")
    if data.get("objects") is None:
        data["objects"] = {}
    listed = data["objects"]
    if not isinstance(listed, dict):
        raise StudyError(f"{study_yaml}: objects must map tag ids to names")
    keys = {int(k): k for k in listed if str(k).strip().lstrip("-").isdigit()}
    named = listed.get(keys[tag_id]) if tag_id in keys else None
    if named is not None and str(named) != name and not replace:
        raise StudyError(f"{study_yaml}: tag {tag_id} is {str(named)[:60]!r} already; --replace to rename it")
    # the study is read by PyYAML (YAML 1.1), where an unquoted yes/no/on/off is a boolean
    listed[keys.get(tag_id, tag_id)] = name if _yaml_safe(name) else DoubleQuotedScalarString(name)
    stream = io.StringIO()
    yaml.dump(data, stream)
    return stream.getvalue()


def _yaml_safe(name: str) -> bool:
    """Whether ``name`` reads back as itself unquoted, in YAML 1.1 (PyYAML) as in 1.2."""
    import yaml

    try:
        return yaml.safe_load(name) == name
    except yaml.YAMLError:
        return False
