"""The classification stage end to end on the ci twin: classes, data, folds, tables, model file, CLI."""
import numpy as np
import pandas as pd
import pytest

from handoverlib.classification.classes import (labels_of_test_objects, name_classes, thesis_classes, training_classes,
                                                true_classes)
from handoverlib.classification.dataset import leaked_photos, split_folds
from handoverlib.classification.experiments import (ClassificationConfig, cross_validate, experiment_inputs,
                                                    leave_one_object_out, object_impact, prepare_data)
from handoverlib.classification.final import evaluate_prepared, predict_files, save_trained, train_final
from handoverlib.classification.model_files import load_model
from handoverlib.errors import DatasetError
from handoverlib.rgbd.prepare import read_prepared_folder

TINY = ClassificationConfig(copies_per_photo=2, folds=2, epochs=2, batch_size=16, trainable=("fc8", "head"),
                            impact_steps=(1, 2), learning_rate=3e-5)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_classes_of_two_or_more_objects_named_by_the_test_labels():
    assignment = pd.DataFrame({"cluster": [0, 0, 1, 1, 2, -1],
                               "cluster_kind": ["class", "class", "class", "class", "outlier", "unassigned"]},
                              index=["pen", "knife", "can", "cup", "box", "tube"])
    object_cluster = training_classes(assignment)
    assert object_cluster == {"pen": 0, "knife": 0, "can": 1, "cup": 1}
    names = name_classes(object_cluster, {"pen": "A", "knife": "A", "can": "B", "cup": "B", "box": "C"})
    assert names == {0: "A", 1: "B"}
    assert name_classes(object_cluster, None) == {0: "cluster 0", 1: "cluster 1"}
    split = name_classes(object_cluster, {"pen": "A", "knife": "A", "can": "A", "cup": "A"})
    assert split == {0: "A", 1: "A (cluster 1)"}
    with pytest.raises(DatasetError, match="at least two"):
        training_classes(assignment.assign(cluster_kind="outlier"))


def test_thesis_classes_read_the_published_assignment():
    published = {"clustering_results": {"cluster_assignment": {"one": ["pen", "hammer"], "two": ["tube"],
                                                               "three": ["cup", "can"], "six": []}}}
    assert thesis_classes(published) == {"pen": "A", "hammer": "A", "tube": "two", "cup": "B", "can": "B"}


@pytest.fixture(scope="module")
def ci_data(ci_study):
    truth = true_classes(ci_study)
    object_class = {o: c for o, c in truth.items() if c in ("A", "B")}
    return prepare_data(ci_study, object_class, labels_of_test_objects(ci_study), TINY, progress=False)


@pytest.fixture(scope="module")
def ci_inputs(ci_data):
    """What TINY's trainable layers consume (the conv features), made once for the module's tests."""
    return experiment_inputs(ci_data, TINY, progress=False)


@pytest.fixture(scope="module")
def tiny_model(ci_data):
    model, _ = train_final(ci_data, TINY, progress=False)
    return model


def test_data_is_balanced_and_folds_do_not_leak(ci_data):
    table = ci_data.train.table
    assert ci_data.classes == ["A", "B"]
    per_class = table["class"].value_counts()
    assert per_class["A"] == per_class["B"]
    assert set(ci_data.test.table["class"]) == {"A", "B"} and len(ci_data.test.table) == 12 * 2 * 2
    for train_rows, val_rows in split_folds(table, TINY.folds, leakage_free=True):
        assert leaked_photos(table, train_rows, val_rows) == []


def test_cross_validation_gives_every_table(ci_data, ci_inputs):
    inputs = ci_inputs
    assert inputs.train.is_features and inputs.train.data.shape == (len(ci_data.train.table), 9216)
    assert inputs.test.is_features and len(inputs.test) == len(ci_data.test.table)
    cv = cross_validate(ci_data, TINY, inputs=inputs, progress=False)
    assert len(cv.folds) == 2
    t44 = cv.table_4_4()
    assert list(t44.index) == ["validation", "test"] and ((t44["min"] >= 0) & (t44["max"] <= 1)).all()
    assert set(cv.table_4_5().index) == set(ci_data.test.table["object"])
    confusion = cv.confusion()
    assert confusion.to_numpy().sum() == len(ci_data.test.table)
    assert list(cv.table_4_6().index)[:2] == ["A", "B"]
    wrong = cv.mispredicted()
    best = cv.best_fold()
    assert len(wrong) == int((best.test_pred != ci_data.labels(ci_data.test.table)).sum())
    curves = cv.curves()
    assert {"train_loss", "val_acc", "test_acc", "fold"} <= set(curves) and len(curves) == 2 * TINY.epochs
    # the same settings give the same predictions
    again = cross_validate(ci_data, TINY, inputs=inputs, progress=False)
    np.testing.assert_array_equal(again.folds[0].test_pred, cv.folds[0].test_pred)


