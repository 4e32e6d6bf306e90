"""What each ``handover`` subcommand does (:mod:`handoverlib.workflow.cli` parses the arguments and
calls one of these with them): every handler takes the parsed arguments and returns the exit status.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from handoverlib.errors import HandoverError
from handoverlib.workflow.workspace import Workspace

#: Exit statuses: a script can tell a rejection from bad input from a crash.
EXIT_OK, EXIT_REJECTED, EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR, EXIT_BROKEN_PIPE = 0, 1, 2, 3, 141


def extract_frame_command(args: argparse.Namespace) -> int:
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


def figures_command(args: argparse.Namespace) -> int:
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


def results_command(args: argparse.Namespace) -> int:
    from handoverlib.workflow.profiles import load_profile
    from handoverlib.workflow.results import write_headline

    workspace = Workspace.find()
    profile = load_profile(args.profile, workspace)
    if profile.name != "default":
        raise HandoverError(f"the headline results are the default profile's (the README's table and docs/results.md), "
                            f"not {profile.name!r}'s: its numbers are in {profile.report_dir}/comparison.csv")
    page = write_headline(profile.report_dir, profile.name, workspace.root / "docs", workspace.root / "README.md")
    print(f"{page}: the headline results of {profile.report_dir} (and the README's table)")
    return 0


def explore_command(args: argparse.Namespace) -> int:
    from handoverlib.workflow.explore_page import serve, voila_command, write_page

    workspace = Workspace.find()
    page = write_page(args.profile, workspace)
    if args.prepare_only:
        print(page)
        return 0
    print(" ".join(voila_command(page, args.port, args.ip)), flush=True)
    return serve(page, workspace, args.port, args.ip)


def study_init_command(args: argparse.Namespace) -> int:
    from handoverlib.study.skeleton import init_study

    for path in init_study(args.folder, args.name):
        print(path)
    print(f"{args.folder}: a study skeleton; fill in study.yaml and session.yaml, add the objects, the frames "
          f"and the captures, then: handover study check {args.folder}")
    return 0


def study_check_command(args: argparse.Namespace) -> int:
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


def objects_add_command(args: argparse.Namespace) -> int:
    from handoverlib.files import write_text_atomically
    from handoverlib.frames.tags import TagDetector
    from handoverlib.imageio import write_image
    from handoverlib.rgbd.reference import (ReferenceRejected, add_to_objects, check_can_add, draw_reference,
                                            make_reference, read_shot, reference_from_files)
    from handoverlib.study.layout import Study
    from handoverlib.study.skeleton import named_object_text

    study = Study.open(args.study)
    objects, study_yaml = study.root / "objects", study.root / "study.yaml"
    with TagDetector() as detector:
        try:
            if args.mask:
                made = reference_from_files(args.shot, args.mask, detector, tag_id=args.tag)
            else:
                made = make_reference(read_shot(args.shot), detector, tag_id=args.tag)
        except ReferenceRejected as exc:
            print(f"rejected ({exc.reason}): {exc}", file=sys.stderr)
            return EXIT_REJECTED
        check_can_add(objects, made.tag_id, replace=args.replace)     # every refusal before anything is written
        named = named_object_text(study_yaml, made.tag_id, args.name, replace=args.replace)
        record = add_to_objects(objects, made, detector, replace=args.replace)
    write_text_atomically(study_yaml, named)
    if args.draw:
        write_image(args.draw, draw_reference(made))
    guide = {"top-down": "depth and colour, top-down", "side": "depth and colour, side view",
             "colour only": "colour only: no registered image and depth, they did not match the colour image, "
                            "or the depth had no reading at the tag",
             "by hand": "made by hand"}
    print(f"{objects}: tag {made.tag_id} {args.name!r} from {args.shot} ({guide[made.view]}); "
          f"object {int((made.mask > 0).sum())} px, centre ({record.centre[0]:.1f}, {record.centre[1]:.1f})"
          + (f"; drawn in {args.draw} (unmirrored)" if args.draw else ""))
    return 0


def assets_command(args: argparse.Namespace) -> int:
    from handoverlib.study.assets import download_thesis_assets

    out = download_thesis_assets(args.out or Workspace.find().data / "thesis-assets", url=args.url)
    print(f"thesis assets in {out}")
    return 0


def synth_command(args: argparse.Namespace) -> int:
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


def extract_command(args: argparse.Namespace) -> int:
    from handoverlib.frames.extract import ExtractionConfig
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig

    settings = StudyExtractionConfig(frame=ExtractionConfig(convention=args.convention),
                                       filter=args.filter, calibration=args.calibration,
                                       decode=args.decode, tag_search=args.tag_search, observation=args.observation)
    out = args.out or args.study / "extracted"
    result = extract_study(args.study, out, settings, workers=args.workers, scheduler=args.scheduler)
    print(f"{len(result.samples)} samples, {len(result.rejections)} rejections -> {out}")
    print(result.rejections["reason"].value_counts().to_string())
    return 0


def cluster_command(args: argparse.Namespace) -> int:
    from handoverlib.clustering import (ClusteringError, HandoverClustering, assign_objects, assignment_table,
                                        check_classes, check_output_folder, write_clustering_tables)
    from handoverlib.files import LOCK_NAME, check_writable, output_lock
    from handoverlib.workflow.profiles import load_profile

    samples = _read_samples(args.samples)
    check_output_folder(args.out)
    profile = load_profile(args.profile, Workspace.find(), check=False)
    settings = _clustering_settings(profile.settings.clustering, args)
    convention = args.convention or profile.settings.convention
    classes = _truth_classes(args.truth) if args.truth else None
    if classes is not None:
        check_classes(classes, samples["object"], source=args.truth)
    existed = args.out.exists()
    check_writable(args.out)
    try:
        with output_lock(args.out / LOCK_NAME, f"the clustering tables {args.out}"):    # one run at a time
            try:
                model = HandoverClustering(**settings.estimator_params(), n_clusters=args.k).fit(samples)
            except ClusteringError as exc:
                raise ClusteringError(f"{args.samples}: {exc}") from exc
            heat = assignment_table(samples["object"], model.labels_, model.k_)
            assignment = assign_objects(heat, rule=settings.rule)
            tables = write_clustering_tables(model, samples, assignment, heat, args.out, convention, classes,
                                             settings.rule)
    except ClusteringError:
        if not existed:                     # refused: nothing left behind, not even the folder
            with contextlib.suppress(OSError):
                args.out.rmdir()
        raise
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
    from handoverlib.clustering.settings import MAX_K

    lo, hi = settings.k_range
    low = f"the profile's smallest k {lo}" if args.k_min is None else f"--k-min {args.k_min}"
    high = f"the profile's largest k {hi}" if args.k_max is None else f"--k-max {args.k_max}"
    lo, hi = (lo if args.k_min is None else args.k_min), (hi if args.k_max is None else args.k_max)
    for text, k in ((low, lo), (high, hi)):
        if k < 2:
            raise ClusteringError(f"{text}: k must be at least 2 (a silhouette needs two clusters)")
        if k > MAX_K:
            raise ClusteringError(f"{text}: a sweep tries at most {MAX_K} clusters")
    if lo > hi:
        raise ClusteringError(f"{low} is larger than {high}")
    if args.k is not None and args.k < 1:
        raise ClusteringError(f"--k {args.k}: the number of clusters must be at least 1")
    return replace(settings, k_range=(lo, hi), rule=args.rule or settings.rule)


def _truth_classes(path: Path) -> dict[str, str]:
    """Object -> class from the truth table at ``path`` (:func:`handoverlib.clustering.read_classes`)."""
    from handoverlib.clustering import read_classes

    return read_classes(path)


def _model_file(out: Path | None, profile) -> Path:
    """``train``'s model file (default: the profile's final model), its folder checked writable before the training."""
    from handoverlib.files import check_writable
    from handoverlib.workflow.pipeline import MODEL_FILE, final_model_dir

    out = out if out is not None else final_model_dir(profile) / MODEL_FILE
    if out.is_dir():
        raise HandoverError(f"{out}: --out is the model file to write (e.g. {out / MODEL_FILE}), not a folder")
    check_writable(out.parent)
    return out


def train_command(args: argparse.Namespace) -> int:
    from handoverlib.study import Study
    from handoverlib.workflow.pipeline import train_final_model
    from handoverlib.workflow.profiles import load_profile, prepare_study, report_lock

    profile = load_profile(args.profile, Workspace.find())
    out = _model_file(args.out, profile)
    with report_lock(profile, out):             # one run at a time writes the profile's report (figures too)
        final = train_final_model(Study.open(prepare_study(profile)), profile, out)
    if final.settings is not None:
        print(f"{final.settings_path}: handover settings of {len(final.settings.classes)} classes")
    history, data = final.history, final.prepared.data
    accuracy = f", final training accuracy {history.train_acc[-1]:.3f}" if history.train_acc else ""
    print(f"{final.model_path}: classes {', '.join(f'{c} ({len(o)} objects)' for c, o in data.class_objects.items())}; "
          f"{len(data.train.table)} training images{accuracy}")
    return 0


def predict_command(args: argparse.Namespace) -> int:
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


def settings_command(args: argparse.Namespace) -> int:
    from handoverlib.classification import load_model
    from handoverlib.files import LOCK_NAME, check_writable, output_lock
    from handoverlib.transfer import load_settings
    from handoverlib.transfer.learn import SETTINGS_FILE

    saved = load_model(args.model)
    settings_path = args.settings or args.model.with_name(SETTINGS_FILE)
    settings = load_settings(settings_path)
    settings.check_model(args.model, settings_path)       # a pair from two trainings is refused, named
    objects = None
    if args.objects is not None:
        from handoverlib.frames.objects import load_objects

        objects = load_objects(args.objects)
    if args.draw is None:
        return _settings_lines(args, saved, settings, objects)
    check_writable(args.draw)                             # before any line is printed
    with output_lock(args.draw / LOCK_NAME, f"the drawings {args.draw}"):     # one run at a time draws there
        return _settings_lines(args, saved, settings, objects)


def _settings_lines(args: argparse.Namespace, saved, settings, objects=None) -> int:
    """``handover settings``'s lines (and drawings) for the captures of ``args``, once the model and
    its settings are read and checked; the exit status."""
    from handoverlib.errors import HandoverError
    from handoverlib.rgbd.capture import read_capture
    from handoverlib.study.layout import depth_of
    from handoverlib.transfer import predict_settings

    captures, failed = [], 0
    for path in args.captures:
        try:
            captures.append(read_capture(path, depth_of(path), name=str(path)))
        except HandoverError as exc:
            failed += 1
            print(json.dumps({"capture": str(path), "rejected": type(exc).__name__, "reason": str(exc)}))
    predictions, rejections = predict_settings(saved, settings, captures, end_threshold=args.end_threshold,
                                               objects=objects)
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
