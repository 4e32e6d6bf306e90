"""The ``thesis-code`` convention against the thesis author's own extractor, frame by frame.

The author's C++ extractor is built from ``../shared/thesis-code`` in a temporary folder and run one
process per frame (as its ``extract.sh`` does), the author's ``handover2sample`` on its output under
Debian's python3; handoverlib extracts the same frames with ``convention: thesis-code``. The study
is the ci profile's twin rendered with the thesis's real objects. Marked like the thesis-data tests:
it skips with the reason when the author's code or the Debian packages are missing, and fails
instead in CI (``.ci/run`` installs the packages).
"""
from __future__ import annotations

import dataclasses
import sys

import pytest

from conftest import REPO, WORKSPACE, thesis_data_required

sys.path.insert(0, str(REPO / "tools"))
import thesis_code_oracle as oracle  # noqa: E402

pytestmark = [pytest.mark.thesis_data, pytest.mark.slow]


def _unavailable(message: str):
    if thesis_data_required():
        pytest.fail(message + "; the oracle is required in CI")
    pytest.skip(message)


@pytest.fixture(scope="module")
def oracle_run(thesis_data, tmp_path_factory):
    """The real-objects ci twin, the author's pipeline on it and handoverlib's thesis-code extraction."""
    from handoverlib.frames.extract import ExtractionConfig
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig
    from handoverlib.synth import generate_study
    from handoverlib.workflow.profiles import load_profile

    if not (WORKSPACE.thesis_code / "src" / "extract" / "handover.cpp").is_file():
        _unavailable(f"the thesis author's code is not at {WORKSPACE.thesis_code} (set HANDOVER_THESIS_CODE)")
    missing = oracle.missing_packages()
    if missing:
        _unavailable(f"Debian packages for the author's extractor missing: {' '.join(missing)}")
    root = tmp_path_factory.mktemp("oracle")
    config = dataclasses.replace(load_profile("ci", WORKSPACE).settings.study, objects_source="real")
    study = generate_study(config, root / "study", progress=False, workers=2, real_objects=thesis_data / "objects")
    author, seconds = oracle.run_oracle(WORKSPACE.thesis_code, study, root / "author", processes=2)
    settings = StudyExtractionConfig(frame=ExtractionConfig(convention="thesis-code"), filter="thesis",
                                       calibration="fixed")
    ours = extract_study(study, root / "ours", settings, workers=2, progress=False)
    comparison = oracle.compare_frames(author, ours.frames)
    print(f"\nauthor's extractor: {sum(a.handover for a in author)} handovers in {len(author)} frames, {seconds:.1f} s "
          "(two processes at a time: not extract.sh's timing)")
    print(oracle.feature_agreement(comparison).to_string(index=False))
    return comparison


def test_the_same_frames_show_a_handover(oracle_run):
    assert len(oracle_run) >= 300
    agree = (oracle_run["author_handover"] == oracle_run["handover"]).mean()
    disagreeing = oracle_run[oracle_run["author_handover"] != oracle_run["handover"]]
    assert agree >= 0.99, disagreeing[["session", "frame", "author_handover", "author_stderr", "reason"]].to_string()
    assert oracle_run["handover"].sum() >= 150


def test_every_feature_agrees_on_99_percent_of_the_common_frames(oracle_run):
    agreement = oracle_run.pipe(oracle.feature_agreement)
    assert (agreement["frames"] >= 150).all()
    assert (agreement["agree"] >= 0.99).all(), agreement.to_string()


def test_the_first_sample_of_each_object_measures_from_the_db_centre(oracle_run):
    """The author's stateful centre: only the first handover of each object uses objects.db's value.
    Both sides agree on those rows too, and they are a small minority of the samples."""
    both = oracle_run[oracle_run["author_handover"] & oracle_run["handover"]]
    first = both.drop_duplicates("tag_id")
    assert len(first) == both["tag_id"].nunique() >= 10
    relative = ((first["author_distance"] - first["distance"]).abs() / first["author_distance"]).max()
    assert relative <= oracle.RELATIVE_TOLERANCE


def test_ci_installs_the_packages_the_oracle_needs():
    ci = (REPO / ".ci" / "run").read_text()
    assert all(package in ci for package in oracle.DEBIAN_PACKAGES)
