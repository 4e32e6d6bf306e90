"""AlexNet: architecture, parameter count, weight files (npy with a restricted unpickler, state dicts)."""
from __future__ import annotations

import logging
import os
import pickle

import numpy as np
import pytest
import torch

from handoverlib.classification.constants import BVLC_MEAN_BGR, LAYERS, THESIS_TRAINABLE
from handoverlib.classification.alexnet import (AlexNet, build_alexnet, count_parameters, features_frozen,
                                                images_to_tensor, set_trainable)
from handoverlib.classification.weights import load_weights, read_npy_weights
from handoverlib.errors import HandoverError, WeightsError

# conv1..conv5, fc6, fc7, fc8 of bvlc_alexnet, computed layer by layer:
# 34,944 + 307,456 + 885,120 + 663,936 + 442,624 + 37,752,832 + 16,781,312 + 4,097,000
ORIGINAL_PARAMETERS = 60_965_224


pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def net() -> AlexNet:
    return AlexNet(2, seed=0)


def small(n_classes: int = 2, seed: int = 0) -> AlexNet:
    return AlexNet(n_classes, fc_sizes=(16, 12, 10), seed=seed)


def test_output_shape_and_feature_size(net):
    x = torch.zeros(2, 3, 227, 227)
    with torch.no_grad():
        assert net.forward_features(x).shape == (2, 9216)
        assert net(x).shape == (2, 2)


def test_parameter_count_is_the_original_plus_the_head(net):
    head = 1000 * 2 + 2
    assert count_parameters(net) == ORIGINAL_PARAMETERS + head
    assert abs(count_parameters(net) - (61.0e6 + head)) / (61.0e6 + head) < 0.01
    assert count_parameters(AlexNet(5)) == ORIGINAL_PARAMETERS + 1000 * 5 + 5


def test_layers_are_named_and_grouped_like_caffe(net):
    assert [name for name, _ in net.named_children() if name in LAYERS] == list(LAYERS)
    assert [net.layer(n).groups for n in ("conv1", "conv2", "conv3", "conv4", "conv5")] == [1, 2, 1, 2, 2]
    assert net.conv2.weight.shape == (256, 48, 5, 5)
    assert net.conv4.weight.shape == (384, 192, 3, 3)
    assert net.conv5.weight.shape == (256, 192, 3, 3)
    assert (net.norm.size, net.norm.alpha, net.norm.beta, net.norm.k) == (5, 1e-4, 0.75, 1.0)
    assert net.drop6.p == net.drop7.p == 0.5
    assert net.head.in_features == 1000
    with pytest.raises(ValueError):
        net.layer("fc9")


def test_relu_between_fc8_and_head():
    model = small()
    model.eval()
    feats = torch.randn(4, 9216)
    with torch.no_grad():
        fc8 = model.fc8(torch.relu(model.fc7(torch.relu(model.fc6(feats)))))
        expected = model.head(torch.relu(fc8))
        assert torch.allclose(model.forward_head(feats), expected)
        assert not torch.allclose(model.head(fc8), expected)      # the ReLU matters for this input


def test_seeded_initialisation_is_reproducible():
    a, b, c = small(seed=1), small(seed=1), small(seed=2)
    assert torch.equal(a.conv1.weight, b.conv1.weight) and torch.equal(a.head.weight, b.head.weight)
    assert not torch.equal(a.conv1.weight, c.conv1.weight)
    assert a.conv2.bias.detach()[0].item() == 1.0 and a.conv1.bias.detach()[0].item() == 0.0


def test_images_to_tensor_keeps_channel_positions_and_subtracts_the_bgr_mean():
    image = np.zeros((1, 227, 227, 3), np.uint8)
    image[..., 0], image[..., 1], image[..., 2] = 200, 100, 50        # depth, green, red
    x = images_to_tensor(image)
    assert x.shape == (1, 3, 227, 227) and x.dtype == torch.float32
    assert torch.allclose(x[0, :, 5, 7], torch.tensor([200 - BVLC_MEAN_BGR[0], 100 - BVLC_MEAN_BGR[1],
                                                       50 - BVLC_MEAN_BGR[2]]))
    assert torch.equal(images_to_tensor(image[0], mean=None)[0, :, 0, 0], torch.tensor([200.0, 100.0, 50.0]))
    with pytest.raises(ValueError):
        images_to_tensor(np.zeros((2, 227, 227), np.uint8))


