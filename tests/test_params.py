import pytest

from handoverlib.errors import ProfileError
from handoverlib.workflow.profiles import PARAMS_DIR, load_profile, validate


def test_every_shipped_profile_is_valid(thesis_data):
    names = sorted(p.stem for p in PARAMS_DIR.glob("*.yaml"))
    assert {"default", "ci"} <= set(names)
    for name in names:
        assert isinstance(load_profile(name), dict)


@pytest.mark.parametrize("params, message", [
    ({"sede": 1}, "unknown key 'sede'"),
    ({"seed": "one"}, "seed must be int"),
    ({"seed": True}, "seed must be int"),
    ({"convention": "text"}, "convention must be"),
    ({"clustering": {"k": 3}}, "clustering: unknown key 'k'"),
    ({"clustering": {"n_init": "ten"}}, "clustering.n_init must be int"),
    ({"clustering": {"k_range": [1, 5]}}, "k_range must be"),
    ({"clustering": {"rule": "most"}}, "rule must be"),
])
def test_broken_profiles_name_the_problem(params, message):
    with pytest.raises(ProfileError, match=message):
        validate(params)


def test_missing_profile_and_missing_objects(tmp_path):
    with pytest.raises(ProfileError, match="known profiles"):
        load_profile("no-such-profile")
    bad = tmp_path / "bad.yaml"
    bad.write_text("objects_dir: does/not/exist\n")
    with pytest.raises(ProfileError, match="objects_dir"):
        load_profile(bad)


def test_assets_dir_must_be_the_thesis_assets(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(f"assets_dir: {tmp_path}\n")
    with pytest.raises(ProfileError, match="assets_dir: .* is not the thesis assets"):
        load_profile(bad)
    with pytest.raises(ProfileError, match="assets_dir must be str or null"):
        validate({"assets_dir": 3})


@pytest.mark.thesis_data
def test_the_thesis_assets_profile_assembles_its_study(thesis_data, monkeypatch, tmp_path):
    from handoverlib.workflow import profiles as p
    from handoverlib.study.layout import Study

    monkeypatch.setattr(p, "REPO_ROOT", tmp_path)       # data/ of this test, not the checkout's
    profile = load_profile("thesis-assets")
    profile.pop("study")                                  # no twin: the study without recordings
    study = Study.open(p.prepare_study(profile, "thesis-assets"))
    assert study.root == tmp_path / "data" / "studies" / "thesis-assets"
    assert len(study.captures("train")) == 15 and study.sessions == []
    assert (study.root / "prepared-test" / "labels.csv").is_file()
