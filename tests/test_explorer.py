"""The cluster explorer: the views of a choice, the cache, and the widgets driven as a user would."""
import numpy as np
import pandas as pd
import pytest

from handoverlib.clustering.explorer import ClusterExplorer, ExplorerError, ExplorerConfig, heat_map_html
from handoverlib.frames.features import CLUSTERED_FEATURES
from handoverlib.workflow.explorer_app import ExplorerApp, ExplorerSource, cached_profiles, load_source
from handoverlib.workflow.workspace import Workspace


@pytest.fixture(scope="module")
def samples():
    """Three well-separated handover styles over six objects, 60 samples each."""
    rng = np.random.default_rng(0)
    rows = []
    for style, objects in enumerate((("knife", "pen"), ("cup", "glass"), ("box", "tube"))):
        for obj in objects:
            centre = np.eye(len(CLUSTERED_FEATURES))[style] * 3
            for i, x in enumerate(centre + rng.normal(0, 0.2, (60, len(CLUSTERED_FEATURES)))):
                rows.append({"object": obj, "session": f"s{style}", "frame": f"{i:04d}.jpg", **dict(zip(CLUSTERED_FEATURES, x)),
                             "grasp_width": 20.0, "grasp_height": 10.0, "grasp_angle": 0.0})
    return pd.DataFrame(rows)


@pytest.fixture()
def explorer(samples):
    return ClusterExplorer(samples, k_range=(2, 8), n_init=3)


def test_the_automatic_choice_finds_the_three_styles(explorer):
    view = explorer.view()
    assert view.settings.k == 3
    assert view.assignment.groupby("cluster").size().tolist() == [2, 2, 2]
    assert view.heat.shape == (6, 3) and view.heat.to_numpy().sum() == 360
    assert list(view.sweep["k"]) == list(range(2, 9))
    assert {"pc1", "pc2", "pc3", "cluster", "object", "sample"} <= set(view.points.columns)


def test_a_new_k_answers_from_the_cached_sweep(explorer):
    explorer.view(ExplorerConfig(k=3))
    model = next(iter(explorer._models.values()))
    view = explorer.view(ExplorerConfig(k=5))
    assert len(explorer._models) == 1 and next(iter(explorer._models.values())) is model
    assert view.heat.shape[1] == 5 and view.points["cluster"].nunique() == 5


def test_features_objects_and_clusterers_change_the_views(explorer):
    two = explorer.view(ExplorerConfig(features=("rotation_z", "distance_ratio"), n_components=3))
    assert two.settings.n_components == 2 and "pc3" not in two.points
    some = explorer.view(ExplorerConfig(objects=("knife", "cup"), k=2))
    assert sorted(some.heat.index) == ["cup", "knife"] and len(some.points) == 120
    ward = explorer.view(ExplorerConfig(k=3, clusterer="ward"))
    assert ward.assignment.groupby("cluster").size().tolist() == [2, 2, 2]
    with pytest.raises(ExplorerError, match="no samples of spoon"):
        explorer.view(ExplorerConfig(objects=("spoon",)))
    with pytest.raises(ExplorerError, match="outside the sweep"):
        explorer.view(ExplorerConfig(k=12))
    with pytest.raises(ExplorerError, match="ward needs 2 <= k < 60"):
        explorer.view(ExplorerConfig(objects=("knife",), k=60, clusterer="ward"))


def test_the_heat_map_table_names_its_k_and_boxes_each_objects_cluster(explorer):
    text = heat_map_html(explorer.view(ExplorerConfig(k=4)))
    assert "data-k='4'" in text and text.count("<tr>") == 7 and text.count("border:2px") == 6


