"""The thesis's published assets: download them, and read them as a study.

The author's public repository (``ximonsson/robot-human-handovers`` on GitHub) holds the 15
reference objects, the 27 Kinect shots they were cut from, the prepared test images, a few
handover frames and the result figures; the handover recordings were never published.
:func:`download_thesis_assets` fetches those files into the layout of ``../shared/thesis-data``
(checksums from :data:`MANIFEST`), and :func:`assemble_study` turns either folder into a study
(the study layout, :mod:`handoverlib.study.layout`) whose recordings, missing from the assets,
come from a twin rendered with the real reference objects.

Nothing here writes into the assets folder: the study is made of symbolic links beside it.
"""
from __future__ import annotations

import csv
import logging
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml

from handoverlib.config import read_yaml_mapping
from handoverlib.errors import HandoverError
from handoverlib.thesis import TEST_OBJECTS, TRAINING_OBJECTS

log = logging.getLogger(__name__)

REPOSITORY = "ximonsson/robot-human-handovers"
#: The commit the checksums in :data:`MANIFEST` were taken at (``$HANDOVER_ASSETS_REF`` overrides).
DEFAULT_REF = "81d645f4515b6013b5cf8d2cf2f0a29b79ff2cdf"
MANIFEST = Path(__file__).with_name("thesis_assets.csv")

#: The hand labels of the 12 new objects (thesis Table 4.3): written into the downloaded
#: ``test-images-sample/labels.csv``, which the repository does not have.
TABLE_4_3_CLASSES = {"beer glass": "B", "bottle": "B", "carafe": "B", "cup": "B", "fork": "A", "glass": "B",
                     "knife": "A", "scissors": "A", "spatula": "A", "spoon": "A", "wine glass": "B",
                     "wooden spoon": "A"}


class AssetsError(HandoverError):
    """The thesis assets are missing, incomplete or failed their checksum."""


@dataclass(frozen=True)
class AssetFile:
    """One file of the assets: where it goes, where it is in the repository, its SHA-256."""

    path: str
    source: str
    sha256: str


def read_manifest(path: Path = MANIFEST) -> list[AssetFile]:
    with open(path, newline="") as f:
        return [AssetFile(r["path"], r["source"], r["sha256"]) for r in csv.DictReader(f)]


def base_url(ref: str | None = None) -> str:
    ref = ref or os.environ.get("HANDOVER_ASSETS_REF") or DEFAULT_REF
    return f"https://raw.githubusercontent.com/{REPOSITORY}/{ref}/"


def is_assets_folder(folder: Path) -> bool:
    """Whether ``folder`` looks like the thesis assets (reference objects and captures)."""
    folder = Path(folder)
    return (folder / "objects" / "objects.db").is_file() and (folder / "captures" / "registered").is_dir()


def download_thesis_assets(dest: str | Path, *, url: str | None = None, progress: bool = True) -> Path:
    """Download the published assets into ``dest`` (files already there with the right checksum are kept).

    Parameters
    ----------
    dest : path
        The folder to fill (``data/thesis-assets`` from ``make thesis-assets``).
    url : str, optional
        Base URL the repository paths are appended to (default: raw GitHub at :data:`DEFAULT_REF`).

    Raises
    ------
    AssetsError
        A file could not be fetched or its checksum differs (the message names it).
    """
    import pooch

    dest = Path(dest)
    files = read_manifest()
    url = url or base_url()
    fetcher = pooch.create(path=dest, base_url=url, registry={f.path: f"sha256:{f.sha256}" for f in files},
                           urls={f.path: url + f.source for f in files}, retry_if_failed=2)
    downloader = pooch.HTTPDownloader(progressbar=progress)
    for f in files:
        try:
            fetcher.fetch(f.path, downloader=downloader)
        except Exception as exc:        # requests' and pooch's errors: name the file
            raise AssetsError(f"could not fetch {f.path} from {url + f.source}: {exc}") from exc
    write_test_labels(dest / "test-images-sample")
    write_captures_table(dest / "captures")
    log.info("thesis assets in %s (%d files)", dest, len(files))
    return dest


def write_test_labels(folder: Path) -> Path:
    """``labels.csv`` of prepared test images named ``new-<object>_<id>_<n>.jpg`` (Table 4.3 classes)."""
    rows = []
    for image in sorted(folder.glob("*.jpg")):
        object_id = int(image.stem.split("_")[1])
        name = TEST_OBJECTS[object_id]
        rows.append({"image": image.name, "object": name, "object_id": object_id, "class": TABLE_4_3_CLASSES[name]})
    path = folder / "labels.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, ["image", "object", "object_id", "class"])
        writer.writeheader()
        writer.writerows(rows)
    return path