def test_set_trainable_thesis_layers_and_all():
    model = small()
    names = set_trainable(model, THESIS_TRAINABLE)
    assert names == ["fc6.weight", "fc6.bias", "fc7.weight", "fc7.bias", "fc8.weight", "fc8.bias",
                     "head.weight", "head.bias"]
    assert features_frozen(model)
    assert len(set_trainable(model, "all")) == 2 * len(LAYERS)
    assert not features_frozen(model)
    assert set_trainable(model, "head") == ["head.weight", "head.bias"]
    with pytest.raises(ValueError):
        set_trainable(model, ("fc6", "pool5"))


# ------------------------------------------------------------------------------ weight files

def tf_layout(model: AlexNet) -> dict[str, list[np.ndarray]]:
    """The model's weights written the way the guerzhoy/kratzert bvlc_alexnet.npy stores them."""
    layers = {}
    for name in LAYERS[:-1]:
        w = getattr(model, name).weight.detach().numpy()
        if w.ndim == 4:
            w = w.transpose(2, 3, 1, 0)                               # (out, in, kh, kw) -> (kh, kw, in, out)
        elif name == "fc6":
            w = w.reshape(-1, 256, 6, 6).transpose(2, 3, 1, 0).reshape(9216, -1)   # (h, w, c) rows
        else:
            w = w.T
        layers[name] = [w.copy(), getattr(model, name).bias.detach().numpy().copy()]
    return layers


def save_npy(path, layers) -> None:
    np.save(path, layers, allow_pickle=True)


def test_npy_round_trip_in_tf_layout_gives_the_same_outputs(tmp_path):
    source, target = small(seed=3), small(seed=4)
    save_npy(tmp_path / "w.npy", tf_layout(source))
    assert not target.pretrained
    loaded = load_weights(target, tmp_path / "w.npy")
    assert loaded == list(LAYERS[:-1])
    assert target.pretrained and target.weights_source.endswith("w.npy")
    for name in LAYERS[:-1]:
        assert torch.equal(getattr(source, name).weight, getattr(target, name).weight), name
    assert not torch.equal(source.head.weight, target.head.weight)     # the head is never loaded from .npy
    x = torch.randn(2, 3, 227, 227)
    source.eval(), target.eval()
    with torch.no_grad():
        assert torch.allclose(source.forward_features(x), target.forward_features(x), atol=1e-5)


def test_fc6_rows_are_reordered_from_tf_flattening(tmp_path):
    """A pool5 feature at (channel c, row h, column w) must meet the same fc6 weight after loading."""
    model = small(seed=0)
    layers = tf_layout(small(seed=0))
    w = np.zeros((9216, 16), np.float32)
    c, h, col = 7, 2, 5
    w[(h * 6 + col) * 256 + c, 3] = 1.0                              # TF row index of (h, w, c)
    layers["fc6"][0] = w
    save_npy(tmp_path / "w.npy", layers)
    load_weights(model, tmp_path / "w.npy")
    assert model.fc6.weight[3, c * 36 + h * 6 + col] == 1.0          # torch's (c, h, w) flattening
    assert model.fc6.weight.detach().abs().sum().item() == 1.0


def test_caffe_layout_and_py2_style_bytes_keys(tmp_path):
    source, target = small(seed=5), small(seed=6)
    layers = {name.encode(): [source.layer(name).weight.detach().numpy(), source.layer(name).bias.detach().numpy()]
              for name in ("conv1", "fc7")}
    save_npy(tmp_path / "w.npy", layers)
    assert load_weights(target, tmp_path / "w.npy", layout="caffe") == ["conv1", "fc7"]
    assert torch.equal(target.conv1.weight, source.conv1.weight) and torch.equal(target.fc7.weight, source.fc7.weight)


def test_wrong_shape_names_layer_and_both_shapes(tmp_path):
    layers = tf_layout(small())
    layers["conv2"][0] = np.zeros((5, 5, 48, 128), np.float32)
    save_npy(tmp_path / "w.npy", layers)
    with pytest.raises(WeightsError, match=r"conv2.*\(128, 48, 5, 5\).*\(256, 48, 5, 5\)"):
        load_weights(small(), tmp_path / "w.npy")


def test_unknown_layer_is_an_error_and_head_entry_is_ignored(tmp_path, caplog):
    layers = tf_layout(small())
    layers["fc9"] = [np.zeros((10, 2), np.float32), np.zeros(2, np.float32)]
    save_npy(tmp_path / "bad.npy", layers)
    with pytest.raises(WeightsError, match="fc9"):
        load_weights(small(), tmp_path / "bad.npy")
    del layers["fc9"]
    layers["head"] = [np.zeros((10, 2), np.float32), np.zeros(2, np.float32)]
    save_npy(tmp_path / "head.npy", layers)
    model = small(seed=9)
    before = model.head.weight.clone()
    with caplog.at_level(logging.WARNING):
        assert "head" not in load_weights(model, tmp_path / "head.npy")
    assert torch.equal(model.head.weight, before) and "head" in caplog.text


