"""Tag-free observation (issue 41) against the tag path, on the ci twins.

Runs :class:`handoverlib.frames.tagless.TaglessLocator` over a tag-free twin's frames (session
order, tracking from the previous frame's pose) and the tag path
(:func:`handoverlib.synth.evaluate.evaluate_frames`) over the tagged twin of the same scenes, and
prints both side by side: rotation error against the truth (median, p90, max, degrees, over the
located frames whose object is right), object identity accuracy (located frames), recall (share
of ``tag_in_roi`` frames located), precision (share of located frames with the right object and
a rotation within 10 degrees), per object, and frames/s (one process).

Usage::

    .venv/bin/python tools/tagless_eval.py [--tagfree /tmp/tagless/ci-tagfree] [--tagged data/synthetic/ci]
        [--method segment|colour|template|both] [--no-tracking] [--single-shot] [--min-score S]
        [--label dont-care|untagged] [--limit N] [--no-tag-path] [--csv out.csv]

``--single-shot`` searches each frame as the real shots are searched: no session background
(the room estimated from the frame itself) and no tracking.

The tag-free twin is generated when its folder does not exist (``tagged_objects=False`` of the
ci profile's study settings).
"""
from __future__ import annotations

import argparse
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from handoverlib.frames.tagless import TaglessConfig, TaglessLocator, TaglessPose  # noqa: E402
from handoverlib.study import Study  # noqa: E402
from handoverlib.study.observation import read_study_frame  # noqa: E402
from handoverlib.synth.evaluate import angle_difference, evaluate_frames  # noqa: E402

RIGHT_DEG = 10.0


def ensure_tagfree(path: Path) -> Study:
    if not (path / "truth").is_dir():
        from handoverlib.synth import generate_study
        from handoverlib.workflow.profiles import load_profile
        cfg = load_profile("ci").settings.study
        generate_study(replace(cfg, tagged_objects=False), path, progress=False)
    return Study.open(path)


def untagged_silhouettes(objects) -> dict[int, np.ndarray]:
    from handoverlib.transfer.frame import untagged_silhouette
    return {k: untagged_silhouette(np.where(o.mask > 127, 255, 0).astype(np.uint8), o.tag_corners)
            for k, o in objects.items()}


def session_background(study: Study, locator: TaglessLocator, session: str) -> np.ndarray:
    """The session's background over the search window, as the study extraction makes it."""
    from handoverlib.frames.background import median_background
    from handoverlib.study.extraction import _background_names
    from handoverlib.study.settings import StudyExtractionConfig
    names = list(study.truth("frames").query("session == @session")["frame"])
    settings = StudyExtractionConfig(observation="tagless", tagless=locator.config)
    return median_background([np.array(locator.search_window(read_study_frame(study, session, name)))
                              for name in _background_names(names, settings)])


def run_tagless(study: Study, config: TaglessConfig = TaglessConfig(), tracking: bool = True,
                label: str = "dont-care", limit: int | None = None, single_shot: bool = False
                ) -> tuple[pd.DataFrame, float]:
    """One row per frame, and the frames per second of the locator (decoding excluded)."""
    truth = study.truth("frames")
    if limit:
        truth = truth.groupby("session", sort=False).head(limit)
    silhouettes = untagged_silhouettes(study.objects) if label == "untagged" else None
    locator = TaglessLocator(study.objects, config, silhouettes=silhouettes)
    rows, spent = [], 0.0
    previous, session, background = None, None, None
    for _, t in truth.iterrows():
        if t["session"] != session:
            previous, session = None, t["session"]
            background = (session_background(study, locator, session)
                          if config.method == "segment" and not single_shot else None)
        frame = read_study_frame(study, t["session"], t["frame"])
        start = time.perf_counter()
        result = locator.locate(frame, previous if tracking and not single_shot else None, background)
        spent += time.perf_counter() - start
        located = isinstance(result, TaglessPose)
        previous = result if located else None
        row = {"session": t["session"], "frame": t["frame"], "object": t["object"], "tag_id": int(t["tag_id"]),
               "phase": t["phase"], "hands": t["hands"], "tag_in_roi": bool(t["tag_in_roi"]), "located": located,
               "found_id": result.tag_id if located else -1, "score": result.score if located else np.nan,
               "reason": "" if located else result.reason, "detail": "" if located else result.detail,
               "rotation_error_deg": float(angle_difference(np.degrees(result.rotation), t["rotation_deg"]))
               if located else np.nan}
        rows.append(row)
    return pd.DataFrame(rows), len(rows) / max(spent, 1e-9)


