"""The compact CNN: trained whole with on-the-fly augmentation, and its model files."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from handoverlib.classification.compact import CompactNet, augment_batch
from handoverlib.classification.inference import predict_proba
from handoverlib.classification.model_files import load_model, save_model
from handoverlib.classification.training import TrainConfig, train
from handoverlib.errors import WeightsError

from rgd_images import toy_set


def test_compact_network_trains_whole_with_augmentation_and_round_trips(tmp_path):
    images, labels = toy_set(16)
    model = CompactNet(2, widths=(8, 8, 8, 8), input_size=48, seed=0)
    before = [p.detach().clone() for p in model.parameters()]
    history = train(model, images, labels, images[:4], labels[:4],
                    TrainConfig(batch_size=8, learning_rate=0.01, epochs=2, dropout=0.1, trainable="all",
                                schedule="one-cycle"), augment_batch, progress=False)
    assert not history.fast_path and len(history.train_loss) == 2 and np.isfinite(history.val_loss).all()
    assert all(not torch.equal(a, b) for a, b in zip(before, model.parameters()))   # every layer learned
    path = save_model(tmp_path / "c.pt", model, ["thin", "wide"], {}, {"size": 227})
    np.testing.assert_allclose(predict_proba(load_model(path).model, images), predict_proba(model, images), atol=1e-5)
    payload = torch.load(path, weights_only=True)
    payload["widths"] = [8, "8"]
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="widths must be"):
        load_model(tmp_path / "bad.pt")
    payload["widths"] = [8, 8, 8, 16]
    torch.save(payload, tmp_path / "bad.pt")
    with pytest.raises(WeightsError, match="shape"):
        load_model(tmp_path / "bad.pt")


def test_augment_batch_keeps_depth_in_channel_zero_and_never_black_corners():
    images = np.empty((6, 227, 227, 3), np.uint8)
    images[..., 0], images[..., 1], images[..., 2] = 150, 220, 90      # depth, green, red
    out = augment_batch(images, np.random.default_rng(0))
    assert out.shape == images.shape and out.dtype == np.uint8
    assert out.min() > 30                                           # rotated corners reflected, not black
    depth = out[..., 0].reshape(6, -1).mean(axis=1)
    assert ((150 * 0.75 - 31 < depth) & (depth < 150 * 1.25 + 31)).all()
    assert len({tuple(np.round(o[..., 1:].reshape(-1, 2).mean(0), -1)) for o in out}) > 1
