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
``handover settings --model FILE [--settings FILE] [--draw DIR] CAPTURE...``
    One JSON line per registered RGB-D capture: the object's class, the rotation to present it in,
    the grasp rectangle and the receiver's part (capture px and object frame), the end's
    confidence; a rejected capture (no depth, no object, two objects) is a line with the reason.
    ``--draw`` writes each capture with its setting drawn, ``DIR/<capture file stem>.png`` (with its
    folders in front where two captures share a stem).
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

Exit statuses of every subcommand (:func:`main`): 0 done, 1 rejected frame or unreadable image,
2 bad input (a named error on one line), 3 internal error (a bug: a traceback), 141 broken pipe.
"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from handoverlib import __version__
from handoverlib.errors import HandoverError
from handoverlib.frames.geometry import CONVENTIONS
from handoverlib.workflow.workspace import Workspace


def _extract_frame(args: argparse.Namespace) -> int:
    from handoverlib.frames.extract import ExtractionConfig, Observation, extract_frame_file
    from handoverlib.frames.objects import load_objects
    from handoverlib.frames.tags import TagDetector

    objects = load_objects(args.objects)
    settings = ExtractionConfig(convention=args.convention)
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
        run_notebooks(args.profile, Workspace.find(), force=args.force, only=args.only)
    finally:
        progress.removeHandler(handler)
        progress.propagate = True
    return 0


def _results(args: argparse.Namespace) -> int:
    from handoverlib.workflow.profiles import load_profile
    from handoverlib.workflow.results import write_headline

    workspace = Workspace.find()
    profile = load_profile(args.profile, workspace)
    page = write_headline(profile.report_dir, profile.name, workspace.root / "docs", workspace.root / "README.md")
    print(f"{page}: the headline results of {profile.report_dir} (and the README's table)")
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


def _study_init(args: argparse.Namespace) -> int:
    from handoverlib.study.skeleton import init_study

    for path in init_study(args.folder, args.name):
        print(path)
    print(f"{args.folder}: a study skeleton; fill in study.yaml and session.yaml, add the objects, the frames "
          f"and the captures, then: handover study check {args.folder}")
    return 0


def _study_check(args: argparse.Namespace) -> int:
    from handoverlib.study.check import check_study

    problems = check_study(args.folder, sample_frames=args.frames)
    for problem in problems:
        print(problem)
    if problems:
        blocking = sum(p.blocking for p in problems)
        print(f"{args.folder}: {len(problems)} problem(s), {blocking} of which stop extraction", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{args.folder}: no problem found")
    return 0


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
                   real_objects=profile.workspace.thesis_data / "objects",
                   scheduler=args.scheduler or profile.settings.scheduler)
    print(f"synthetic study in {out}")
    return 0


def _extract(args: argparse.Namespace) -> int:
    from handoverlib.frames.extract import ExtractionConfig
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig

    settings = StudyExtractionConfig(frame=ExtractionConfig(convention=args.convention),
                                       filter=args.filter, calibration=args.calibration)
    out = args.out or args.study / "extracted"
    result = extract_study(args.study, out, settings, workers=args.workers, scheduler=args.scheduler)
    print(f"{len(result.samples)} samples, {len(result.rejections)} rejections -> {out}")
    print(result.rejections["reason"].value_counts().to_string())
    return 0


def _cluster(args: argparse.Namespace) -> int:
    from handoverlib.clustering import (ClusteringError, HandoverClustering, assign_objects, assignment_table,
                                        check_classes, check_output_folder, write_clustering_tables)
    from handoverlib.workflow.profiles import load_profile

    samples = _read_samples(args.samples)
    check_output_folder(args.out)
    profile = load_profile(args.profile, Workspace.find(), check=False)
    settings = _clustering_settings(profile.settings.clustering, args)
    convention = args.convention or profile.settings.convention
    classes = _truth_classes(args.truth) if args.truth else None
    if classes is not None:
        check_classes(classes, samples["object"], source=args.truth)
    try:
        model = HandoverClustering(**settings.estimator_params(), n_clusters=args.k).fit(samples)
    except ClusteringError as exc:
        raise ClusteringError(f"{args.samples}: {exc}") from exc
    heat = assignment_table(samples["object"], model.labels_, model.k_)
    assignment = assign_objects(heat, rule=settings.rule)
    tables = write_clustering_tables(model, samples, assignment, heat, args.out, convention, classes, settings.rule)
    print(json.dumps(model.choice()))
    print(tables.assignment[["cluster", "share", "by_plurality", "cluster_kind"]].to_string())
    print(tables.clusterers.round(3).to_string())
    return 0


def _read_samples(path: Path):
    """The samples table at ``path``, read and checked (:func:`handoverlib.clustering.read_samples`)."""
    from handoverlib.clustering import read_samples

    return read_samples(path)