class _Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _npy_with_pickle(path, obj) -> None:
    """An .npy file whose object payload is an arbitrary pickle (what np.save would write for it)."""
    with open(path, "wb") as fp:
        np.lib.format.write_array_header_1_0(fp, {"descr": "|O", "fortran_order": False, "shape": ()})
        pickle.dump(obj, fp, protocol=3)


def test_malicious_npy_is_refused_and_never_executed(tmp_path):
    marker = tmp_path / "pwned"
    _npy_with_pickle(tmp_path / "evil.npy", {"conv1": _Exploit(marker)})
    with pytest.raises(WeightsError, match="os.system|posix.system"):
        load_weights(small(), tmp_path / "evil.npy")
    assert not marker.exists()
    with pytest.raises(WeightsError):
        read_npy_weights(tmp_path / "evil.npy")
    assert not marker.exists()
    # the same file through numpy's own loader really would execute: the test's exploit is live
    try:
        np.load(tmp_path / "evil.npy", allow_pickle=True)
    except Exception:  # noqa: BLE001 - whatever numpy makes of os.system's return value
        pass
    assert marker.exists()


def test_not_a_dict_or_not_weights(tmp_path):
    np.save(tmp_path / "plain.npy", np.zeros(3))
    with pytest.raises(WeightsError, match="dict"):
        load_weights(small(), tmp_path / "plain.npy")
    (tmp_path / "junk.bin").write_bytes(b"hello world")
    with pytest.raises(WeightsError):
        load_weights(small(), tmp_path / "junk.bin")
    with pytest.raises(WeightsError, match="does not exist"):
        load_weights(small(), tmp_path / "missing.npy")
    assert issubclass(WeightsError, HandoverError)


def test_torch_state_dict_round_trip_including_head(tmp_path):
    source, target = small(seed=7), small(seed=8)
    torch.save(source.state_dict(), tmp_path / "w.pt")
    assert load_weights(target, tmp_path / "w.pt") == list(LAYERS)
    assert all(torch.equal(a, b) for a, b in zip(source.state_dict().values(), target.state_dict().values()))


def test_torch_file_with_code_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    torch.save({"conv1.weight": _Exploit(marker)}, tmp_path / "evil.pt")
    with pytest.raises(WeightsError):
        load_weights(small(), tmp_path / "evil.pt")
    assert not marker.exists()


def test_torch_state_dict_wrong_shape_and_unknown_key(tmp_path):
    state = small().state_dict()
    state["fc7.weight"] = torch.zeros(12, 15)
    torch.save(state, tmp_path / "shape.pt")
    with pytest.raises(WeightsError, match=r"fc7.*\(12, 15\).*\(12, 16\)"):
        load_weights(small(), tmp_path / "shape.pt")
    torch.save({"fc10.weight": torch.zeros(1)}, tmp_path / "key.pt")
    with pytest.raises(WeightsError, match="fc10"):
        load_weights(small(), tmp_path / "key.pt")


def test_build_without_weights_warns_training_from_scratch(tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        model = build_alexnet(2, fc_sizes=(16, 12, 10))
    assert not model.pretrained and "from scratch" in caplog.text
    assert features_frozen(model)
    torch.save(model.state_dict(), tmp_path / "w.pt")
    assert build_alexnet(2, tmp_path / "w.pt", fc_sizes=(16, 12, 10)).pretrained


def test_numpy1_era_protocol2_pickle_loads(tmp_path):
    """bvlc_alexnet.npy was written by Python 2 / numpy 1: protocol 2, ``numpy.core.multiarray`` globals."""
    source, target = small(seed=10), small(seed=11)
    layers = {"conv1": [source.conv1.weight.detach().numpy().transpose(2, 3, 1, 0).copy(),
                        source.conv1.bias.detach().numpy().copy()]}
    payload = pickle.dumps(np.array(layers, dtype=object), protocol=2)
    payload = payload.replace(b"numpy._core.multiarray", b"numpy.core.multiarray")
    assert b"numpy.core.multiarray\n_reconstruct" in payload
    with open(tmp_path / "old.npy", "wb") as fp:
        np.lib.format.write_array_header_1_0(fp, {"descr": "|O", "fortran_order": False, "shape": ()})
        fp.write(payload)
    assert load_weights(target, tmp_path / "old.npy") == ["conv1"]
    assert torch.equal(target.conv1.weight, source.conv1.weight)
