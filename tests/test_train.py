"""Training loop: the cached-feature fast path equals the plain path, seeds, checkpoints, model files."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from handoverlib.classification.constants import CONV_LAYERS
from handoverlib.classification.alexnet import AlexNet, set_trainable
from handoverlib.classification.devices import bfloat16_is_faster, resolve_autocast, resolve_device
from handoverlib.classification.inference import NetworkInputs, extract_features, network_inputs, predict, predict_proba
from handoverlib.classification.model_files import load_model, save_model
from handoverlib.classification.training import History, TrainConfig, train
from handoverlib.errors import DatasetError, WeightsError

FAST = dict(batch_size=2, learning_rate=1e-3, epochs=1, eval_batch_size=2)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def cfg(**changes) -> TrainConfig:
    """Small, fast settings with ``changes``."""
    return TrainConfig(**{**FAST, **changes})


def tiny(seed: int = 0) -> AlexNet:
    """Full conv part (227x227 input, real grouping) with narrow fc layers, to train in seconds."""
    return AlexNet(2, fc_sizes=(32, 16, 8), seed=seed)


@pytest.fixture(scope="module")
def data():
    """6 training and 2 validation images; class 1 is a bright square on a dark one."""
    rng = np.random.default_rng(7)

    def make(n):
        labels = np.arange(n) % 2
        images = rng.integers(0, 60, (n, 227, 227, 3), dtype=np.uint8)
        images[labels == 1, 60:160, 60:160] += 180
        return images, labels

    return (*make(6), *make(2))


def weights(model: AlexNet) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in model.state_dict().items()}


def test_fast_path_equals_plain_path(data):
    fast_model, plain_model = tiny(), tiny()
    fast = train(fast_model, *data, cfg(epochs=2), progress=False)
    plain = train(plain_model, *data, cfg(epochs=2, cache_features=False), progress=False)
    assert fast.fast_path and not plain.fast_path
    np.testing.assert_allclose(fast.train_loss, plain.train_loss, rtol=1e-4)
    np.testing.assert_allclose(fast.val_loss, plain.val_loss, rtol=1e-4)
    assert fast.train_acc == plain.train_acc and fast.val_acc == plain.val_acc
    a, b = weights(fast_model), weights(plain_model)
    for key in a:
        torch.testing.assert_close(a[key], b[key], rtol=1e-4, atol=1e-6)
    start = weights(tiny())
    assert not torch.equal(a["fc6.weight"], start["fc6.weight"])      # it did train
    assert torch.equal(a["conv1.weight"], start["conv1.weight"])       # conv layers frozen


def test_dropout_applies_on_the_fast_path(data):
    with_dropout, without = tiny(), tiny()
    h1 = train(with_dropout, *data, cfg(), progress=False)
    h2 = train(without, *data, cfg(dropout=0.0), progress=False)
    assert h1.fast_path and h2.fast_path
    assert not torch.equal(with_dropout.fc6.weight, without.fc6.weight)
    assert with_dropout.drop6.p == 0.5 and without.drop7.p == 0.0


def test_seeded_runs_repeat_and_leave_the_global_rng_alone(data):
    state = torch.get_rng_state()
    a, b, c = tiny(), tiny(), tiny()
    ha = train(a, *data, cfg(seed=3), progress=False)
    hb = train(b, *data, cfg(seed=3), progress=False)
    train(c, *data, cfg(seed=4), progress=False)
    assert torch.equal(torch.get_rng_state(), state)
    assert ha.train_loss == hb.train_loss and torch.equal(a.fc6.weight, b.fc6.weight)
    assert not torch.equal(a.fc6.weight, c.fc6.weight)


def test_history_and_learning(data):
    model = tiny()
    with torch.random.fork_rng(devices=[]):        # discriminative conv features (torch's default init)
        torch.manual_seed(0)
        for name in CONV_LAYERS:
            model.layer(name).reset_parameters()
    images, labels, val_images, val_labels = data
    history = train(model, images, labels, val_images, val_labels,
                    cfg(epochs=6, dropout=0.0), test_images=val_images[:1],
                    test_labels=val_labels[:1], progress=False)
    assert len(history.train_loss) == len(history.val_acc) == len(history.test_acc) == 6
    assert history.train_loss[-1] < history.train_loss[0]
    assert history.val_acc[-1] == 1.0
    frame = history.to_frame()
    assert list(frame.index) == [1, 2, 3, 4, 5, 6]
    assert {"train_loss", "val_acc", "test_acc", "epoch_seconds"} <= set(frame.columns)
    assert not model.training


def test_augment_fn_turns_fast_path_off_and_gets_a_seeded_rng(data):
    calls = []

    def augment(batch, rng):
        calls.append((batch.shape, float(rng.random())))
        return batch[:, :, ::-1].copy()

    history = train(tiny(), *data, cfg(), augment_fn=augment, progress=False)
    again = []
    train(tiny(), *data, cfg(), augment_fn=lambda b, r: (again.append(float(r.random())), b)[1],
          progress=False)
    assert not history.fast_path
    assert [shape for shape, _ in calls] == [(2, 227, 227, 3)] * 3
    assert [draw for _, draw in calls] == again


def test_all_layers_trainable_moves_the_conv_weights(data):
    model = tiny()
    before = model.conv1.weight.detach().clone()
    history = train(model, *data, cfg(trainable="all"), progress=False)
    assert not history.fast_path
    assert not torch.equal(model.conv1.weight, before)


def test_drop_last_skips_the_incomplete_batch(data):
    images, labels, *_ = data
    calls = []
    train(tiny(), images[:5], labels[:5], None, None, cfg(drop_last=True),
          augment_fn=lambda b, r: (calls.append(len(b)), b)[1], progress=False)
    assert calls == [2, 2]


def test_bad_sets_are_dataset_errors(data):
    images, labels, val_images, val_labels = data
    with pytest.raises(DatasetError, match="6 images but 5 labels"):
        train(tiny(), images, labels[:-1], val_images, val_labels, cfg(), progress=False)
    with pytest.raises(DatasetError, match="labels"):
        train(tiny(), images, labels + 1, val_images, val_labels, cfg(), progress=False)
    with pytest.raises(DatasetError, match="no images"):
        train(tiny(), images[:0], labels[:0], val_images, val_labels, cfg(), progress=False)


def test_config_is_frozen_and_checked():
    config = TrainConfig()
    assert (config.batch_size, config.learning_rate, config.epochs, config.dropout) == (128, 1e-4, 20, 0.5)
    assert config.trainable == ("fc6", "fc7", "fc8", "head")
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.epochs = 3
    with pytest.raises(ValueError):
        TrainConfig(autocast="half")
    with pytest.raises(ValueError):
        TrainConfig(dropout=1.0)
    assert TrainConfig(trainable=["fc8", "head"]).trainable == ("fc8", "head")


# ---------------------------------------------------------------------------------- checkpoints

def test_checkpoint_resume_matches_an_uninterrupted_run(data, tmp_path):
    whole = tiny()
    h_whole = train(whole, *data, cfg(epochs=2), progress=False)
    part = tiny()
    train(part, *data, cfg(epochs=1, checkpoint_dir=tmp_path), progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.pt"]          # no temp files left
    resumed = tiny(seed=99)                                                         # weights come from the file
    h_resumed = train(resumed, *data, cfg(epochs=2, checkpoint_dir=tmp_path), progress=False)
    assert len(h_resumed.train_loss) == 2
    np.testing.assert_allclose(h_resumed.train_loss, h_whole.train_loss, rtol=1e-5)
    torch.testing.assert_close(resumed.fc6.weight, whole.fc6.weight)
    done = train(tiny(), *data, cfg(epochs=2, checkpoint_dir=tmp_path), progress=False)
    assert done.train_loss == h_resumed.train_loss                                  # nothing left to do


def test_checkpoint_of_other_settings_is_refused(data, tmp_path):
    train(tiny(), *data, cfg(checkpoint_dir=tmp_path), progress=False)
    with pytest.raises(WeightsError, match="other settings"):
        train(tiny(), *data, cfg(learning_rate=0.5, checkpoint_dir=tmp_path), progress=False)


# ----------------------------------------------------------------------------- prediction, files

def test_predict_proba_and_predict(data):
    model = tiny()
    images = data[0][:4]
    model.train()
    proba = predict_proba(model, images, batch_size=2)
    assert proba.shape == (4, 2) and proba.dtype == np.float32
    np.testing.assert_allclose(proba.sum(axis=1), 1.0, rtol=1e-6)
    np.testing.assert_array_equal(predict(model, images, batch_size=2), proba.argmax(axis=1))
    np.testing.assert_allclose(predict_proba(model, images, batch_size=4), proba, rtol=1e-5, atol=1e-7)
    assert model.training                                                           # mode restored
    assert extract_features(model, images, batch_size=2).shape == (4, 9216)


def test_save_and_load_model_round_trip(data, tmp_path):
    model = tiny(seed=5)
    path = save_model(tmp_path / "model.pt", model, ["A", "B"], {"A": ["hammer", "knife"], "B": ["cup"]},
                      {"mean": [104.0, 116.7, 122.7], "channels": "depth,green,red", "size": 227})
    saved = load_model(path)
    assert saved.classes == ["A", "B"] and saved.class_objects == {"A": ["hammer", "knife"], "B": ["cup"]}
    assert saved.preprocessing["size"] == 227 and saved.preprocessing["channels"] == "depth,green,red"
    np.testing.assert_allclose(predict_proba(saved.model, data[0][:3]), predict_proba(model, data[0][:3]), rtol=1e-6)
    assert saved.model.fc_sizes == (32, 16, 8) and saved.model.pretrained


def test_model_files_are_checked(tmp_path):
    with pytest.raises(ValueError, match="class names"):
        save_model(tmp_path / "m.pt", tiny(), ["A"], {}, {})
    with pytest.raises(ValueError, match="preprocessing"):
        save_model(tmp_path / "m.pt", tiny(), ["A", "B"], {}, {"fn": print})
    torch.save({"conv1.weight": torch.zeros(1)}, tmp_path / "state.pt")
    with pytest.raises(WeightsError, match="not a handoverlib model"):
        load_model(tmp_path / "state.pt")
    with pytest.raises(WeightsError):
        load_model(tmp_path / "missing.pt")


# -------------------------------------------------------------------------------- devices, autocast

def test_autocast_rule(monkeypatch):
    cpu = torch.device("cpu")
    monkeypatch.setattr("handoverlib.classification.devices.cpu_flags", lambda: frozenset({"avx512f", "amx_bf16"}))
    monkeypatch.setattr(torch.backends.mkldnn, "is_available", lambda: True)
    assert bfloat16_is_faster(cpu) and resolve_autocast("auto", cpu) is torch.bfloat16
    assert resolve_autocast("auto", cpu, full_network=False) is None
    assert resolve_autocast("off", cpu) is None and resolve_autocast("bfloat16", cpu) is torch.bfloat16
    monkeypatch.setattr("handoverlib.classification.devices.cpu_flags", lambda: frozenset({"avx512f", "avx512_bf16"}))
    assert not bfloat16_is_faster(cpu)
    assert resolve_device("cpu").type == "cpu"
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")


def test_bfloat16_training_runs_close_to_float32(data):
    f32, bf16 = tiny(), tiny()
    set_trainable(f32, "all")
    h32 = train(f32, *data, cfg(cache_features=False), progress=False)
    h16 = train(bf16, *data, cfg(cache_features=False, autocast="bfloat16"), progress=False)
    assert h16.autocast == "bfloat16" and h32.autocast == "off"
    np.testing.assert_allclose(h16.train_loss, h32.train_loss, rtol=0.05)
    assert isinstance(h16, History)


def test_precomputed_inputs_give_the_fast_path_result(data):
    images, labels, val_images, val_labels = data
    a, b = tiny(), tiny()
    h_images = train(a, images, labels, val_images, val_labels, cfg(), progress=False)
    set_trainable(b)                                            # the thesis's layers: conv frozen
    made = network_inputs(b, images, batch_size=2), network_inputs(b, val_images, batch_size=2)
    assert all(m.is_features and m.data.shape == (len(m), 9216) for m in made)
    torch.testing.assert_close(made[1].data, extract_features(b, val_images, batch_size=2))
    h_feats = train(b, made[0], labels, made[1], val_labels, cfg(), progress=False)
    assert h_feats.fast_path and h_feats.val_acc == h_images.val_acc
    np.testing.assert_allclose(h_feats.train_loss, h_images.train_loss, rtol=1e-5)
    np.testing.assert_allclose(predict_proba(b, made[1], 2), predict_proba(a, val_images, 2), rtol=1e-5)
    np.testing.assert_allclose(predict_proba(b, made[0][[4, 1]], 2), predict_proba(b, images[[4, 1]], 2), rtol=1e-5)
    with pytest.raises(DatasetError, match="feature rows"):
        train(tiny(), made[0], labels[:-1], None, None, cfg(), progress=False)
    with pytest.raises(ValueError, match="frozen"):
        train(tiny(), made[0], labels, None, None, cfg(trainable="all"), progress=False)
    with pytest.raises(ValueError, match="augment_fn"):
        train(tiny(), made[0], labels, None, None, cfg(), augment_fn=lambda b_, r: b_, progress=False)


def test_network_inputs_are_the_images_when_the_conv_layers_train(data):
    images, labels, val_images, val_labels = data
    model = tiny()
    set_trainable(model, "all")
    made = network_inputs(model, images)
    assert made.kind == "images" and not made.is_features and made.data is images and made.seconds == 0
    assert network_inputs(tiny(), images, cache=False).kind == "images"
    assert len(made[1:3]) == 2 and made[np.array([0, 2])].data.shape == (2, 227, 227, 3)
    a, b = tiny(), tiny()
    h_array = train(a, images, labels, val_images, val_labels, cfg(trainable="all"), progress=False)
    h_inputs = train(b, NetworkInputs.of_images(images), labels, network_inputs(b, val_images, cache=False),
                     val_labels, cfg(trainable="all"), progress=False)
    assert not h_inputs.fast_path and h_inputs.train_loss == h_array.train_loss
    assert h_inputs.val_loss == h_array.val_loss