def test_leave_one_object_out_and_object_impact(ci_data, ci_inputs):
    config = ClassificationConfig(**{**TINY.__dict__, "epochs": 1})       # the same inputs: epochs do not change them
    inputs = ci_inputs
    loo = leave_one_object_out(ci_data, config, inputs=inputs, progress=False)
    assert set(loo.index) <= set(ci_data.train.table["object"]) and len(loo) >= 8
    assert loo["accuracy"].between(0, 1).all()
    summary, per_object = object_impact(ci_data, config, inputs=inputs, progress=False)
    assert list(summary.index) == [2, 4] and list(per_object.columns) == [2, 4]
    assert summary.loc[2, "added"] == "glass, hammer"


def test_model_file_round_trip_and_predict_command(ci_data, tiny_model, ci_study, tmp_path, capsys):
    from handoverlib.workflow.cli import main

    path = save_trained(tmp_path / "model.pt", tiny_model, ci_data, TINY)
    saved = load_model(path)
    assert saved.classes == ["A", "B"] and "pen" in saved.class_objects["A"]
    capture = next(iter(ci_study.captures("test").values()))[0][0]
    table = predict_files(saved, [capture])
    assert table.loc[0, "class"] in ("A", "B") and 0.5 <= table.loc[0, "probability"] <= 1
    bad = tmp_path / "bad.jpg"
    bad.write_bytes(b"not a jpeg")
    assert main(["predict", "--model", str(path), str(capture), str(bad)]) == 1
    out, err = capsys.readouterr()
    line = out.strip().split("\t")
    assert line[0] == str(capture) and line[1] in ("A", "B") and "," in line[2] and 0.5 <= float(line[3]) <= 1
    assert "bad.jpg" in err and "error" in err


def test_a_capture_is_prepared_for_a_model_as_its_training_images_were(ci_study):
    from handoverlib.rgbd.prepare import jpeg_round_trip
    from handoverlib.rgbd.prepare import capture_input
    from handoverlib.classification.final import preprocessing_settings, read_input_image
    from handoverlib.rgbd.locate import locate_in_capture
    from handoverlib.rgbd.capture import read_capture
    from handoverlib.rgbd.prepare import rgd_image
    from handoverlib.transfer.predict import network_input, object_mask

    colour = next(iter(ci_study.captures("test").values()))[0][0]
    capture = read_capture(colour, colour.parent.parent / "depth" / colour.stem)
    preprocessing = preprocessing_settings(ClassificationConfig(jpeg_quality=(70, 90)))
    assert preprocessing["jpeg_quality"] == 90
    centre = locate_in_capture(capture).centre
    plain = rgd_image(capture, centre, 227)
    prepared = capture_input(capture, centre, preprocessing)
    np.testing.assert_array_equal(prepared, jpeg_round_trip(plain, 90))
    assert np.abs(prepared.astype(int) - plain).max() > 0
    np.testing.assert_array_equal(read_input_image(colour, preprocessing), prepared)
    np.testing.assert_array_equal(capture_input(capture, centre, {"size": 227}), plain)   # a model saved before
    saved = type("Saved", (), {"preprocessing": preprocessing})()
    mask = object_mask(capture)
    np.testing.assert_array_equal(network_input(saved, capture, mask),
                                  capture_input(capture, np.argwhere(mask > 0).mean(axis=0)[::-1], preprocessing))


@pytest.mark.thesis_data
def test_a_twin_model_predicts_the_real_test_images(ci_data, tiny_model, thesis_data, tmp_path):
    result = evaluate_prepared(tiny_model, ci_data.classes, *read_prepared_folder(thesis_data / "test-images-sample"))
    assert len(result) == 14 and set(result["class"]) == {"A", "B"}
    assert result["probability"].between(0.5, 1).all()


@pytest.mark.slow
def test_train_command_writes_a_model_predict_reads(tmp_path, capsys, thesis_data):
    from handoverlib.workflow.cli import main

    out = tmp_path / "model.pt"
    assert main(["train", "--profile", "ci", "--out", str(out)]) == 0
    saved = load_model(out)
    assert len(saved.classes) >= 2 and saved.preprocessing["size"] == 227
    images = sorted((thesis_data / "test-images-sample").glob("*.jpg"))[:2]
    capsys.readouterr()
    assert main(["predict", "--model", str(out), *map(str, images)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2 and all(line.split("\t")[1] in saved.classes for line in lines)