def write_captures_table(folder: Path) -> Path:
    """``captures.csv`` (shot, tag id, object): the repository names only some shots, so the tag is
    detected in each full-resolution shot (the one nearest the image centre when there are several)."""
    import cv2
    import numpy as np

    from handoverlib.imageio import read_image
    from handoverlib.frames.tags import TagDetector

    by_name = {v: k for k, v in TRAINING_OBJECTS.items()}
    rows = []
    with TagDetector() as detector:
        for image in sorted((folder / "rgb").glob("*.jpg"), key=lambda p: (not p.stem.isdigit(), p.stem.zfill(4) if p.stem.isdigit() else p.stem)):
            if image.stem in by_name:
                rows.append({"capture": image.stem, "tag_id": by_name[image.stem], "object": image.stem})
                continue
            colour = read_image(image, mirrored=True)
            found = detector.detect(cv2.cvtColor(colour, cv2.COLOR_BGR2GRAY))
            if not found:
                log.warning("%s: no tag found; the shot is left out", image)
                continue
            centre = np.array(colour.shape[1::-1]) / 2
            tag = min(found, key=lambda d: float(np.linalg.norm(d.centre - centre))).tag_id
            rows.append({"capture": image.stem, "tag_id": tag, "object": TRAINING_OBJECTS.get(tag, "unused-object")})
    path = folder / "captures.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, ["capture", "tag_id", "object"])
        writer.writeheader()
        writer.writerows(rows)
    return path


# ----------------------------------------------------------------------------- as a study
def _link(target: Path, link: Path) -> None:
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(target.resolve(), target_is_directory=target.is_dir())


def assemble_study(assets: str | Path, out: str | Path, recordings: str | Path | None = None,
                   name: str = "thesis-assets") -> Path:
    """Write a study folder ``out`` that reads the assets (symbolic links, nothing copied).

    Parameters
    ----------
    assets : path
        ``../shared/thesis-data`` or a folder from :func:`download_thesis_assets`.
    out : path
        The study folder (replaced).
    recordings : path, optional
        A study whose ``recordings/`` and ``truth/`` stand in for the unpublished recordings
        (the twin rendered with the real reference objects, ``objects_source: real``).

    The training captures are ``captures/<object>/`` by ``captures.csv`` (the unused object, tag
    13, is left out); the prepared test images are ``prepared-test/``; ``study.yaml`` names the
    test objects with the classes of their ``labels.csv``.

    Raises
    ------
    AssetsError
        ``assets`` is not an assets folder.
    """
    assets, out = Path(assets), Path(out)
    if not is_assets_folder(assets):
        raise AssetsError(f"{assets}: not the thesis assets (needs objects/objects.db and captures/registered/); "
                          "run `make thesis-assets` to download them")
    if out.is_symlink() or out.is_file():
        out.unlink()
    elif out.exists():
        shutil.rmtree(out)
    _link(assets / "objects", out / "objects")
    shots = _captures_table(assets / "captures")
    counts: dict[str, int] = {}
    for shot, obj in shots:
        k = counts.get(obj, 0)
        counts[obj] = k + 1
        folder = out / "captures" / obj.replace(" ", "-")
        _link(assets / "captures" / "registered" / f"{shot}.jpg", folder / "registered" / f"{k}.jpg")
        _link(assets / "captures" / "depth" / shot, folder / "depth" / str(k))
    test = assets / "test-images-sample"
    test_objects = {}
    if (test / "labels.csv").is_file():
        _link(test, out / "prepared-test")
        with open(test / "labels.csv", newline="") as f:
            test_objects = {int(r["object_id"]): [r["object"], r["class"]] for r in csv.DictReader(f)}
    sessions = []
    if recordings is not None:
        recordings = Path(recordings)
        for part in ("recordings", "truth"):
            if (recordings / part).is_dir():
                _link(recordings / part, out / part)
        sessions = read_yaml_mapping(recordings / "study.yaml", AssetsError).get("sessions", [])
    description = {"name": name, "source": str(assets.resolve()),
                   "recordings_from": str(Path(recordings).resolve()) if recordings else None,
                   "camera": "Kinect v2", "tag_family": "tag36h11", "objects": dict(TRAINING_OBJECTS),
                   "test_objects": test_objects, "sessions": sessions}
    (out / "study.yaml").write_text(yaml.safe_dump(description, sort_keys=False))
    log.info("study %s: %d captures of %d objects from %s", out, len(shots), len(counts), assets)
    return out


def _captures_table(folder: Path) -> list[tuple[str, str]]:
    path = folder / "captures.csv"
    if not path.is_file():
        raise AssetsError(f"{path}: missing (download the assets again, or run write_captures_table)")
    with open(path, newline="") as f:
        return [(r["capture"], r["object"]) for r in csv.DictReader(f)
                if r["object"] != "unused-object" and int(r["tag_id"]) in TRAINING_OBJECTS]
