"""The ``handover`` command line: one subcommand per stage.

``handover synth --profile NAME [--out DIR]``
    Writes the synthetic twin of the study (files and truth) for a profile.
``handover extract STUDY [--out DIR]``
    Every frame of every session -> ``samples.parquet`` and ``rejections.parquet`` (and
    ``frames.parquet`` with every frame's cues, ``skin.csv`` with each giver's skin range).
``handover cluster SAMPLES --out DIR``
    The k-means sweep, the chosen k, the object -> cluster assignment and the class settings as CSV.
``handover train --profile NAME [--out FILE]``
    Trains the profile's classifier on every training image and writes the model, its classes and
    its preprocessing (default ``reports/<profile>/classification/model.pt``).
``handover predict --model FILE IMAGE...``
    One line per image: path, predicted class, the training objects of that class, probability.
``handover figures --profile NAME``
    Executes the notebooks with papermill into ``reports/<profile>/`` (what ``make figures`` runs).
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

    run_notebooks(args.profile, force=args.force)
    return 0


def _assets(args: argparse.Namespace) -> int:
    from handoverlib.study.assets import download_thesis_assets
    from handoverlib.workflow.profiles import REPO_ROOT

    out = download_thesis_assets(args.out or REPO_ROOT / "data" / "thesis-assets", url=args.url)
    print(f"thesis assets in {out}")
    return 0


def _synth(args: argparse.Namespace) -> int:
    from handoverlib.workflow.profiles import load_profile, resolve_study_dir, synth_config
    from handoverlib.synth.study import generate_study

    params = load_profile(args.profile)
    out = args.out or resolve_study_dir(params, args.profile)
    generate_study(synth_config(params), out, name=f"synthetic-{args.profile}", workers=args.workers)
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
    import pandas as pd

    from handoverlib.clustering.estimator import HandoverClustering, assign_objects, assignment_table, cluster_settings, compare_clusterers

    path = args.samples
    if not path.is_file():
        raise HandoverError(f"{path}: no such samples table")
    samples = pd.read_parquet(path) if path.suffix == ".parquet" else pd.read_csv(path)
    if "object" not in samples:
        raise HandoverError(f"{path}: the samples table has no 'object' column")
    model = HandoverClustering(k_range=(args.k_min, args.k_max), n_clusters=args.k).fit(samples)
    heat = assignment_table(samples["object"], model.labels_, model.k_)
    assignment = assign_objects(heat, rule=args.rule)
    args.out.mkdir(parents=True, exist_ok=True)
    model.sweep_.table().to_csv(args.out / "sweep.csv", index=False)
    (args.out / "choice.json").write_text(json.dumps(model.choice(), indent=2))
    model.principal_axes().to_csv(args.out / "principal_axes.csv")
    heat.to_csv(args.out / "heat_map.csv")
    assignment.to_csv(args.out / "assignment.csv")
    cluster_settings(samples, model.labels_, args.convention).to_csv(args.out / "cluster_settings.csv")
    classes = _truth_classes(args.truth) if args.truth else None
    comparison = compare_clusterers(model, samples, classes, rule=args.rule)
    comparison.summary.to_csv(args.out / "clusterers.csv")
    comparison.assignments.to_csv(args.out / "clusterers_assignment.csv")
    print(json.dumps(model.choice()))
    print(assignment[["cluster", "share", "by_plurality", "cluster_kind"]].to_string())
    print(comparison.summary.round(3).to_string())
    return 0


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
    from handoverlib.classification.experiments import ClassificationConfig, feature_bank, prepare_data, save_trained, train_final
    from handoverlib.workflow.profiles import load_profile, prepare_study
    from handoverlib.workflow.pipeline import classes_for_profile
    from handoverlib.workflow.runner import REPORTS_DIR
    from handoverlib.study.layout import Study
    from handoverlib.frames.tags import TagDetector

    params = load_profile(args.profile)
    name = Path(args.profile).stem
    study = Study.open(prepare_study(params, name))
    config = ClassificationConfig.from_params(params)
    classes = classes_for_profile(study, params, name)
    with TagDetector() as detector:
        data = prepare_data(study, classes.object_class, classes.test_labels, config, detector=detector,
                            prepared_test=classes.prepared_test, require_test=False)
    model, history = train_final(data, config, bank=feature_bank(data, config))
    out = args.out or REPORTS_DIR / name / "classification" / "model.pt"
    save_trained(out, model, data, config)
    accuracy = f", final training accuracy {history.train_acc[-1]:.3f}" if history.train_acc else ""
    print(f"{out}: classes {', '.join(f'{c} ({len(o)} objects)' for c, o in data.class_objects.items())}; "
          f"{len(data.train.table)} training images{accuracy}")
    return 0


def _predict(args: argparse.Namespace) -> int:
    from handoverlib.classification.experiments import predict_files
    from handoverlib.classification.training import load_model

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
    parser = argparse.ArgumentParser(prog="handover", description=__doc__.splitlines()[0])
    parser.add_argument("--version", action="version", version=f"handoverlib {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("extract-frame", help="one frame -> handover observation as JSON")
    p.add_argument("frame", type=Path, help="colour frame (JPEG/PNG), mirrored like the Kinect's")
    p.add_argument("--objects", type=Path, required=True, help="folder with objects.db, <tag>.jpg, <tag>_mask.jpg")
    p.add_argument("--convention", choices=CONVENTIONS, default="corrected",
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
    p.add_argument("--filter", choices=("auto", "thesis"), default="auto",
                   help="auto: keep handover moments only (default); thesis: every flagged frame")
    p.add_argument("--calibration", choices=("per-giver", "fixed"), default="per-giver",
                   help="skin range per giver from their own frames (default) or the thesis's fixed one")
    p.add_argument("--convention", choices=CONVENTIONS, default="corrected")
    p.add_argument("--workers", type=int, help="processes (default: every core)")
    p.set_defaults(run=_extract)

    p = sub.add_parser("cluster", help="samples table -> k sweep, chosen k, object classes, class settings (CSV)")
    p.add_argument("samples", type=Path, help="samples.parquet or .csv from `handover extract`")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--k", type=int, help="use this number of clusters instead of choosing one")
    p.add_argument("--k-min", type=int, default=2)
    p.add_argument("--k-max", type=int, default=15)
    p.add_argument("--rule", choices=("plurality", "majority"), default="plurality",
                   help="objects without a majority: their largest cluster, flagged (thesis), or none")
    p.add_argument("--convention", choices=CONVENTIONS, default="corrected",
                   help="the convention the samples were extracted with (rotation units)")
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
