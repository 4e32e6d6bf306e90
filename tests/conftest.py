"""Shared fixtures: the thesis assets (marked, required in CI), a tag detector, synthetic objects."""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from handoverlib.frames.objects import load_objects, write_object_library
from handoverlib.synth.render import bar_object
from handoverlib.frames.tags import TagDetector
from handoverlib.workflow.workspace import Workspace

REPO = Path(__file__).resolve().parent.parent
WORKSPACE = Workspace.at(REPO)


def thesis_data_required() -> bool:
    """CI (``CI=true``) and ``HANDOVER_REQUIRE_THESIS_DATA=1`` turn a missing folder into a failure."""
    return os.environ.get("HANDOVER_REQUIRE_THESIS_DATA") == "1" or os.environ.get("CI") == "true"


@pytest.fixture(scope="session")
def thesis_data() -> Path:
    path = WORKSPACE.thesis_data
    if not (path / "objects" / "objects.db").is_file():
        message = (f"thesis assets not found at {path} (set HANDOVER_THESIS_DATA or place "
                   "../shared/thesis-data beside the repository)")
        if thesis_data_required():
            pytest.fail(message + "; they are required in CI")
        pytest.skip(message)
    return path


@pytest.fixture(scope="session")
def detector():
    with TagDetector() as d:
        yield d


@pytest.fixture(scope="session")
def thesis_objects(thesis_data):
    return load_objects(thesis_data / "objects")


@pytest.fixture(scope="session")
def synthetic_objects_dir(tmp_path_factory, detector) -> Path:
    """Two plain bar objects with real tag36h11 markers (tags 2 and 3), thesis format on disk."""
    folder = tmp_path_factory.mktemp("objects")
    write_object_library(folder, {2: bar_object(2, body=(200, 440)), 3: bar_object(3, body=(180, 400), colour=(60, 140, 60),
                                                                   tag_px=56)}, detector)
    return folder


@pytest.fixture(scope="session")
def synthetic_objects(synthetic_objects_dir):
    return load_objects(synthetic_objects_dir)


@pytest.fixture()
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def ci_study(tmp_path_factory):
    """The ci profile's twin, generated once for the session."""
    from handoverlib.study import Study
    from handoverlib.synth import generate_study
    from handoverlib.workflow.profiles import load_profile

    out = tmp_path_factory.mktemp("study") / "ci"
    generate_study(load_profile("ci", WORKSPACE).settings.study, out, progress=False)
    return Study.open(out)


@pytest.fixture(scope="session")
def ci_extraction(ci_study, tmp_path_factory):
    """The ci twin extracted with the default settings (filter and calibration on)."""
    from handoverlib.study.extraction import extract_study

    return extract_study(ci_study, tmp_path_factory.mktemp("extracted"), workers=2, progress=False)


@pytest.fixture(scope="module")
def one_torch_thread():
    """One intra-op torch thread for a test module: on a shared 2-core machine two OpenMP threads
    spin against other work and ran the network tests 3x slower (51 s against 16 s)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)
