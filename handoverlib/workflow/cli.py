"""The ``handover`` command line: one subcommand per stage.

``handover synth --profile NAME [--out DIR]``
    Writes the synthetic twin of the study (files and truth) for a profile.
``handover extract STUDY [--out DIR]``
    Every frame of every session -> ``samples.parquet`` and ``rejections.parquet`` (and
    ``frames.parquet`` with every frame's cues, ``skin.csv`` with each giver's skin range).
``handover cluster SAMPLES --out DIR [--profile NAME] [--k K]``
    The k-means sweep, the chosen k, the object -> cluster assignment and the class settings as CSV,
    with the profile's clustering settings (``--k-min``, ``--k-max``, ``--rule`` and
    ``--convention`` over them), under the file names the clustering notebook writes.
``handover train --profile NAME [--out FILE]``
    Trains the profile's classifier on every training image and writes the model, its classes and
    its preprocessing (default ``reports/<profile>/classification/model.pt``).
``handover predict --model FILE IMAGE...``
    One line per image: path, predicted class, the training objects of that class, probability.
``handover figures --profile NAME``
    Executes the notebooks with papermill into ``reports/<profile>/`` (what ``make figures`` runs).
``handover explore --profile NAME [--port 8866] [--prepare-only]``
    Serves the cluster explorer (notebook 05) for a profile as a web page of its own with Voila
    (what ``make explore`` runs); ``--prepare-only`` writes the page's notebook and prints its path.
``handover assets [--out DIR]``
    Downloads the thesis's published assets from the author's repository, checksums verified
    (default ``data/thesis-assets``, which the ``thesis-assets`` profile reads when
    ``../shared/thesis-data`` is absent).
``handover extract-frame FRAME --objects DIR``
    Prints the observation of one Kinect frame (or its rejection) as JSON; exit status 0 for an
    observation, 1 for a rejection, 2 for bad arguments or an unreadable objects folder.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from handoverlib import __version__
from handoverlib.errors import HandoverError
from handoverlib.frames.geometry import CONVENTIONS
from handoverlib.workflow.workspace import Workspace


def _extract_frame(args: argparse.Namespace) -> int:
    from handoverlib.frames.extract import ExtractionSettings, Observation, extract_frame_file
    from handoverlib.frames.objects import load_objects
    from handoverlib.frames.tags import TagDetector

    objects = load_objects(args.objects)
    settings = ExtractionSettings(convention=args.convention)
    with TagDetector() as detector:
        result = extract_frame_file(args.frame, objects, detector, settings, mirrored=not args.not_mirrored)
    out = {"frame": str(args.frame), "convention": args.convention, **result.to_dict()}
    print(json.dumps(out, indent=2))
    return 0 if isinstance(result, Observation) else 1


def _figures(args: argparse.Namespace) -> int:
    from handoverlib.workflow.runner import run_notebooks

    progress = logging.getLogger("handoverlib.workflow.runner")     # each notebook's time, on stdout
    handler = logging.StreamHandler(sys.stdout)
    handler.setFormatter(logging.Formatter("%(message)s"))
    progress.addHandler(handler)
    progress.setLevel(logging.INFO)
    progress.propagate = False
    try:
        run_notebooks(args.profile, Workspace.find(), force=args.force)
    finally:
        progress.removeHandler(handler)
        progress.propagate = True
    return 0


def _explore(args: argparse.Namespace) -> int:
    from handoverlib.workflow.explore_page import serve, voila_command, write_page

    workspace = Workspace.find()
    page = write_page(args.profile, workspace)
    if args.prepare_only:
        print(page)
        return 0
    print(" ".join(voila_command(page, args.port, args.ip)), flush=True)
    return serve(page, workspace, args.port, args.ip)


def _assets(args: argparse.Namespace) -> int:
    from handoverlib.study.assets import download_thesis_assets

    out = download_thesis_assets(args.out or Workspace.find().data / "thesis-assets", url=args.url)
    print(f"thesis assets in {out}")
    return 0


def _synth(args: argparse.Namespace) -> int:
    from handoverlib.synth.study import generate_study
    from handoverlib.workflow.profiles import load_profile

    profile = load_profile(args.profile, Workspace.find())
    if profile.settings.study is None:
        raise HandoverError(f"profile {profile.name!r} has no study: section (no twin to generate)")
    out = args.out or profile.twin_dir or profile.workspace.twin_dir(profile.name)
    generate_study(profile.settings.study, out, name=f"synthetic-{profile.name}", workers=args.workers,
                   real_objects=profile.workspace.thesis_data / "objects")
    print(f"synthetic study in {out}")
    return 0


def _extract(args: argparse.Namespace) -> int:
    from handoverlib.frames.extract import ExtractionSettings
    from handoverlib.study.extraction import StudyExtractionSettings, extract_study

    settings = StudyExtractionSettings(frame=ExtractionSettings(convention=args.convention),
                                       filter=args.filter, calibration=args.calibration)
    out = args.out or args.study / "extracted"
    result = extract_study(args.study, out, settings, workers=args.workers)
    print(f"{len(result.samples)} samples, {len(result.rejections)} rejections -> {out}")
    print(result.rejections["reason"].value_counts().to_string())
    return 0


def _cluster(args: argparse.Namespace) -> int:
    from handoverlib.clustering.estimator import HandoverClustering, assign_objects, assignment_table
    from handoverlib.clustering.tables import write_clustering_tables
    from handoverlib.workflow.profiles import load_profile

    samples = _read_samples(args.samples)
    profile = load_profile(args.profile, Workspace.find(), check=False)
    settings = _clustering_settings(profile.settings.clustering, args)
    convention = args.convention or profile.settings.convention
    model = HandoverClustering(**settings.estimator_params(), n_clusters=args.k).fit(samples)
    heat = assignment_table(samples["object"], model.labels_, model.k_)
    assignment = assign_objects(heat, rule=settings.rule)
    classes = _truth_classes(args.truth) if args.truth else None
    tables = write_clustering_tables(model, samples, assignment, heat, args.out, convention, classes, settings.rule)
    print(json.dumps(model.choice()))
    print(tables.assignment[["cluster", "share", "by_plurality", "cluster_kind"]].to_string())
    print(tables.clusterers.round(3).to_string())
    return 0


def _read_samples(path: Path):
    import pandas as pd

    if not path.is_file():
        raise HandoverError(f"{path}: no such samples table")
    samples = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    if "object" not in samples:
        raise HandoverError(f"{path}: the samples table has no 'object' column")
    return samples


def _clustering_settings(settings, args: argparse.Namespace):
    """The profile's clustering settings with the command line's --k-min, --k-max and --rule over them."""
    from dataclasses import replace

    lo, hi = settings.k_range
    k_range = (lo if args.k_min is None else args.k_min, hi if args.k_max is None else args.k_max)
    return replace(settings, k_range=k_range, rule=args.rule or settings.rule)


def _truth_classes(path: Path) -> dict[str, str]:
    import pandas as pd

    if not path.is_file():
        raise HandoverError(f"{path}: no such truth table")
    table = pd.read_csv(path)
    if not {"object", "class"} <= set(table):
        raise HandoverError(f"{path}: a truth table needs 'object' and 'class' columns")
    if "training" in table:
        table = table[table["training"].astype(bool)]
    return dict(zip(table["object"], table["class"].astype(str)))


def _train(args: argparse.Namespace) -> int:
    from handoverlib.classification.experiments import save_trained, train_final
    from handoverlib.study import Study
    from handoverlib.workflow.pipeline import prepare_classification
    from handoverlib.workflow.profiles import load_profile, prepare_study

    profile = load_profile(args.profile, Workspace.find())
    prepared = prepare_classification(Study.open(prepare_study(profile)), profile, require_test=False,
                                      inputs=False)
    data, config = prepared.data, prepared.config
    model, history = train_final(data, config)
    out = args.out or profile.report_dir / "classification" / "model.pt"
    save_trained(out, model, data, config)
    accuracy = f", final training accuracy {history.train_acc[-1]:.3f}" if history.train_acc else ""
    print(f"{out}: classes {', '.join(f'{c} ({len(o)} objects)' for c, o in data.class_objects.items())}; "
          f"{len(data.train.table)} training images{accuracy}")
    return 0


def _predict(args: argparse.Namespace) -> int:
    from handoverlib.classification import load_model, predict_files

    saved = load_model(args.model)
    table = predict_files(saved, args.images)
    failed = 0
    for row in table.to_dict("records"):
        if isinstance(row.get("error"), str):
            failed += 1
            print(f"{row['path']}\terror: {row['error']}", file=sys.stderr)
        else:
            print(f"{row['path']}\t{row['class']}\t{row['objects']}\t{row['probability']:.3f}")
    return 1 if failed else 0


def build_parser() -> argparse.ArgumentParser:
    """The command line; each stage's defaults are its settings dataclass's (one home per setting)."""
    from typing import get_args, get_type_hints

    from handoverlib.frames.extract import ExtractionSettings
    from handoverlib.study.extraction import StudyExtractionSettings

    FRAME_DEFAULTS, STUDY_DEFAULTS = ExtractionSettings(), StudyExtractionSettings()   # noqa: N806
    study_hints = get_type_hints(StudyExtractionSettings)
    parser = argparse.ArgumentParser(prog="handover", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"handoverlib {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("extract-frame", help="one frame -> handover observation as JSON")
    p.add_argument("frame", type=Path, help="colour frame (JPEG/PNG), mirrored like the Kinect's")
    p.add_argument("--objects", type=Path, required=True, help="folder with objects.db, <tag>.jpg, <tag>_mask.jpg")
    p.add_argument("--convention", choices=CONVENTIONS, default=FRAME_DEFAULTS.convention,
                   help="feature definitions: the thesis's text (corrected, default) or its code")
    p.add_argument("--not-mirrored", action="store_true", help="the frame is already unmirrored")
    p.set_defaults(run=_extract_frame)

    p = sub.add_parser("assets", help="download the thesis's published assets (checksums verified)")
    p.add_argument("--out", type=Path, help="destination (default: data/thesis-assets)")
    p.add_argument("--url", help="base URL of the repository's files (default: raw GitHub at the pinned commit)")
    p.set_defaults(run=_assets)

    p = sub.add_parser("synth", help="generate the synthetic twin of the study for a profile")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file (its study: block)")
    p.add_argument("--out", type=Path, help="study folder (default: the profile's study_dir)")
    p.add_argument("--workers", type=int, help="processes (default: every core; the files do not depend on it)")
    p.set_defaults(run=_synth)

    p = sub.add_parser("extract", help="every frame of a study -> samples and rejections tables")
    p.add_argument("study", type=Path, help="study folder (study.yaml, objects/, recordings/)")
    p.add_argument("--out", type=Path, help="output folder (default: STUDY/extracted)")
    p.add_argument("--filter", choices=get_args(study_hints["filter"]),
                   default=STUDY_DEFAULTS.filter,
                   help="auto: keep handover moments only (default); thesis: every flagged frame")
    p.add_argument("--calibration", choices=get_args(study_hints["calibration"]),
                   default=STUDY_DEFAULTS.calibration,
                   help="skin range per giver from their own frames (default) or the thesis's fixed one")
    p.add_argument("--convention", choices=CONVENTIONS, default=FRAME_DEFAULTS.convention)
    p.add_argument("--workers", type=int, help="processes (default: every core)")
    p.set_defaults(run=_extract)

    p = sub.add_parser("cluster", help="samples table -> k sweep, chosen k, object classes, class settings (CSV)")
    p.add_argument("samples", type=Path, help="samples.parquet or .csv from `handover extract`")
    p.add_argument("--out", type=Path, required=True, help="output folder (the clustering notebook's file names)")
    p.add_argument("--profile", default="default",
                   help="a name in params/ or a YAML file: its clustering: section and convention (default: default)")
    p.add_argument("--k", type=int, help="use this number of clusters instead of choosing one")
    p.add_argument("--k-min", type=int, help="smallest k of the sweep (default: the profile's k_range)")
    p.add_argument("--k-max", type=int, help="largest k of the sweep (default: the profile's k_range)")
    p.add_argument("--rule", choices=("plurality", "majority"),
                   help="objects without a majority: their largest cluster, flagged (thesis), or none "
                        "(default: the profile's)")
    p.add_argument("--convention", choices=CONVENTIONS,
                   help="the convention the samples were extracted with (rotation units; default: the profile's)")
    p.add_argument("--truth", type=Path, help="object -> class CSV (a twin's truth/objects.csv): report the "
                                              "adjusted Rand index of every clusterer against it")
    p.set_defaults(run=_cluster)

    p = sub.add_parser("train", help="train the profile's classifier on every training image -> model.pt")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--out", type=Path, help="model file (default reports/<profile>/classification/model.pt)")
    p.set_defaults(run=_train)

    p = sub.add_parser("predict", help="predict the handover class of RG-D images or raw captures")
    p.add_argument("--model", type=Path, required=True, help="a model.pt written by `handover train`")
    p.add_argument("images", nargs="+", type=Path,
                   help="prepared 227x227 RG-D images, or registered captures with their depth in ../depth/")
    p.set_defaults(run=_predict)

    p = sub.add_parser("figures", help="run every notebook headless for a profile -> reports/<profile>/")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--force", action="store_true", help="run every notebook, even those whose inputs are unchanged")
    p.set_defaults(run=_figures)

    p = sub.add_parser("explore", help="serve the cluster explorer (notebook 05) for a profile as a web page (Voila)")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--port", type=int, default=8866, help="the page's port (default 8866; the next free one if taken)")
    p.add_argument("--ip", default="localhost", help="the address to listen on (default localhost)")
    p.add_argument("--prepare-only", action="store_true", help="write the page's notebook, print its path, serve nothing")
    p.set_defaults(run=_explore)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return args.run(args)
    except HandoverError as exc:
        print(f"handover {args.command}: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
