"""Which twin changes move the real-image number: the capture rig's ablations, measured.

``python benchmarks/sim_to_real.py [--profile default] [--learners descriptors,compact] [--variants ...] [--seeds 0,1]``

For each variant of the twin's RGB-D capture rig (:class:`handoverlib.synth.rig.CaptureRigConfig`:
the thesis rig, the rig with one randomisation or artefact held fixed or off, the dark-mat
setting the twin had before), the profile's captures are rendered again into a temporary copy
of its study (the recordings and the clustering's classes stay the same), and each learner is
cross-validated on the same leakage-free folds (:func:`handoverlib.classification.methods.compare_methods`).
Printed per variant and learner: twin validation and test accuracy, the worst test object,
the glass objects, and the balanced accuracy on the real thesis test images, which are only
evaluated (nothing is chosen by them). With ``--seeds`` every variant is rendered once per
seed (the study's own seed by default): the objects' renders (their parts' texture noise) and
their captures are drawn again from it, the recordings, the classes and the study's files stay
as they are; the spread between seeds is how far one twin's test accuracy can be trusted.
Nothing is written into the repository.
"""
from __future__ import annotations

import argparse
import logging
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from handoverlib.classification.classes import glass_objects  # noqa: E402
from handoverlib.classification.experiments import prepare_data  # noqa: E402
from handoverlib.classification.methods import RealImages, compare_methods  # noqa: E402
from handoverlib.rgbd.prepare import read_prepared_folder
from handoverlib.frames.tags import TagDetector  # noqa: E402
from handoverlib.study.layout import Study  # noqa: E402
from handoverlib.synth.study import reference_objects, write_captures  # noqa: E402
from handoverlib.workflow.pipeline import classes_for_profile  # noqa: E402
from handoverlib.workflow.profiles import load_profile, prepare_study  # noqa: E402

VARIANTS = {
    "thesis rig": {},
    "no registration (colour kept where depth is missing)": {"capture_fixed": ["registration"]},
    "glass as before (opaque-looking with no depth)": {"capture_fixed": ["glass"]},
    "object colours fixed": {"capture_fixed": ["colour"]},
    "light fixed": {"capture_fixed": ["light"]},
    "paper only": {"capture_fixed": ["background"]},
    "dark mat (the twin before)": {"capture_rig": "dark-mat"},
}


def _seed_list(text: str) -> list[int]:
    """``--seeds``: distinct integers >= 0 separated by commas."""
    try:
        seeds = [int(seed) for seed in text.split(",")]
    except ValueError:
        seeds = []
    if not seeds or min(seeds) < 0 or len(set(seeds)) < len(seeds):
        raise argparse.ArgumentTypeError(f"distinct integers >= 0 separated by commas, not {text!r}")
    return seeds


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default="default")
    parser.add_argument("--learners", default="descriptors,compact")
    parser.add_argument("--variants", default="|".join(VARIANTS), help="names of VARIANTS separated by |")
    parser.add_argument("--seeds", type=_seed_list, default=[],
                        help="capture seeds separated by commas (default: the profile's study seed)")
    args = parser.parse_args(argv)
    unknown = [name for name in args.variants.split("|") if name not in VARIANTS]
    if unknown:
        parser.error(f"unknown variants {unknown}: {' | '.join(VARIANTS)}")
    logging.basicConfig(level=logging.WARNING)
    profile = load_profile(args.profile)
    source = Study(prepare_study(profile))
    classes = classes_for_profile(source, profile, progress=False)
    config = profile.classification_config()
    real_table, real_images = read_prepared_folder(profile.workspace.thesis_data / "test-images-sample")
    keep = real_table["class"].isin(set(classes.object_class.values())).to_numpy()
    real = RealImages(real_images[keep], real_table["class"].to_numpy()[keep])
    seeds = args.seeds or [profile.settings.study.seed]
    rows = []
    for seed, name in ((seed, name) for seed in seeds for name in args.variants.split("|")):
        started = time.perf_counter()
        with tempfile.TemporaryDirectory(prefix="handover-sim2real-") as tmp:
            study_dir = Path(tmp) / "study"
            study_dir.mkdir()
            for part in ("study.yaml", "objects", "truth"):
                src = source.root / part
                (shutil.copytree if src.is_dir() else shutil.copy)(src, study_dir / part)
            synth = replace(profile.settings.study, seed=seed, **VARIANTS[name])
            write_captures(study_dir, reference_objects(synth, profile.workspace.thesis_data / "objects"), synth)
            study = Study(study_dir)
            with TagDetector() as detector:
                data = prepare_data(study, classes.object_class, classes.test_labels, config, detector=detector,
                                    progress=False)
            table = compare_methods(data, config, real=real, glass=tuple(glass_objects(source)),
                                    methods=tuple(args.learners.split(",")))
        for method, row in table.iterrows():
            rows.append({"variant": name, "seed": seed, "learner": method, **row.drop("description").to_dict()})
        print(f"{name}, seed {seed}: {time.perf_counter() - started:.0f} s", file=sys.stderr)
    frame = pd.DataFrame(rows).set_index(["variant", "seed", "learner"])
    with pd.option_context("display.width", 200, "display.max_columns", 20):
        print(frame.drop(columns=["folds"]).round(3).to_string())
        if len(seeds) > 1:
            numbers = frame.drop(columns=["folds", "worst_object"])
            spread = numbers.groupby(level=["variant", "learner"], sort=False).agg(["mean", "std"])
            print("\nover the seeds:")
            print(spread[["validation", "test", "worst_test_object", "real_balanced_accuracy"]].round(3).to_string())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
