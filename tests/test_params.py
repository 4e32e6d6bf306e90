"""Profiles: one schema (dataclasses), every wrong key or type a ProfileError naming it, ``extends``,
the generated key reference, and the workspace that anchors their paths."""
import dataclasses

import pytest

from conftest import REPO, WORKSPACE
from handoverlib.classification import ClassificationConfig
from handoverlib.errors import ProfileError
from handoverlib.synth import SynthConfig
from handoverlib.workflow.profiles import (ClassificationSectionConfig, ProfileConfig, load_profile, schema_markdown,
                                           settings_from_values)
from handoverlib.workflow.workspace import Workspace, WorkspaceError


def test_every_shipped_profile_is_valid(thesis_data):
    names = WORKSPACE.profile_names()
    assert {"default", "ci", "thesis", "thesis-assets"} <= set(names)
    for name in names:
        profile = load_profile(name, WORKSPACE)
        assert isinstance(profile.settings, ProfileConfig) and profile.name == name


@pytest.mark.parametrize("values, message", [
    ({"sede": 1}, r"sede: unknown key"),
    ({"seed": "one"}, "seed must be int"),
    ({"seed": True}, "seed must be int"),
    ({"convention": "text"}, "convention must be one of 'corrected', 'thesis-code'"),
    ({"clustering": {"k": 3}}, r"clustering\.k: unknown key"),
    ({"clustering": {"n_init": "ten"}}, r"clustering\.n_init must be int"),
    ({"clustering": {"k_range": [1, 5]}}, "k_range must be"),
    ({"clustering": {"k_range": [2, 5, 9]}}, r"clustering\.k_range must be a list of 2"),
    ({"clustering": {"rule": "most"}}, r"clustering\.rule must be one of"),
    ({"clustering": 3}, "clustering: a section is a mapping"),
    ({"classification": {"epoch": 3}}, r"classification\.epoch: unknown key"),
    ({"classification": {"device": "tpu"}}, r"classification\.device must be one of"),
    ({"classification": {"trainable": 3}}, r"classification\.trainable must be"),
    ({"classification": {"impact_steps": [1, "two"]}}, r"classification\.impact_steps"),
    ({"study": {"participant": 3}}, r"study\.participant: unknown key"),
    ({"study": {"objects_source": "drawn"}}, r"study\.objects_source must be one of 'modelled', 'real'"),
    ({"study": {"participants": 1}}, r"study\.participants must be >= 2"),
    ({"assets_dir": 3}, "assets_dir must be str, not int"),
    # values out of range are named before any work (issue 15, class 5)
    ({"classification": {"batch_size": 0}}, r"classification\.batch_size must be >= 1"),
    ({"classification": {"dropout": 5.0}}, r"classification\.dropout must be < 1"),
    ({"classification": {"epochs": -1}}, r"classification\.epochs must be >= 1"),
    ({"classification": {"learning_rate": -1.0}}, r"classification\.learning_rate must be > 0"),
    ({"classification": {"copies_per_photo": 0}}, r"classification\.copies_per_photo must be >= 1"),
    ({"classification": {"folds": 1}}, r"classification\.folds must be >= 2"),
    ({"classification": {"trainable": ["fc99"]}}, r"classification\.trainable: unknown layers \['fc99'\]"),
    ({"clustering": {"n_components": 7.5}}, r"clustering\.n_components: a float is a share"),
    ({"clustering": {"n_components": 0}}, r"clustering\.n_components: an int is a number of components"),
    ({"study": {"frames_per_phase": {"fetching": "x"}}}, r"study\.frames_per_phase\.fetching must be int"),
    ({"study": {"frame_size": [1920]}}, r"study\.frame_size and study\.tag_px are"),
    ({"study": {"frame_size": [320, 240]}}, r"study\.frame_size must be >= 600"),
    ({"study": {"jpeg_quality": 101}}, r"study\.jpeg_quality must be <= 100"),
])
def test_broken_profiles_name_the_problem(values, message):
    with pytest.raises(ProfileError, match=message):
        settings_from_values(values)