def _clustering_settings(settings, args: argparse.Namespace):
    """The profile's clustering settings with the command line's --k-min, --k-max and --rule over them;
    a :class:`ClusteringError` naming the option for a k range (or --k) that cannot work."""
    from dataclasses import replace

    from handoverlib.clustering import ClusteringError

    lo, hi = settings.k_range
    low = f"the profile's smallest k {lo}" if args.k_min is None else f"--k-min {args.k_min}"
    high = f"the profile's largest k {hi}" if args.k_max is None else f"--k-max {args.k_max}"
    lo, hi = (lo if args.k_min is None else args.k_min), (hi if args.k_max is None else args.k_max)
    for text, k in ((low, lo), (high, hi)):
        if k < 2:
            raise ClusteringError(f"{text}: k must be at least 2 (a silhouette needs two clusters)")
    if lo > hi:
        raise ClusteringError(f"{low} is larger than {high}")
    if args.k is not None and args.k < 1:
        raise ClusteringError(f"--k {args.k}: the number of clusters must be at least 1")
    return replace(settings, k_range=(lo, hi), rule=args.rule or settings.rule)


def _truth_classes(path: Path) -> dict[str, str]:
    """Object -> class from the truth table at ``path`` (:func:`handoverlib.clustering.read_classes`)."""
    from handoverlib.clustering import read_classes

    return read_classes(path)