def test_widgets_drive_every_view(explorer):
    app = ExplorerApp(explorer)
    assert app.view.settings.k == 3 and app.curves.value[:4] == b"\x89PNG"
    before = app.curves.value
    app.controls["k"].value = 5
    assert app.curves.value != before                       # the chosen k is marked on the curves
    assert app.view.settings.k == 5 and "data-k='5'" in app.heat.value
    assert len(app.scatter.data) == 5
    app.controls["objects"].value = ("knife", "pen", "cup")
    assert sorted(app.view.heat.index) == ["cup", "knife", "pen"]
    app.controls["dims"].value = "3-D"
    assert app.scatter.data[0].type == "scatter3d" and len(app.scatter.data) == 5
    app.controls["dims"].value = "2-D"
    app.controls["features"].value = ("rotation_z", "distance_ratio")
    assert app.controls["n_components"].max == 2 and app.view.settings.n_components == 2
    app.controls["dims"].value = "3-D"            # two components: the scatter stays 2-D
    assert app.scatter.data[0].type == "scatter"
    app.controls["features"].value = ()
    assert "at least one feature" in app.status.value   # the error is shown, the last views stay
    assert app.view.settings.features == ("rotation_z", "distance_ratio")


def test_a_clicked_sample_shows_its_frame(ci_study, ci_extraction):
    from handoverlib.study.extraction import skin_ranges

    app = ExplorerApp(ClusterExplorer(ci_extraction.samples, n_init=2), objects={o.name: o for o in ci_study.objects.values()},
                      study=ci_study, skin=skin_ranges(ci_extraction.skin))
    assert app.settings_image.value[:4] == b"\x89PNG"          # Fig 4.6 on the objects
    app.show_sample(0)
    assert ci_extraction.samples["object"].iloc[0] in app.frame_caption.value
    assert app.frame_image.value[:4] == b"\x89PNG", app.frame_caption.value
    assert app.frame_image.layout.display == "inline"


@pytest.fixture()
def workspace(tmp_path, samples):
    """A workspace of three profiles: a and b with a cached extraction, c without."""
    root = tmp_path / "ws"
    (root / "notebooks").mkdir(parents=True)
    (root / "params").mkdir()
    for name in ("a", "b", "c"):
        (root / "params" / f"{name}.yaml").write_text(f"description: profile {name}\nstudy_dir: data/{name}\n")
    ws = Workspace.at(root)
    for name, objects in (("a", None), ("b", ["knife", "cup"])):
        folder = ws.extraction_dir(name)
        folder.mkdir(parents=True)
        (samples if objects is None else samples[samples["object"].isin(objects)]).to_parquet(folder / "samples.parquet")
    return ws


def test_the_study_control_offers_the_profiles_with_a_cached_extraction(explorer, workspace):
    assert cached_profiles(workspace) == ["a", "b"]
    app = ExplorerApp(explorer, workspace=workspace, source="a")
    assert app.source.options == ("a", "b") and app.source.value == "a" and not app.source.disabled
    alone = ExplorerApp(explorer)
    assert alone.source.options == ("(this study)",) and alone.source.disabled


def test_switching_the_study_resets_the_controls(explorer, samples, workspace):
    app = ExplorerApp(explorer, workspace=workspace, source="a")
    app.source.value = "b"                 # loads b's cached samples (no study folder: no frames, no objects)
    assert app.controls["objects"].options == ("cup", "knife") and sorted(app.view.heat.index) == ["cup", "knife"]
    assert len(app.view.points) == 120 and app.study is None
    app.switch(ExplorerSource("a", samples))
    assert len(app.view.points) == 360
    with pytest.raises(ExplorerError, match="no cached extraction for profile 'c'"):
        load_source("c", workspace)


def test_the_study_control_loads_a_cached_extraction_and_reverts_on_failure(explorer, samples, workspace,
                                                                             monkeypatch):
    from handoverlib.workflow import explorer_app as module

    def fake_load(name, ws):
        assert ws is workspace
        if name == "b":
            raise OSError("unreadable parquet")
        return module.ExplorerSource(name, samples[samples["object"] != "box"])

    monkeypatch.setattr(module, "load_source", fake_load)
    app = ExplorerApp(explorer, workspace=workspace, source="x")
    assert app.source.options == ("x", "a", "b")
    app.source.value = "a"
    assert "box" not in app.view.heat.index and app.settings_image.layout.display == "none"
    app.source.value = "b"
    assert app.source.value == "a" and "unreadable parquet" in app.status.value
