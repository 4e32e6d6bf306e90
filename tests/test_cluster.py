"""The clustering estimator on hand-made samples of known structure."""
import numpy as np
import pandas as pd
import pytest

from handoverlib.clustering.assignment import assign_objects, assignment_table, cluster_settings
from handoverlib.clustering.comparison import CLUSTERERS, make_clusterer
from handoverlib.clustering.estimator import CHECK_ESTIMATOR_EXPECTED_FAILURES, HandoverClustering, knee_distances
from handoverlib.errors import ClusteringError
from handoverlib.frames.features import CLUSTERED_FEATURES

CENTRES = {  # three handover styles in the 5 clustered features
    "tool": [-0.25, 0.35, 0.05, 0.0, -1.0],
    "container": [0.0, 0.15, 0.40, -0.3, 0.95],
    "box": [0.1, 0.30, 0.25, -1.0, 0.0],
}
OBJECTS = {"hammer": "tool", "pen": "tool", "knife": "tool", "can": "container", "glass": "container", "box": "box"}


def samples(rng, per_object=40, noise=0.02):
    rows = []
    for obj, style in OBJECTS.items():
        for x in rng.normal(CENTRES[style], noise, (per_object, 5)):
            rows.append({"object": obj, **dict(zip(CLUSTERED_FEATURES, x))})
    return pd.DataFrame(rows)


def test_three_styles_give_k_3_and_the_right_objects(rng):
    table = samples(rng)
    model = HandoverClustering(k_range=(2, 8)).fit(table)
    assert model.k_ == 3 and model.choice()["elbow_range"][0] <= 3 <= model.choice()["elbow_range"][1]
    assert model.sweep_.mean_silhouette[model.sweep_.k == 3][0] > 0.8
    heat = assignment_table(table["object"], model.labels_, model.k_)
    assignment = assign_objects(heat)
    assert assignment.loc["hammer", "cluster"] == assignment.loc["pen", "cluster"] == assignment.loc["knife", "cluster"]
    assert assignment.loc["can", "cluster"] == assignment.loc["glass", "cluster"] != assignment.loc["hammer", "cluster"]
    assert assignment.loc["box", "cluster_kind"] == "outlier" and assignment.loc["can", "cluster_kind"] == "class"
    assert not assignment["by_plurality"].any()
    np.testing.assert_array_equal(model.predict(table), model.labels_)
    assert model.principal_axes().shape == (3, 6)


def test_plurality_majority_and_noise():
    heat = pd.DataFrame({0: [10, 4, 0], 1: [0, 3, 0], 2: [0, 3, 6], 3: [0, 0, 0]}, index=["a", "b", "c"])
    plurality = assign_objects(heat)
    assert plurality.loc["b", "cluster"] == 0 and plurality.loc["b", "by_plurality"]
    majority = assign_objects(heat, rule="majority")
    assert majority.loc["b", "cluster"] == -1 and majority.loc["b", "cluster_kind"] == "unassigned"
    assert plurality.loc["a", "cluster_kind"] == "class" and plurality.loc["c", "cluster_kind"] == "outlier"
    from handoverlib.clustering.assignment import cluster_kinds
    assert cluster_kinds(heat, plurality)[3] == "noise"


def test_knee_of_a_sharp_elbow():
    k = np.arange(2, 10, dtype=float)
    inertia = np.array([100, 50, 10, 8, 7, 6, 5, 4], float)
    assert k[np.argmax(knee_distances(k, inertia))] == 4


def test_fixed_k_and_settings(rng):
    table = samples(rng)
    model = HandoverClustering(k_range=(2, 6), n_clusters=4).fit(table)
    assert model.k_ == 4 and len(set(model.labels_)) == 4
    settings = cluster_settings(table, model.labels_for(3))
    tool = settings.loc[settings["direction_y"].idxmin()]
    assert tool["rotation_deg"] == pytest.approx(-90, abs=2)


@pytest.mark.parametrize("table, message", [
    (pd.DataFrame(columns=list(CLUSTERED_FEATURES)), "no samples"),
    (pd.DataFrame([dict(zip(CLUSTERED_FEATURES, [0, 0, 0, 0, 0]))] * 2), "cannot be split"),
    (pd.DataFrame([dict(zip(CLUSTERED_FEATURES, [np.nan, 0, 0, 0, 0]))] * 20), "NaN"),
    (pd.DataFrame({"rotation_z": [0.1] * 20}), "no column"),
])
def test_bad_input_is_a_clear_error(table, message):
    with pytest.raises(ClusteringError, match=message):
        HandoverClustering().fit(table)


def test_one_object_only_still_clusters_its_samples(rng):
    table = samples(rng)
    table = table[table["object"] == "hammer"]
    model = HandoverClustering(k_range=(2, 4)).fit(table)
    assignment = assign_objects(assignment_table(table["object"], model.labels_, model.k_))
    assert len(assignment) == 1 and assignment["cluster_kind"].iloc[0] == "outlier"


