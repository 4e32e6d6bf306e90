"""The tag-free twin observed with its true poses: what a locator that makes no error gives (issue 41).

Runs the study extraction on a profile's tag-free twin with every frame's object "located" at
its true pose (the twin's ``truth/frames.csv`` homography, where its tag place is in the ROI):
the tag path's chain, the calibration and the moment filter run unchanged on these poses. The
result is printed next to the profile's tag and tag-free extractions (cached; generated, with
the twins, when missing, as ``handover figures --only tagless`` makes them): the clustering's k
and adjusted Rand, and the filter's precision, that the tag-free twin's own grasps give with
correct observations.

Usage::

    .venv/bin/python tools/tagless_oracle.py [--profile default] [--out /tmp/tagless-oracle]

The extraction's per-frame tag-free observation is swapped for the truth's in this process only
(``handoverlib.study.extraction._observed_without_tags``), with one worker.
"""
from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import handoverlib.study.extraction as extraction  # noqa: E402
from handoverlib.classification.classes import true_classes  # noqa: E402
from handoverlib.frames.extract import (ExtractionConfig, FrameAnalysis, Rejection, RejectionReason,  # noqa: E402
                                        analyse_frame)
from handoverlib.frames.tagless import TaglessPose, pose_as_tag  # noqa: E402
from handoverlib.study.settings import StudyExtractionConfig  # noqa: E402
from handoverlib.synth.evaluate import compare_extractions, truth_homography  # noqa: E402
from handoverlib.workflow.pipeline import tag_and_tagless  # noqa: E402
from handoverlib.workflow.profiles import load_profile  # noqa: E402


def truth_observer(truth: pd.DataFrame):
    """A stand-in for the extraction's tag-free observation that takes each frame's true pose."""
    by_frame = truth.set_index(["session", "frame"])

    def observe(chunk, todo, settings):
        for name, frame in extraction.read_frames(Path(chunk.source), todo, mirrored=chunk.mirrored,
                                                  flip_view=True):
            row = by_frame.loc[(chunk.session, name)]
            if isinstance(frame, Exception) or not row["tag_in_roi"] or pd.isna(row["homography"]):
                yield name, (frame if isinstance(frame, Exception)
                             else FrameAnalysis(Rejection(RejectionReason.NO_OBJECT_FOUND, "no true pose in the ROI")))
                continue
            tag_id = int(row["tag_id"])
            pose = TaglessPose(tag_id, truth_homography(row), 0.0, 1.0)
            yield name, analyse_frame(frame, extraction._W.objects, extraction._W.detector, settings,
                                      tags=[pose_as_tag(pose, extraction._W.objects[tag_id])])
    return observe


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--out", type=Path, default=Path("/tmp/tagless-oracle"))
    args = parser.parse_args(argv)
    profile = load_profile(args.profile)
    out = args.out.resolve()
    if REPO in (out, *out.parents):
        parser.error(f"--out {out} is inside the repository: give a scratch folder (it is emptied)")
    twins = tag_and_tagless(profile, progress=True)
    if not twins:
        parser.error(f"the profile {profile.name} has no twin")
    (tagged, tag_run), (tagfree, tagless_run) = twins["tag"], twins["tagless"]
    runs = {"tag": tag_run, "tagless": tagless_run}
    shutil.rmtree(out, ignore_errors=True)
    extraction._observed_without_tags = truth_observer(tagfree.truth("frames"))
    settings = StudyExtractionConfig(frame=ExtractionConfig(convention="corrected"), observation="tagless")
    runs["tagless, true poses"] = extraction.extract_study(tagfree, out, settings, workers=1, progress=False)
    truth = {"tag": tagged.truth("frames"), "tagless": tagfree.truth("frames"),
             "tagless, true poses": tagfree.truth("frames")}
    table = compare_extractions(runs, truth, profile.settings.clustering, true_classes(tagged))
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(table.drop(columns="frames_differing_from_first").round(3).T)
    return 0


if __name__ == "__main__":
    sys.exit(main())
