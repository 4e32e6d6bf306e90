"""The ``handover`` command line: one subcommand per stage.

``handover synth --profile NAME [--out DIR]``
    Writes the synthetic twin of the study (files and truth) for a profile.
``handover study init DIR`` / ``handover study check DIR``
    A study skeleton with commented ``study.yaml`` and ``session.yaml``; every problem of a study
    at once, each with its file and a fix (exit status 2 while there is one).
``handover objects add STUDY SHOT --name NAME [--tag ID] [--replace] [--draw FILE] [--mask FILE]``
    A reference object (``<tag>.jpg``, ``<tag>_mask.jpg``, its ``objects.db`` line, its name in
    ``study.yaml``) made from a photograph of the object with its tag (or, with ``--mask``, from a
    reference made by hand); a shot it cannot use is a named rejection, exit status 1.
``handover extract STUDY [--out DIR] [--decode {full,partial}] [--tag-search {roi,tracked,coarse}] [--observation {tag,tagless}]``
    Every frame of every session -> ``samples.parquet`` and ``rejections.parquet`` (and
    ``frames.parquet`` with every frame's cues, ``skin.csv`` with each giver's skin range).
    ``--decode partial`` and ``--tag-search tracked`` are the faster ways on JPEG folders
    (defaults: :class:`~handoverlib.study.settings.StudyExtractionConfig`'s).
``handover cluster SAMPLES --out DIR [--profile NAME] [--k K]``
    The k-means sweep, the chosen k, the object -> cluster assignment and the class settings as CSV,
    with the profile's clustering settings (``--k-min``, ``--k-max``, ``--rule`` and
    ``--convention`` over them), under the file names the clustering notebook writes.
``handover train --profile NAME [--out FILE]``
    Trains the profile's classifier on every training image and writes the model, its classes and
    its preprocessing (default ``reports/<profile>/classification/model.pt``).
``handover predict --model FILE IMAGE...``
    One line per image: path, predicted class, the training objects of that class, probability.
``handover settings --model FILE [--settings FILE] [--objects DIR] [--draw DIR] CAPTURE...``
    One JSON line per registered RGB-D capture: the object's class, the rotation to present it in,
    the grasp rectangle and the receiver's part (capture px and object frame), ``frame``: "tag"
    (a tag of ``--objects`` seen: the frame is its reference's, the end known) or "shape" (from
    the silhouette: the end said only when its calibrated probability is high enough; else
    ``end.said`` is false, ``confirm`` says why and ``candidates`` holds both ends' settings);
    a rejected capture (no depth, no object, two objects) is a line with the reason.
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
2 bad input (a named error on one line; an output that cannot be written or a full disk too),
3 internal error (a bug: a traceback), 130 interrupted (Ctrl-C, quietly), 141 broken pipe.
"""
from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from handoverlib import __version__
from handoverlib.errors import HandoverError
from handoverlib.frames.geometry import CONVENTIONS
from handoverlib.workflow import options
from handoverlib.workflow.commands import (EXIT_BAD_INPUT, EXIT_BROKEN_PIPE, EXIT_INTERNAL_ERROR, assets_command,
                                           cluster_command, explore_command, extract_command, extract_frame_command,
                                           figures_command, objects_add_command, predict_command, results_command, settings_command,
                                           study_check_command, study_init_command, synth_command, train_command)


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
    p.set_defaults(run=extract_frame_command)

    p = sub.add_parser("assets", help="download the thesis's published assets (checksums verified)")
    p.add_argument("--out", type=Path, help="destination (default: data/thesis-assets)")
    p.add_argument("--url", type=options.url,
                   help="base URL of the repository's files (default: raw GitHub at the pinned commit)")
    p.set_defaults(run=assets_command)

    p = sub.add_parser("synth", help="generate the synthetic twin of the study for a profile")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file (its study: block)")
    p.add_argument("--out", type=Path, help="study folder (default: the profile's study_dir)")
    p.add_argument("--workers", type=options.workers, help="processes (default: every core; the files do not depend on it)")
    p.add_argument("--scheduler", type=options.scheduler, help=SCHEDULER_HELP)
    p.set_defaults(run=synth_command)

    p = sub.add_parser("study", help="a study folder: init (a skeleton to fill in), check (every problem at once)")
    study = p.add_subparsers(dest="study_command", required=True)
    q = study.add_parser("init", help="write a study skeleton with commented study.yaml and session.yaml")
    q.add_argument("folder", type=Path, help="a new (or empty) folder")
    q.add_argument("--name", help="the study's name (default: the folder's)")
    q.set_defaults(run=study_init_command)
    q = study.add_parser("check", help="read a study as extraction will and list every problem (exit 2 if any)")
    q.add_argument("folder", type=Path, help="the study folder")
    q.add_argument("--frames", type=_count, default=3, metavar="N",
                   help="frames of each session searched for tags no object carries (default 3; 0: none)")
    q.set_defaults(run=study_check_command)

    p = sub.add_parser("objects", help="a study's reference objects: add one made from a photograph of it")
    objects = p.add_subparsers(dest="objects_command", required=True)
    q = objects.add_parser("add", help="make an object's reference image, mask and objects.db line from a shot of it")
    q.add_argument("study", type=Path, help="the study folder (its objects/ and study.yaml are written)")
    q.add_argument("shot", type=Path, help="FOLDER/N, or FOLDER/rgb/N.jpg: the colour rgb/N.jpg, and registered/N.jpg "
                                           "+ depth/N when there are (laid out as the thesis's captures/); with "
                                           "--mask, a reference image made by hand")
    q.add_argument("--mask", type=Path, help="SHOT is then a reference image made by hand and this its mask (both "
                                             "mirrored, as the thesis's; the tag inside the mask): written with the "
                                             "background blacked out, the objects.db line made by detecting the tag")
    q.add_argument("--name", required=True, type=options.object_name, help="the object's name (in study.yaml)")
    q.add_argument("--tag", type=_count, help="the object's tag id, when the shot shows several tags")
    q.add_argument("--replace", action="store_true", help="make it again when the tag is there already")
    q.add_argument("--draw", type=options.image_file, metavar="FILE",
                   help="also write what was found, drawn over the shot (.jpg or .png)")
    q.set_defaults(run=objects_add_command)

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
    p.add_argument("--decode", choices=get_args(study_hints["decode"]), default=STUDY_DEFAULTS.decode,
                   help=f"full: decode every frame whole; partial: only the rows and columns the extraction reads, "
                        f"the same pixels (JPEG folders; default {STUDY_DEFAULTS.decode})")
    p.add_argument("--tag-search", choices=get_args(study_hints["tag_search"]), default=STUDY_DEFAULTS.tag_search,
                   help=f"roi: search every frame's whole ROI; tracked: a window around the last frame's tag first, "
                        f"the ROI when that finds nothing and every few frames; coarse: tracked, the ROI searched at half "
                        f"resolution first (default {STUDY_DEFAULTS.tag_search})")
    p.add_argument("--observation", choices=get_args(study_hints["observation"]), default=STUDY_DEFAULTS.observation,
                   help=f"tag: find each frame's object by its AprilTag; tagless: from the reference objects' "
                        f"photographs, no tag needed (default {STUDY_DEFAULTS.observation})")
    p.add_argument("--workers", type=options.workers, help="processes (default: every core)")
    p.add_argument("--scheduler", type=options.scheduler, help=SCHEDULER_HELP)
    p.set_defaults(run=extract_command)

    p = sub.add_parser("cluster", help="samples table -> k sweep, chosen k, object classes, class settings (CSV)")
    p.add_argument("samples", type=Path, help="samples.parquet or .csv from `handover extract`")
    p.add_argument("--out", type=Path, required=True, help="output folder (the clustering notebook's file names)")
    p.add_argument("--profile", default="default",
                   help="a name in params/ or a YAML file: its clustering: section and convention (default: default)")
    p.add_argument("--k", type=options.whole_number, help="use this number of clusters instead of choosing one")
    p.add_argument("--k-min", type=options.whole_number, help="smallest k of the sweep (default: the profile's k_range)")
    p.add_argument("--k-max", type=options.whole_number, help="largest k of the sweep (default: the profile's k_range)")
    p.add_argument("--rule", choices=("plurality", "majority"),
                   help="objects without a majority: their largest cluster, flagged (thesis), or none "
                        "(default: the profile's)")
    p.add_argument("--convention", choices=CONVENTIONS,
                   help="the convention the samples were extracted with (rotation units; default: the profile's)")
    p.add_argument("--truth", type=Path, help="object -> class CSV (a twin's truth/objects.csv): report the "
                                              "adjusted Rand index of every clusterer against it")
    p.set_defaults(run=cluster_command)

    p = sub.add_parser("train", help="train the profile's classifier on every training image -> model.pt")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--out", type=Path, help="model file (default reports/<profile>/classification/model.pt)")
    p.set_defaults(run=train_command)

    p = sub.add_parser("predict", help="predict the handover class of RG-D images or raw captures")
    p.add_argument("--model", type=Path, required=True, help="a model.pt written by `handover train`")
    p.add_argument("images", nargs="+", type=Path,
                   help="prepared 227x227 RG-D images, or registered captures with their depth in ../depth/")
    p.set_defaults(run=predict_command)

    p = sub.add_parser("settings", help="the handover setting (rotation, grasp) of new objects from registered "
                                        "RGB-D captures, as JSON lines")
    p.add_argument("--model", type=Path, required=True, help="a model.pt written by `handover train`")
    from handoverlib.transfer.learn import SETTINGS_FILE, TransferConfig
    p.add_argument("--settings", type=Path, help=f"the learned settings (default: {SETTINGS_FILE} beside the model)")
    p.add_argument("--draw", type=Path, metavar="DIR", help="also write each capture with its setting drawn, DIR/<capture>.png")

    p.add_argument("--objects", type=Path, metavar="DIR",
                   help="the new objects' references (an objects folder with objects.db, made with `handover objects "
                        "add`): a capture showing one of their tags gets its frame from the tag")
    p.add_argument("--end-threshold", type=options.share, default=TransferConfig().end_threshold, metavar="C",
                   help="an untagged object's end is said from raw confidence C (0-1) up (default: the threshold "
                        "calibrated on the training objects, in the settings file); below it both ends are given")
    p.add_argument("captures", nargs="+", type=Path, help="registered colour images with their depth in ../depth/<name>")
    p.set_defaults(run=settings_command)

    p = sub.add_parser("figures", help="run every notebook headless for a profile -> reports/<profile>/")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--force", action="store_true", help="run every notebook, even those whose inputs are unchanged")
    p.add_argument("--only", action="append", metavar="NOTEBOOK",
                   help="run only this notebook (its file name, stem or section: classification); repeatable")
    p.set_defaults(run=figures_command)

    p = sub.add_parser("results", help="write the headline results of a profile's report into docs/results.md "
                                       "and the README (make figures does, for the default profile)")
    p.add_argument("--profile", default="default", help="default (the only profile the README shows)")
    p.set_defaults(run=results_command)

    p = sub.add_parser("explore", help="serve the cluster explorer (notebook 05) for a profile as a web page (Voila)")
    p.add_argument("--profile", default="default", help="a name in params/ or a YAML file")
    p.add_argument("--port", type=options.port, default=8866,
                   help="the page's port, 1-65535 (default 8866; the next free one if taken)")
    p.add_argument("--ip", type=options.listen_address, default="localhost",
                   help="the address to listen on: an IP address or a host name (default localhost)")
    p.add_argument("--prepare-only", action="store_true", help="write the page's notebook, print its path, serve nothing")
    p.set_defaults(run=explore_command)
    return parser




