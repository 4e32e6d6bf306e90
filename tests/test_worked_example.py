"""The user guide's worked example (issue 36): a twin study exported as a lab would have it
(one session a ROS bag, the others JPEG folders, the captures and a tagged shot of every training
object; no truth, no reference objects, no test captures), taken through the guide's commands
alone: ``handover objects add`` for every object, ``study check``, ``extract``, ``cluster``,
``train`` and ``figures`` on a profile that points at it.

The classes found from the made objects must agree with those the twin's own references give
(adjusted Rand >= 0.9 on the samples both keep). The twin is the ci profile's with 6 participants
in place of 3: on the ci twin's 94 samples the clustering is too fragile for the comparison to
mean anything (references cut from the shots with the true masks, the best ``objects add`` can
do, moved its k from 6 to 7, adjusted Rand 0.87); with 6 participants (about 195 samples) they
give the twin's classes exactly (1.0).

Every command runs in a workspace of its own (``HANDOVER_WORKSPACE``: the repository's profiles
and notebooks, its own ``data/`` and ``reports/``), so nothing is written into the repository.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest
from sklearn.metrics import adjusted_rand_score

from conftest import REPO, WORKSPACE
from handoverlib.synth import generate_study
from handoverlib.synth.catalogue import TRAINING
from handoverlib.synth.export import export_as_user
from handoverlib.workflow.profiles import load_profile

pytestmark = pytest.mark.slow

PARTICIPANTS = 6
#: The training objects a user knows to be glass (the twin's catalogue: parts of material "glass").
GLASS = {spec.name for spec in TRAINING if any(part.material == "glass" for part in spec.parts)}
#: The report's notebooks a recorded study without test captures runs (the guide's list, less
#: the explorer and the text-vs-code comparison, which read what these do).
NOTEBOOKS = ("reference_objects", "extraction", "clustering")


def handover(*args, env: dict, check: bool = True) -> subprocess.CompletedProcess:
    """One ``handover`` command, as a user types it (its output kept for the failure message)."""
    script = Path(sys.executable).with_name("handover")
    command = [str(script)] if script.is_file() else [sys.executable, "-m", "handoverlib.workflow.cli"]
    done = subprocess.run([*command, *map(str, args)], env=env, capture_output=True, text=True, timeout=900)
    if check:
        assert done.returncode == 0, f"handover {' '.join(map(str, args))}: exit {done.returncode}\n" \
                                     f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


@pytest.fixture(scope="module")
def workspace(tmp_path_factory) -> tuple[Path, dict]:
    """A workspace of the repository's profiles and notebooks with its own data and reports, and
    the environment that points the commands at it."""
    root = tmp_path_factory.mktemp("workspace")
    for part in ("params", "notebooks"):
        (root / part).symlink_to(REPO / part, target_is_directory=True)
    env = {**os.environ, "HANDOVER_WORKSPACE": str(root)}
    if WORKSPACE.thesis_data.is_dir():           # the classes named as the thesis's, as in the repository
        env["HANDOVER_THESIS_DATA"] = str(WORKSPACE.thesis_data)
    return root, env


@pytest.fixture(scope="module")
def twin(tmp_path_factory, workspace) -> dict:
    """The twin, and the classes its own references give through the same commands."""
    _, env = workspace
    folder = tmp_path_factory.mktemp("twin")
    config = load_profile("ci", WORKSPACE).settings.study
    study = generate_study(replace(config, participants=PARTICIPANTS), folder / "study", workers=2, progress=False)
    handover("extract", study, "--out", folder / "extracted", "--workers", 2, env=env)
    handover("cluster", folder / "extracted" / "samples.parquet", "--out", folder / "classes", "--profile", "ci",
             env=env)
    return {"study": study, "samples": folder / "extracted" / "samples.parquet",
            "rejections": folder / "extracted" / "rejections.parquet", "classes": folder / "classes"}


def _samples(path: Path, manifest: Path | None = None) -> pd.DataFrame:
    """A samples (or rejections) table, an exported study's bag frames named as the twin's files."""
    table = pd.read_parquet(path)
    if manifest is not None:
        bag = json.loads(manifest.read_text())["bag"]
        here = table["session"] == bag["session"]
        table.loc[here, "frame"] = table.loc[here, "frame"].map(bag["frames"])
    return table.sort_values(["session", "frame"]).reset_index(drop=True)


def _classes(folder: Path) -> pd.Series:
    """Object -> its cluster, from ``handover cluster``'s Table 4.2."""
    return pd.read_csv(folder / "table4_2_assignment.csv", index_col=0)["cluster"]