def test_cluster_command_writes_the_tables(tmp_path, rng, capsys):
    import json

    from handoverlib.workflow.cli import main

    samples(rng).to_parquet(tmp_path / "samples.parquet")
    assert main(["cluster", str(tmp_path / "samples.parquet"), "--out", str(tmp_path / "out"), "--k-max", "8"]) == 0
    choice = json.loads((tmp_path / "out" / "choice.json").read_text())
    assert choice["k"] == 3
    assignment = pd.read_csv(tmp_path / "out" / "table4_2_assignment.csv", index_col=0)
    assert assignment.loc["box", "cluster_kind"] == "outlier"
    for name in ("fig4_2_k_sweep.csv", "fig4_5_heat_map.csv", "cluster_settings.csv", "table4_1_principal_axes.csv",
                 "clusterers_assignment.csv"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    pd.DataFrame({"object": list(OBJECTS), "class": list(OBJECTS.values())}).to_csv(tmp_path / "truth.csv", index=False)
    assert main(["cluster", str(tmp_path / "samples.parquet"), "--out", str(tmp_path / "out"), "--k-max", "8",
                 "--truth", str(tmp_path / "truth.csv")]) == 0
    clusterers = pd.read_csv(tmp_path / "out" / "clusterers.csv", index_col=0)
    assert clusterers.loc["k-means", "ari_objects_vs_truth"] == 1.0
    assignment = pd.read_csv(tmp_path / "out" / "table4_2_assignment.csv", index_col=0)
    assert (assignment["true_class"] == assignment.index.map(OBJECTS)).all()
    assert main(["cluster", str(tmp_path / "missing.csv"), "--out", str(tmp_path / "x")]) == 2
    assert "no such samples table" in capsys.readouterr().err


def test_other_clusterers_agree_on_well_separated_styles(rng):
    from handoverlib.clustering.comparison import class_agreement, compare_clusterers

    table = samples(rng)
    model = HandoverClustering(k_range=(2, 8)).fit(table)
    comparison = compare_clusterers(model, table, classes=OBJECTS)
    summary = comparison.summary
    assert list(summary.index) == ["k-means", "gaussian mixture", "agglomerative (ward)"]
    assert summary.loc["gaussian mixture", "k"] == 3          # lowest BIC at the true number of styles
    assert (summary["ari_objects_vs_truth"] == 1.0).all()
    assert summary.loc["k-means", "ari_samples_vs_kmeans"] == 1.0
    assert comparison.bic.idxmin() == 3 and comparison.assignments.shape == (6, 3)
    # a wrong assignment lowers the agreement; unassigned objects count as clusters of their own
    wrong = assign_objects(assignment_table(table["object"], model.labels_, model.k_))
    wrong.loc["box", "cluster"] = wrong.loc["can", "cluster"]
    assert class_agreement(wrong, OBJECTS) == pytest.approx(0.706, abs=1e-3)
    lonely = wrong.assign(cluster=-1)
    assert class_agreement(lonely, OBJECTS) == 0.0
    with pytest.raises(ClusteringError, match="fewer than two"):
        class_agreement(wrong, {"spoon": "tool"})


def test_class_setting_is_drawn_where_the_grasp_is(synthetic_objects):
    from handoverlib.clustering.figures import setting_image

    obj = synthetic_objects[2]
    setting = pd.Series({"rotation_deg": 90.0, "direction_x": 0.0, "direction_y": -1.0, "distance_ratio": 0.2,
                         "area_ratio": 0.05, "grasp_aspect": 1.0, "grasp_angle": 0.0})
    image = setting_image(obj, setting, colour=(0, 0, 255))
    assert image.shape == obj.image.shape
    # grasp above the centre, then a quarter turn clockwise on screen: it ends up right of the centre
    cx, cy = obj.centre
    offset = 0.2 * obj.shape.diagonal
    marker = image[int(round(cy)), int(round(cx + offset))]
    assert tuple(marker) == (255, 255, 255)
    assert tuple(image[int(round(cy)), int(round(cx - offset))]) != (255, 255, 255)


def test_handover_clustering_passes_check_estimator():
    from sklearn.utils.estimator_checks import check_estimator

    # a short sweep: the checks test the estimator's contract, not the sweep's length (the
    # default's 14 values of k with 10 starts each took a minute of CI for the same checks)
    results = check_estimator(HandoverClustering(k_range=(2, 5), n_init=3),
                              expected_failed_checks=CHECK_ESTIMATOR_EXPECTED_FAILURES, on_skip=None)
    failed = {r["check_name"] for r in results if r["status"] == "xfail"}
    assert failed == set(CHECK_ESTIMATOR_EXPECTED_FAILURES)       # the list of known failures is not stale


def test_arrays_unfitted_and_a_small_sweep(rng):
    from sklearn.exceptions import NotFittedError

    table = samples(rng, per_object=2)                            # 12 samples: k_range (2, 15) stops at 11
    with pytest.raises(NotFittedError):
        HandoverClustering().predict(table)
    frame = HandoverClustering().fit(table)
    assert frame.sweep_.k.max() == 11 and frame.n_features_in_ == 5
    assert list(frame.feature_names_in_) == list(CLUSTERED_FEATURES)
    array = HandoverClustering().fit(table[list(CLUSTERED_FEATURES)].to_numpy())
    np.testing.assert_array_equal(array.labels_, frame.labels_)
    assert not hasattr(array, "feature_names_in_") and list(array.principal_axes().columns[:5]) == list(CLUSTERED_FEATURES)
    assert HandoverClustering(n_clusters=1).fit(table).labels_.max() == 0     # a fixed k outside the sweep
    assert issubclass(ClusteringError, ValueError)


@pytest.mark.parametrize("method", CLUSTERERS)
def test_make_clusterer_finds_the_styles(rng, method):
    table = samples(rng, per_object=10)
    Z = HandoverClustering(k_range=(2, 5)).fit(table).transform(table)
    labels = make_clusterer(method, 3).fit_predict(Z)
    assert assign_objects(assignment_table(table["object"], labels, 3))["cluster"].nunique() == 3
    with pytest.raises(ValueError, match="unknown clusterer"):
        make_clusterer("dbscan", 3)


def test_the_mixture_is_the_comparisons():
    gmm = make_clusterer("gaussian mixture", 4, random_state=7)
    assert (gmm.covariance_type, gmm.n_init, gmm.reg_covar, gmm.random_state) == ("full", 3, 1e-4, 7)