def summary(table: pd.DataFrame, object_right: pd.Series) -> dict[str, float]:
    located = table["located"].astype(bool)
    right_obj = located & object_right
    err = table.loc[right_obj, "rotation_error_deg"]
    right = right_obj & (table["rotation_error_deg"] <= RIGHT_DEG)
    in_roi = table["tag_in_roi"].astype(bool)
    return {"frames": len(table), "located": int(located.sum()),
            "rot_median": float(err.median()) if len(err) else np.nan,
            "rot_p90": float(err.quantile(0.9)) if len(err) else np.nan,
            "rot_max": float(err.max()) if len(err) else np.nan,
            "identity": float(right_obj.sum() / max(located.sum(), 1)),
            "recall": float((located & in_roi).sum() / max(in_roi.sum(), 1)),
            "recall_right": float((right & in_roi).sum() / max(in_roi.sum(), 1)),
            "precision": float(right.sum() / max(located.sum(), 1))}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tagfree", type=Path, default=Path("/tmp/tagless/ci-tagfree"))
    parser.add_argument("--tagged", type=Path, default=REPO / "data" / "synthetic" / "ci")
    parser.add_argument("--method", choices=("segment", "colour", "template", "both"), default="segment",
                        help="TaglessConfig.method; both: colour and template side by side")
    parser.add_argument("--no-tracking", action="store_true")
    parser.add_argument("--single-shot", action="store_true", help="no background, no tracking")
    parser.add_argument("--min-score", type=float, default=None, help="TaglessConfig.segment_min_score")
    parser.add_argument("--shadow-chroma", type=float, default=None, help="TaglessConfig.segment_shadow_chroma")
    parser.add_argument("--label", choices=("dont-care", "untagged"), default="dont-care")
    parser.add_argument("--limit", type=int, default=None, help="first N frames of each session")
    parser.add_argument("--no-tag-path", action="store_true")
    parser.add_argument("--csv", type=Path, default=None)
    args = parser.parse_args(argv)

    study = ensure_tagfree(args.tagfree)
    columns, per_object, tables = {}, {}, {}
    for method in (("colour", "template") if args.method == "both" else (args.method,)):
        config = TaglessConfig(method=method)
        if args.min_score is not None:
            config = replace(config, segment_min_score=args.min_score)
        if args.shadow_chroma is not None:
            config = replace(config, segment_shadow_chroma=args.shadow_chroma)
        tagless, fps = run_tagless(study, config, tracking=not args.no_tracking, label=args.label, limit=args.limit,
                                   single_shot=args.single_shot)
        name = f"tag-free {method}"
        columns[name] = summary(tagless, tagless["found_id"] == tagless["tag_id"])
        columns[name]["fps"] = fps
        per_object[name] = tagless.groupby("object").apply(
            lambda g: pd.Series(summary(g, g["found_id"] == g["tag_id"])), include_groups=False)
        tables[method] = tagless
    if not args.no_tag_path:
        tagged = Study.open(args.tagged)
        truth = tagged.truth("frames")
        if args.limit:
            truth = truth.groupby("session", sort=False).head(args.limit)
        start = time.perf_counter()
        ev = evaluate_frames(tagged, truth)
        tag_fps = len(truth) / (time.perf_counter() - start)
        ev["tag_in_roi"] = truth["tag_in_roi"].to_numpy()
        ev["tag_id"] = truth["tag_id"].to_numpy()
        columns["tag path"] = summary(ev, pd.Series(True, index=ev.index))
        columns["tag path"]["fps_incl_decode"] = tag_fps
        per_object["tag path"] = ev.groupby("object").apply(
            lambda g: pd.Series(summary(g, pd.Series(True, index=g.index))), include_groups=False)
    pd.set_option("display.width", 200)
    print(f"tag-free: label {args.label}, tracking {not args.no_tracking}")
    print(pd.DataFrame(columns).round(3).to_string())
    for name, table in per_object.items():
        print(f"\nper object, {name}:")
        print(table[["located", "identity", "recall", "precision", "rot_median", "rot_p90"]].round(3).to_string())
    for method, tagless in tables.items():
        print(f"\nmiss reasons (tag-free {method}):",
              tagless.loc[~tagless["located"], "reason"].value_counts().to_dict())
    if args.csv:
        pd.concat([t.assign(method=m) for m, t in tables.items()]).to_csv(args.csv, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
