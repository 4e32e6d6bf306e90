"""The tracked tag search and the partial decode in the extraction: the window is on the ROI's
tile grid, a tag in it is found as the ROI search finds it, the whole ROI is searched when the
window fails and every reanchor_every frames, the partial decode changes nothing, and the
thesis-code convention refuses both."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from handoverlib.errors import SettingsError
from handoverlib.frames.extract import ExtractionConfig, Observation, analyse_frame, locate_object
from handoverlib.frames.tags import (COARSE_DECIMATE, THRESHOLD_TILE, Roi, TagDetector, detect_coarse_then_fine,
                                      detect_in_roi, detect_in_window, search_window)
from handoverlib.frames.tracking import analyse_frame_files
from handoverlib.imageio import read_image
from handoverlib.study.settings import StudyExtractionConfig

ROI_BOX = (785, 440, 1135, 840)          # Roi() in a 1920x1080 frame


@pytest.mark.parametrize("corners", [[[900.3, 600.2], [940.9, 601.0], [941.2, 640.7], [899.8, 639.9]],
                                     [[790.0, 445.0], [800.0, 445.0], [800.0, 455.0], [790.0, 455.0]],
                                     [[1120.5, 820.5], [1134.0, 820.5], [1134.0, 839.0], [1120.5, 839.0]]])
@pytest.mark.parametrize("margin", [8, 48, 101])
def test_the_window_is_on_the_rois_tile_grid_and_holds_the_grown_corners(corners, margin):
    corners = np.array(corners)
    x0, y0, x1, y1 = search_window(corners, ROI_BOX, margin)
    rx0, ry0, rx1, ry1 = ROI_BOX
    assert rx0 <= x0 < x1 <= rx1 and ry0 <= y0 < y1 <= ry1
    for edge, origin, limit in ((x0, rx0, None), (y0, ry0, None), (x1, rx0, rx1), (y1, ry0, ry1)):
        assert edge == limit or (edge - origin) % THRESHOLD_TILE == 0, (edge, origin)
    lo, hi = corners.min(axis=0) - margin, corners.max(axis=0) + margin
    assert x0 <= max(lo[0], rx0) and y0 <= max(lo[1], ry0)
    assert x1 >= min(hi[0], rx1) and y1 >= min(hi[1], ry1)


def test_a_window_missing_the_roi_is_empty():
    x0, y0, x1, y1 = search_window(np.array([[100.0, 100.0], [120, 100], [120, 120], [100, 120]]), ROI_BOX, 10)
    assert x0 >= x1 or y0 >= y1


def _ci_frames(ci_study, session: int = 0):
    folder = ci_study.sessions[session].folder / "rgb"
    return folder, sorted(p.name for p in folder.glob("*.jpg"))


def test_a_tag_in_the_window_is_found_where_the_roi_search_finds_it(ci_study, detector):
    folder, names = _ci_frames(ci_study)
    compared = 0
    for name in names:
        frame = read_image(folder / name, mirrored=True)
        tags = detect_in_roi(detector, frame, Roi())
        if len(tags) != 1:
            continue
        window = search_window(tags[0].corners, ROI_BOX, 48)
        found = detect_in_window(detector, frame, window, ROI_BOX)
        assert found is not None and len(found) == 1 and found[0].tag_id == tags[0].tag_id, name
        # the detector computes in float32 relative to its image's corner, and a region connected
        # only outside the window can split: the same corners to 1e-5 px on most frames, not all
        assert np.abs(found[0].corners - tags[0].corners).max() < 0.1, name
        # a window that cuts the tag in half finds nothing it trusts
        cx, cy = tags[0].centre
        cut = (int(cx) // 4 * 4, ROI_BOX[1], ROI_BOX[2], ROI_BOX[3])
        if cut[0] > ROI_BOX[0]:
            assert detect_in_window(detector, frame, cut, ROI_BOX) is None, name
        compared += 1
    assert compared >= 20, f"only {compared} frames of the ci twin showed one tag"


def test_the_coarse_search_finds_what_the_roi_search_finds(ci_study, detector):
    folder, names = _ci_frames(ci_study, 2)
    found = 0
    with TagDetector(quad_decimate=COARSE_DECIMATE) as coarse:
        for name in names:
            frame = read_image(folder / name, mirrored=True)
            expected = detect_in_roi(detector, frame, Roi())
            tags = detect_coarse_then_fine(coarse, detector, frame, ROI_BOX)
            assert [t.tag_id for t in tags] == [t.tag_id for t in expected], name
            for a, b in zip(tags, expected):
                assert np.abs(a.corners - b.corners).max() < 0.2, name
            found += len(tags)
    assert found >= 20, f"only {found} tags in a session of the ci twin"


def _same_analysis(a, b) -> bool:
    if type(a.result) is not type(b.result) or getattr(a.result, "reason", None) != getattr(b.result, "reason", None):
        return False
    if (a.pose is None) != (b.pose is None):
        return False
    if a.pose is not None and not (np.array_equal(a.pose.tag.corners, b.pose.tag.corners)
                                   and a.pose.rotation == b.pose.rotation
                                   and np.array_equal(a.object_image, b.object_image)):
        return False
    return not isinstance(a.result, Observation) or np.array_equal(a.result.grasp.centre, b.result.grasp.centre)


def test_the_partial_decode_changes_no_frames_analysis(ci_study, detector):
    objects = ci_study.objects
    folder, names = _ci_frames(ci_study, 1)
    outcomes = list(analyse_frame_files(folder, names, objects, detector, decode="partial", tag_search="roi"))
    assert [o.name for o in outcomes] == names and {o.search for o in outcomes} == {"roi"}
    for o in outcomes:
        expected = analyse_frame(read_image(folder / o.name, mirrored=True), objects, detector)
        assert _same_analysis(o.analysis, expected), o.name


@pytest.mark.parametrize("decode, tag_search", [("partial", "tracked"), ("full", "tracked"), ("partial", "coarse")])
def test_the_tracked_search_finds_what_the_roi_search_finds(ci_study, detector, decode, tag_search):
    objects = ci_study.objects
    folder, names = _ci_frames(ci_study)
    outcomes = list(analyse_frame_files(folder, names, objects, detector, decode=decode, tag_search=tag_search,
                                        reanchor_every=3))
    searches = [o.search for o in outcomes]
    assert searches[0] == "roi" and "window" in searches, searches
    run = 0
    for o in outcomes:                          # re-anchored: at most 2 window searches in a row
        run = run + 1 if o.search == "window" else 0
        assert run <= 2, searches
        expected = analyse_frame(read_image(folder / o.name, mirrored=True), objects, detector)
        assert type(o.analysis.result) is type(expected.result), o.name
        assert getattr(o.analysis.result, "reason", None) == getattr(expected.result, "reason", None), o.name
        if expected.pose is not None:
            assert np.abs(o.analysis.pose.tag.corners - expected.pose.tag.corners).max() < 0.2, o.name
            assert abs(np.degrees(o.analysis.pose.rotation - expected.pose.rotation)) < 0.1, o.name


def test_an_unreadable_frame_is_an_outcome_and_restarts_the_search(ci_study, detector, tmp_path):
    folder, names = _ci_frames(ci_study)
    for name in names[3:6]:
        (tmp_path / name).write_bytes((folder / name).read_bytes())
    middle = names[4]
    (tmp_path / middle).write_bytes((folder / middle).read_bytes()[:5000])
    outcomes = list(analyse_frame_files(tmp_path, names[3:6], ci_study.objects, detector))
    assert outcomes[1].error is not None and outcomes[1].analysis is None
    with pytest.raises(Exception) as full:
        read_image(tmp_path / middle, mirrored=True)
    assert str(outcomes[1].error) == str(full.value)
    assert outcomes[2].search == "roi"


def test_a_frame_cut_short_below_its_roi_after_one_without_a_tag_is_read_from_its_roi(ci_study, detector, tmp_path):
    from handoverlib.frames.extract import RejectionReason

    folder, names = _ci_frames(ci_study)
    first = [n for n in names if not detect_in_roi(detector, read_image(folder / n, mirrored=True), Roi())][:2]
    assert len(first) == 2, "the ci twin's first session has frames without a tag"
    data = (folder / first[1]).read_bytes()
    (tmp_path / first[0]).write_bytes((folder / first[0]).read_bytes())
    (tmp_path / first[1]).write_bytes(data[:len(data) * 15 // 16] + b"\xff\xd9")   # the bottom rows lost
    with pytest.raises(Exception):
        read_image(tmp_path / first[1], mirrored=True)
    outcomes = list(analyse_frame_files(tmp_path, first, ci_study.objects, detector, tag_search="coarse"))
    # rejected either way; from its ROI alone, the reason is the ROI's
    assert outcomes[1].error is None and outcomes[1].analysis.result.reason == RejectionReason.NO_TAG_IN_ROI


def test_the_partial_decode_gives_the_default_extractions_tables(ci_study, ci_extraction, tmp_path):
    from handoverlib.study.extraction import extract_study

    fast = extract_study(ci_study, tmp_path / "partial", StudyExtractionConfig(decode="partial"), workers=2,
                         progress=False)
    for name in ("frames", "samples", "rejections", "skin"):
        pd.testing.assert_frame_equal(getattr(fast, name), getattr(ci_extraction, name), check_exact=True)


@pytest.mark.parametrize("tag_search", ["tracked", "coarse"])
def test_the_tracked_extraction_keeps_every_frames_status(ci_study, ci_extraction, tmp_path, tag_search):
    from handoverlib.study.extraction import extract_study

    tracked = extract_study(ci_study, tmp_path / "tracked", StudyExtractionConfig(decode="partial", tag_search=tag_search),
                            workers=2, progress=False)
    keys = ["session", "frame"]
    merged = ci_extraction.frames.merge(tracked.frames, on=keys, suffixes=("", "_tracked"))
    assert len(merged) == len(ci_extraction.frames)
    assert (merged["status"] == merged["status_tracked"]).all()
    located = merged["tag_cx"].notna()
    assert np.allclose(merged.loc[located, "tag_cx"], merged.loc[located, "tag_cx_tracked"], atol=0.2)


def test_the_thesis_code_convention_refuses_the_fast_paths(ci_study, detector):
    thesis = ExtractionConfig(convention="thesis-code")
    for options in ({"decode": "partial"}, {"tag_search": "tracked"}, {"tag_search": "coarse"}):
        with pytest.raises(SettingsError, match="thesis-code"):
            StudyExtractionConfig(frame=thesis, **options)
    StudyExtractionConfig(frame=thesis)                       # the defaults stay its own
    folder, names = _ci_frames(ci_study)
    with pytest.raises(ValueError, match="thesis-code"):
        next(analyse_frame_files(folder, names, ci_study.objects, detector, settings=thesis))
    frame = read_image(folder / names[4], mirrored=True)
    with pytest.raises(ValueError, match="thesis-code"):
        locate_object(frame, ci_study.objects, detector, thesis, tags=detect_in_roi(detector, frame, Roi()))