def _train(args: argparse.Namespace) -> int:
    from handoverlib.study import Study
    from handoverlib.workflow.pipeline import train_final_model
    from handoverlib.workflow.profiles import load_profile, prepare_study

    profile = load_profile(args.profile, Workspace.find())
    final = train_final_model(Study.open(prepare_study(profile)), profile, args.out)
    if final.settings is not None:
        print(f"{final.settings_path}: handover settings of {len(final.settings.classes)} classes")
    history, data = final.history, final.prepared.data
    accuracy = f", final training accuracy {history.train_acc[-1]:.3f}" if history.train_acc else ""
    print(f"{final.model_path}: classes {', '.join(f'{c} ({len(o)} objects)' for c, o in data.class_objects.items())}; "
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


#: The settings file `handover train` writes beside the model, and `handover settings` reads by default.


def _safe_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def drawing_names(captures: Sequence[str]) -> dict[str, str]:
    """A file name (no suffix) for each capture's drawing: the capture file's stem, with as many
    of its folders in front as it takes to tell it from the others' (``spoon_registered_0``);
    never a hidden file, whatever ``..`` the paths start with."""
    parts = {c: [p for p in Path(c).with_suffix("").parts if p not in ("/", ".", "..")] or ["capture"]
             for c in captures}
    names: dict[str, str] = {}
    for depth in range(1, max((len(p) for p in parts.values()), default=0) + 1):
        names = {c: _safe_name("_".join(p[-depth:])).lstrip(".") or "capture" for c, p in parts.items()}
        if len(set(names.values())) == len(names):
            return names
    # paths that differ but read the same (x/../0.jpg and x/0.jpg, "a b.jpg" and "a_b.jpg")
    return {c: f"{i:04d}_{name}" for i, (c, name) in enumerate(names.items())}


def _settings(args: argparse.Namespace) -> int:
    from handoverlib.classification import load_model
    from handoverlib.errors import HandoverError
    from handoverlib.rgbd.capture import read_capture
    from handoverlib.study.layout import depth_of
    from handoverlib.transfer import load_settings, predict_settings
    from handoverlib.transfer.learn import SETTINGS_FILE

    saved = load_model(args.model)
    settings = load_settings(args.settings or args.model.with_name(SETTINGS_FILE))
    captures, failed = [], 0
    for path in args.captures:
        try:
            captures.append(read_capture(path, depth_of(path), name=str(path)))
        except HandoverError as exc:
            failed += 1
            print(json.dumps({"capture": str(path), "rejected": type(exc).__name__, "reason": str(exc)}))
    predictions, rejections = predict_settings(saved, settings, captures, end_threshold=args.end_threshold)
    for r in rejections:
        print(json.dumps({"capture": r.capture, "rejected": r.error, "reason": r.reason}))
    by_name = {c.name: c for c in captures}
    file_names = drawing_names([p.capture for p in predictions])
    for prediction in predictions:
        print(json.dumps(prediction.to_dict()))
        if args.draw is not None:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            from handoverlib.plots import save_figure
            from handoverlib.transfer.figures import plot_setting

            args.draw.mkdir(parents=True, exist_ok=True)
            fig = plot_setting(by_name[prediction.capture], prediction)
            save_figure(fig, args.draw, file_names[prediction.capture], formats=("png",))
            plt.close(fig)
    return 1 if failed or rejections else 0


def _positive(text: str, least: int = 1) -> int:
    """An argparse type: a whole number of at least ``least`` (1)."""
    try:
        value = int(text)
    except ValueError:
        value = least - 1
    if not least <= value <= 10_000:
        raise argparse.ArgumentTypeError(f"must be a whole number from {least} to 10000, not {text[:20]!r}")
    return value


def _count(text: str) -> int:
    """An argparse type: a whole number of at least 0."""
    return _positive(text, 0)


SCHEDULER_HELP = ("run on the workers of the Dask cluster at tcp://HOST:PORT (they must see the study's folder), "
                  "or 'local' for a Dask LocalCluster of --workers processes (default: local processes; "
                  "the tables do not depend on it)")


def build_parser() -> argparse.ArgumentParser:
    """The command line; each stage's defaults are its settings dataclass's (one home per setting)."""
    from typing import get_args, get_type_hints

    from handoverlib.frames.extract import ExtractionConfig
    from handoverlib.study.settings import StudyExtractionConfig

    FRAME_DEFAULTS, STUDY_DEFAULTS = ExtractionConfig(), StudyExtractionConfig()   # noqa: N806
    study_hints = get_type_hints(StudyExtractionConfig)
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
    p.add_argument("--workers", type=_positive, help="processes (default: every core; the files do not depend on it)")
    p.add_argument("--scheduler", help=SCHEDULER_HELP)
    p.set_defaults(run=_synth)

    p = sub.add_parser("study", help="a study folder: init (a skeleton to fill in), check (every problem at once)")
    study = p.add_subparsers(dest="study_command", required=True)
    q = study.add_parser("init", help="write a study skeleton with commented study.yaml and session.yaml")
    q.add_argument("folder", type=Path, help="a new (or empty) folder")
    q.add_argument("--name", help="the study's name (default: the folder's)")
    q.set_defaults(run=_study_init)
    q = study.add_parser("check", help="read a study as extraction will and list every problem (exit 2 if any)")
    q.add_argument("folder", type=Path, help="the study folder")
    q.add_argument("--frames", type=_count, default=3, metavar="N",
                   help="frames of each session searched for tags no object carries (default 3; 0: none)")
    q.set_defaults(run=_study_check)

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
    p.add_argument("--workers", type=_positive, help="processes (default: every core)")
    p.add_argument("--scheduler", help=SCHEDULER_HELP)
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

    p = sub.add_parser("settings", help="the handover setting (rotation, grasp) of new objects from registered "
                                        "RGB-D captures, as JSON lines")
    p.add_argument("--model", type=Path, required=True, help="a model.pt written by `handover train`")
    from handoverlib.transfer.learn import SETTINGS_FILE, TransferConfig
    p.add_argument("--settings", type=Path, help=f"the learned settings (default: {SETTINGS_FILE} beside the model)")
    p.add_argument("--draw", type=Path, metavar="DIR", help="also write each capture with its setting drawn, DIR/<capture>.png")

    threshold = TransferConfig().end_threshold
    p.add_argument("--end-threshold", type=float, default=threshold, metavar="C",
                   help=f"an end choice less confident than C (0-1) is reported undecided (default {threshold})")
    p.add_argument("captures", nargs="+", type=Path, help="registered colour images with their depth in ../depth/<name>")
    p.set_defaults(run=_settings)

    p = sub.add_parser("figures", help="run every notebook headless for a profile -> reports/<profile>/")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--force", action="store_true", help="run every notebook, even those whose inputs are unchanged")
    p.add_argument("--only", action="append", metavar="NOTEBOOK",
                   help="run only this notebook (its file name, stem or section: classification); repeatable")
    p.set_defaults(run=_figures)

    p = sub.add_parser("results", help="write the headline results of a profile's report into docs/results.md "
                                       "and the README (make figures does, for the default profile)")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.set_defaults(run=_results)

    p = sub.add_parser("explore", help="serve the cluster explorer (notebook 05) for a profile as a web page (Voila)")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--port", type=int, default=8866, help="the page's port (default 8866; the next free one if taken)")
    p.add_argument("--ip", default="localhost", help="the address to listen on (default localhost)")
    p.add_argument("--prepare-only", action="store_true", help="write the page's notebook, print its path, serve nothing")
    p.set_defaults(run=_explore)
    return parser


#: Exit statuses: a script can tell a rejection from bad input from a crash.
EXIT_OK, EXIT_REJECTED, EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR, EXIT_BROKEN_PIPE = 0, 1, 2, 3, 141


def main(argv: list[str] | None = None) -> int:
    """Run a subcommand; the exit status is one of:

    0 done; 1 a rejected frame (``extract-frame``) or an unreadable image (``predict``); 2 bad input
    or arguments (a named error, one line on stderr); 3 an internal error (a bug: the traceback
    is printed, please report it); 141 the reader of stdout went away (``| head``), quietly.
    """
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        status = args.run(args)
        sys.stdout.flush()              # inside the try: a reader gone away is seen here, not at exit
        return status
    except HandoverError as exc:
        print(f"handover {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        print(f"handover {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception:                  # a bug, not bad input: say so, with the traceback to report
        import traceback

        traceback.print_exc()
        print(f"handover {args.command}: internal error (a bug in handoverlib {__version__}; "
              "please report it with the traceback above)", file=sys.stderr)
        return EXIT_INTERNAL_ERROR


def _silence_stdout() -> None:
    """After a broken pipe, point stdout at /dev/null so the interpreter's final flush is quiet."""
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):
        pass


if __name__ == "__main__":
    sys.exit(main())