def main(argv: list[str] | None = None) -> int:
    """Run a subcommand; the exit status is one of:

    0 done; 1 a rejected frame (``extract-frame``) or an unreadable image (``predict``); 2 bad input
    or arguments (a named error, one line on stderr), an output that cannot be written or a full
    disk; 3 an internal error (a bug: the traceback is printed, please report it); 130 interrupted
    (Ctrl-C), quietly; 141 the reader of stdout went away (``| head``), quietly.
    """
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        status = args.run(args)
        sys.stdout.flush()              # inside the try: a reader gone away is seen here, not at exit
        return status
    except HandoverError as exc:
        _close_progress_bars()
        print(f"handover {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        _silence_stdout()
        return EXIT_BROKEN_PIPE
    except KeyboardInterrupt:
        _close_progress_bars()
        print(f"handover {args.command}: interrupted", file=sys.stderr)
        if argv is None:                # the console script: what is torn down after this stays quiet
            _quiet_teardown()
        return 130
    except OSError as exc:             # a full disk or a read-only output: the storage's fault, named
        from handoverlib.files import storage_error

        if storage_error(exc) is None:
            return _internal_error(args.command)
        _close_progress_bars()
        print(f"handover {args.command}: {storage_error(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception:                  # noqa: BLE001 - a bug, not bad input
        return _internal_error(args.command)


def _internal_error(command: str) -> int:
    """A bug, not bad input: say so, with the traceback to report."""
    import traceback

    traceback.print_exc()
    print(f"handover {command}: internal error (a bug in handoverlib {__version__}; "
          "please report it with the traceback above)", file=sys.stderr)
    return EXIT_INTERNAL_ERROR


def _close_progress_bars() -> None:
    """Close the progress bars a stopped run left open, so that none is drawn again after its message."""
    tqdm = sys.modules.get("tqdm")
    for bar in list(getattr(getattr(tqdm, "tqdm", None), "_instances", ())):
        bar.close()


def _quiet_teardown() -> None:
    """After Ctrl-C, nothing but the one line: a notebook kernel's sockets closed under its
    event loop (a ``ZMQError`` in a task or thread collected at exit) are not reported."""
    import threading

    logging.getLogger("asyncio").disabled = True
    logging.getLogger("traitlets").disabled = True
    sys.unraisablehook = lambda unraisable: None
    threading.excepthook = lambda hook_args: None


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
