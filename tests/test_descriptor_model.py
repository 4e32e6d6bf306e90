"""The descriptor learner (DescriptorNet): its training, its kernel head and its model files."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from handoverlib.classification.config import ClassificationConfig
from handoverlib.rgbd.shape import DESCRIPTOR_VERSION, DESCRIPTORS
from handoverlib.classification.descriptors import KERNEL_FEATURES, DescriptorNet
from handoverlib.classification.inference import predict_proba
from handoverlib.classification.model_files import load_model, save_model
from handoverlib.classification.training import TrainConfig, train
from handoverlib.errors import WeightsError

from rgd_images import toy_set


def test_descriptor_model_learns_thin_from_wide_and_round_trips(tmp_path):
    images, labels = toy_set()
    model = DescriptorNet(2, seed=0).fit_scaler(images)
    history = train(model, images, labels, None, None, TrainConfig(batch_size=8, learning_rate=0.05, epochs=40,
                                                                     dropout=0.0, trainable="all"), progress=False)
    assert history.fast_path and history.train_acc[-1] == 1.0
    path = save_model(tmp_path / "d.pt", model, ["thin", "wide"], {"thin": ["a"], "wide": ["b"]}, {"size": 227})
    saved = load_model(path)
    np.testing.assert_allclose(predict_proba(saved.model, images), predict_proba(model, images), atol=1e-6)
    payload = torch.load(path, weights_only=True)
    payload["descriptors"] = list(DESCRIPTORS)[::-1]
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="descriptors must be"):
        load_model(tmp_path / "bad.pt")


def test_the_descriptor_models_head_approximates_a_gaussian_kernel():
    # feature dot products ~ exp(-|z - z'|^2 / n): the kernel logistic regression it stands for
    z = torch.randn(60, len(DESCRIPTORS), generator=torch.Generator().manual_seed(1)) * 0.8
    phi = DescriptorNet(2, seed=0).kernel_features(z)
    approx, exact = phi @ phi.T, torch.exp(-torch.cdist(z, z) ** 2 / len(DESCRIPTORS))
    assert phi.shape == (60, KERNEL_FEATURES)
    assert (approx - exact).abs().mean() < 0.02 and (approx - exact).abs().max() < 0.1
    assert exact.min() < 0.2                                       # the pairs span the kernel's range
    other = DescriptorNet(2, seed=1).kernel_features(z)
    assert not torch.allclose(phi, other)                          # the seed draws the features


@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan"), True, "0.1"])
def test_a_training_configuration_refuses_a_bad_weight_decay(bad):
    with pytest.raises(ValueError, match="weight_decay"):
        TrainConfig(weight_decay=bad)


def test_the_weight_decay_reaches_the_optimiser_and_the_profile_sets_the_descriptor_models_training():
    images, labels = toy_set()
    norms = {}
    for decay in (0.0, 0.5):
        model = DescriptorNet(2, seed=0).fit_scaler(images)
        train(model, images, labels, None, None, TrainConfig(batch_size=8, learning_rate=0.05, epochs=20, dropout=0.0,
                                                            trainable="all", weight_decay=decay), progress=False)
        norms[decay] = model.linear.weight.norm().item()
    assert norms[0.5] < 0.5 * norms[0.0]
    tc = ClassificationConfig(learner="descriptors", descriptor_epochs=7, descriptor_learning_rate=0.02,
                              descriptor_weight_decay=0.0).train_config()
    assert (tc.epochs, tc.learning_rate, tc.weight_decay, tc.dropout) == (7, 0.02, 0.0, 0.0)
    default = ClassificationConfig(learner="descriptors").train_config()
    assert (default.epochs, default.learning_rate, default.weight_decay) == (80, 0.01, 1e-3)    # the README's


@pytest.mark.parametrize("version", [1, DESCRIPTOR_VERSION + 1, "2", 2.5])
def test_a_descriptor_model_is_used_only_with_the_descriptors_it_was_trained_on(tmp_path, version):
    model = DescriptorNet(2, seed=0).fit_scaler(toy_set()[0])
    path = save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227})
    payload = torch.load(path, weights_only=True)
    assert payload["descriptor_version"] == DESCRIPTOR_VERSION
    payload["descriptor_version"] = version
    torch.save(payload, tmp_path / "other.pt")
    with pytest.raises(WeightsError, match="descriptor_version must be .*retrain"):
        load_model(tmp_path / "other.pt")


@pytest.mark.parametrize("version", [2, None])
def test_a_descriptor_model_of_the_eleven_descriptors_before_the_cloud_asks_to_be_retrained(tmp_path, version):
    model = DescriptorNet(2, seed=0).fit_scaler(toy_set()[0])
    payload = torch.load(save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227}), weights_only=True)
    payload["descriptors"] = list(DESCRIPTORS[:11])
    payload["state_dict"] = {**payload["state_dict"], "linear.weight": torch.zeros(2, 11),
                             "centre": torch.zeros(11), "scale": torch.ones(11)}
    if version is None:
        del payload["descriptor_version"]
    else:
        payload["descriptor_version"] = version
    torch.save(payload, tmp_path / "old.pt")
    with pytest.raises(WeightsError, match="retrain the model"):
        load_model(tmp_path / "old.pt")


def test_a_descriptor_model_of_the_linear_head_before_the_kernel_asks_to_be_retrained(tmp_path):
    model = DescriptorNet(2, seed=0).fit_scaler(toy_set()[0])
    payload = torch.load(save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227}), weights_only=True)
    state = {k: v for k, v in payload["state_dict"].items() if k not in ("frequencies", "phases")}
    payload["state_dict"] = {**state, "linear.weight": torch.zeros(2, len(DESCRIPTORS))}   # version 4's layout
    payload["descriptor_version"] = 4
    torch.save(payload, tmp_path / "v4.pt")
    with pytest.raises(WeightsError, match=f"descriptor_version must be {DESCRIPTOR_VERSION}.*lays out the model.*retrain"):
        load_model(tmp_path / "v4.pt")
    payload["descriptor_version"] = DESCRIPTOR_VERSION          # relabelled, the layout still tells
    torch.save(payload, tmp_path / "relabelled.pt")
    with pytest.raises(WeightsError):
        load_model(tmp_path / "relabelled.pt")


def test_a_descriptor_model_file_from_before_the_version_loads_with_a_warning(tmp_path, caplog):
    images = toy_set()[0]
    model = DescriptorNet(2, seed=0).fit_scaler(images)
    payload = torch.load(save_model(tmp_path / "d.pt", model, ["thin", "wide"], {}, {"size": 227}), weights_only=True)
    del payload["descriptor_version"]
    torch.save(payload, tmp_path / "old.pt")
    with caplog.at_level("WARNING", logger="handoverlib.classification.descriptors"):
        saved = load_model(tmp_path / "old.pt")
    assert "records no descriptor_version" in caplog.text
    np.testing.assert_allclose(predict_proba(saved.model, images), predict_proba(model, images), atol=1e-6)


def test_the_descriptor_models_scaler_fitted_to_cached_descriptors_is_the_one_of_the_images():
    images = toy_set()[0]
    from_images = DescriptorNet(2, seed=0).fit_scaler(images)
    from_cache = DescriptorNet(2, seed=0).fit_scaler_to(from_images.descriptors(images))
    torch.testing.assert_close(from_images.centre, from_cache.centre)
    torch.testing.assert_close(from_images.scale, from_cache.scale)
    with pytest.raises(ValueError, match="shape"):
        DescriptorNet(2).fit_scaler_to(torch.zeros(5, 3))