def test_the_export_extracts_as_its_twin(twin, workspace, tmp_path):
    """The export with the twin's own objects put in (a shortcut, not the worked example): the
    study check finds nothing, and the bag session and the JPEG folders give the twin's samples
    and rejections, frame for frame."""
    _, env = workspace
    exported = export_as_user(twin["study"], tmp_path / "lab")
    assert not any((exported.root / part).exists() for part in ("truth", "test-captures"))
    assert not any((exported.root / "objects").iterdir())
    done = handover("study", "check", exported.root, env=env, check=False)
    assert done.returncode == 2 and "objects" in done.stdout            # no reference object yet
    for file in (twin["study"] / "objects").iterdir():
        shutil.copyfile(file, exported.root / "objects" / file.name)
    handover("study", "check", exported.root, env=env)
    handover("extract", exported.root, "--out", tmp_path / "extracted", "--workers", 2, env=env)
    for table in ("samples", "rejections"):
        ours = _samples(tmp_path / "extracted" / f"{table}.parquet", exported.manifest).drop(columns="study")
        theirs = _samples(twin[table]).drop(columns="study")
        pd.testing.assert_frame_equal(ours, theirs)


def test_worked_example(twin, workspace, tmp_path):
    """The guide's commands alone, from the export to the report."""
    root, env = workspace
    exported = export_as_user(twin["study"], tmp_path / "lab")
    study = exported.root
    by_hand = []
    own = twin["study"] / "objects"             # stands in for the user's hand-made (GIMP) references
    for obj in json.loads(exported.manifest.read_text())["objects"]:
        if obj["name"] not in GLASS:
            done = handover("objects", "add", study, study / obj["capture"], "--name", obj["name"],
                            "--tag", obj["tag_id"], env=env, check=False)
            assert done.returncode == 0, done.stderr[-2000:]
            continue
        # the guide: objects add finds a glass object by its label only; a user who knows the
        # object is glass makes it by hand
        handover("objects", "add", study, own / f"{obj['tag_id']}.jpg", "--mask", own / f"{obj['tag_id']}_mask.jpg",
                 "--name", obj["name"], env=env)
        by_hand.append(obj["name"])
    assert sorted(by_hand) == ["bottle", "glass", "pitcher"]
    handover("study", "check", study, env=env)
    profile = tmp_path / "lab.yaml"
    profile.write_text(f"extends: ci\ndescription: the worked example, the twin as a lab records it\n"
                       f"study_dir: {study}\nstudy: null\n")
    cache = root / "data" / "extracted" / "lab" / "auto"          # the profile's own: train and the notebooks reuse it
    handover("extract", study, "--out", cache, "--workers", 2, env=env)
    handover("cluster", cache / "samples.parquet", "--out", tmp_path / "classes", "--profile", profile, env=env)
    handover("train", "--profile", profile, "--out", tmp_path / "model" / "model.pt", env=env)
    assert (tmp_path / "model" / "model.pt").is_file()
    handover("figures", "--profile", profile, *(a for n in NOTEBOOKS for a in ("--only", n)), env=env)
    report = root / "reports" / "lab"
    assert (report / "index.html").stat().st_size > 0
    assert (report / "clustering" / "table4_2_assignment.csv").is_file()
    # the classes from the made objects against those of the twin's own references
    made, own = _samples(cache / "samples.parquet", exported.manifest), _samples(twin["samples"])
    both = made.merge(own, on=["session", "frame"], suffixes=("_made", "_own"))
    assert len(both) >= 0.8 * len(own), (len(made), len(own), len(both))     # made objects lose few samples
    ari = adjusted_rand_score(both["object_made"].map(_classes(tmp_path / "classes")),
                              both["object_own"].map(_classes(twin["classes"])))
    assert ari >= 0.9, (ari, len(both))