def test_types_convert_as_yaml_writes_them():
    settings = settings_from_values({"seed": 3, "classification": {"learning_rate": 1, "trainable": ["fc8"],
                                                                   "impact_steps": [1, 2]},
                                     "clustering": {"k_range": [3, 9], "n_components": 0.9}})
    assert settings.classification.learning_rate == 1.0 and isinstance(settings.classification.learning_rate, float)
    assert settings.classification.trainable == ("fc8",) and settings.classification.impact_steps == (1, 2)
    assert settings.clustering.k_range == (3, 9) and settings.clustering.n_components == 0.9
    assert settings.classification.seed == 3          # the sections' seeds default to the profile's
    assert settings.study is None                     # no study: section, no twin


def test_one_schema_whatever_the_entry_point():
    """The twin and the classification stage validate through the same dataclass fields."""
    with pytest.raises(ProfileError, match=r"study\.jpeg_quality must be int"):
        SynthConfig.from_dict({"jpeg_quality": "high"})
    library = {f.name for f in dataclasses.fields(ClassificationConfig)}
    section = {f.name for f in dataclasses.fields(ClassificationSectionConfig)}
    assert section - library == {"classes", "prepared_test"}
    stage = load_profile("ci", WORKSPACE).classification_config()
    assert type(stage) is ClassificationConfig and stage.epochs == 2


def test_extends_lists_only_what_differs(tmp_path):
    child = tmp_path / "quick.yaml"
    child.write_text("extends: default\ndescription: fewer epochs\nclassification: {epochs: 1}\n")
    profile = load_profile(child, WORKSPACE)
    default = load_profile("default", WORKSPACE)
    assert profile.name == "quick" and profile.settings.classification.epochs == 1
    assert profile.settings.classification.folds == default.settings.classification.folds
    assert profile.settings.study == default.settings.study
    assert profile.twin_dir == WORKSPACE.twin_dir("quick")
    loop = tmp_path / "loop.yaml"
    loop.write_text("extends: loop.yaml\n")
    with pytest.raises(ProfileError, match="extends itself"):
        load_profile(loop, WORKSPACE)
    orphan = tmp_path / "orphan.yaml"
    orphan.write_text("extends: no-such-profile\n")
    with pytest.raises(ProfileError, match="known profiles"):
        load_profile(orphan, WORKSPACE)


def test_params_readme_is_generated_from_the_schema():
    readme = (REPO / "params" / "README.md").read_text()
    assert schema_markdown() in readme, "params/README.md is stale: run `make params-doc`"


def test_missing_profile_and_missing_objects(tmp_path):
    with pytest.raises(ProfileError, match="known profiles"):
        load_profile("no-such-profile", WORKSPACE)
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects_dir: does/not/exist\n")
    with pytest.raises(ProfileError, match="objects_dir"):
        load_profile(bad, WORKSPACE)
    both = tmp_path / "both.yaml"
    both.write_text("assets_dir: thesis-data\nstudy_dir: somewhere\n")
    with pytest.raises(ProfileError, match="set one"):
        load_profile(both, WORKSPACE)


def test_assets_dir_must_be_the_thesis_assets(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"assets_dir: {tmp_path}\n")
    with pytest.raises(ProfileError, match="assets_dir: .* is not the thesis assets"):
        load_profile(bad, WORKSPACE)


def test_the_workspace_is_found_from_notebooks_and_the_root(tmp_path, monkeypatch):
    assert Workspace.find(REPO / "notebooks").root == REPO
    assert Workspace.find(REPO).root == REPO
    monkeypatch.delenv("HANDOVER_WORKSPACE", raising=False)
    with pytest.raises(WorkspaceError, match="no handoverlib workspace"):
        Workspace.find(tmp_path)
    assert WORKSPACE.resolve("thesis-data/objects") == WORKSPACE.thesis_data / "objects"
    assert WORKSPACE.resolve("data/x") == REPO / "data" / "x"


@pytest.mark.thesis_data
def test_the_thesis_assets_profile_assembles_its_study(thesis_data, tmp_path):
    from handoverlib.study import Study
    from handoverlib.workflow.profiles import prepare_study

    import shutil

    shutil.copytree(REPO / "params", tmp_path / "params")
    workspace = Workspace(tmp_path, thesis_data)         # data/ of this test, not the checkout's
    profile = load_profile("thesis-assets", workspace, overrides={"study": None})
    study = Study.open(prepare_study(profile))            # no twin: the study without recordings
    assert study.root == tmp_path / "data" / "studies" / "thesis-assets"
    assert len(study.captures("train")) == 15 and study.sessions == []
    assert (study.root / "prepared-test" / "labels.csv").is_file()
