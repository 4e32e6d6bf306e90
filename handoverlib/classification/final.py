"""The final model: one network trained on every balanced training image, saved with what it
needs to be used (its classes, their training objects, its preprocessing), and applied to image
files and prepared images.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from handoverlib.classification.config import ClassificationConfig
from handoverlib.classification.constants import BVLC_MEAN_BGR
from handoverlib.classification.experiments import ClassificationData, ExperimentInputs, experiment_inputs
from handoverlib.classification.inference import predict_proba
from handoverlib.classification.model_files import save_model
from handoverlib.classification.training import History, train
from handoverlib.errors import CaptureError, HandoverError
from handoverlib.imageio import read_image
from handoverlib.rgbd.capture import read_capture
from handoverlib.rgbd.locate import locate_in_capture
from handoverlib.rgbd.prepare import PREPARED_SIZE, capture_input, read_prepared
from handoverlib.study.layout import depth_of


def preprocessing_settings(config: ClassificationConfig) -> dict:
    """How an input image is made, stored with the model so a user's images get the same."""
    return {"size": PREPARED_SIZE, "channels": ["depth", "green", "red"], "channel_order": "OpenCV (B=depth, G, R)",
            "depth_normalisation": "max", "mean_bgr": list(BVLC_MEAN_BGR), "prepared_images_mirrored": True,
            "augmentation_copies": config.copies_per_photo, "jpeg_quality": int(max(config.jpeg_quality))}


def train_final(data: ClassificationData, config: ClassificationConfig, *, inputs: ExperimentInputs | None = None,
                progress: bool = True) -> tuple[torch.nn.Module, History]:
    """One network trained on every balanced training image (no validation fold): the model a
    user applies to new objects."""
    inputs = inputs or experiment_inputs(data, config, progress)
    model = inputs.fresh_network()
    history = train(model, inputs.train, data.labels(data.train.table), None, None, config.train_config(),
                    config.augment_fn(), progress=progress)
    return model, history


def save_trained(path: str | Path, model: torch.nn.Module, data: ClassificationData,
                 config: ClassificationConfig) -> Path:
    """Write the model, its classes with their training objects and its preprocessing."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return save_model(path, model, data.classes, data.class_objects, preprocessing_settings(config))


def read_input_image(path: str | Path, preprocessing: Mapping | None = None) -> np.ndarray:
    """A prepared RG-D image, or a raw registered capture (``.../registered/<n>.jpg`` with its
    depth at ``.../depth/<n>``) made into one as a model's ``preprocessing`` says
    (:func:`capture_input`; object found from depth). Default: 227 px, no JPEG round trip."""
    preprocessing = preprocessing or {}
    size = int(preprocessing.get("size", PREPARED_SIZE))
    path = Path(path)
    image = read_image(path)
    if image.shape[:2] == (size, size):
        return read_prepared(path, size=size)
    depth = depth_of(path)
    if not depth.is_file():
        raise CaptureError(f"{path}: neither a prepared {size}x{size} RG-D image nor a capture with its depth "
                           f"at {depth}")
    capture = read_capture(path, depth)
    return capture_input(capture, locate_in_capture(capture).centre, preprocessing)


def predict_files(saved, paths: Sequence[str | Path], batch_size: int = 32) -> pd.DataFrame:
    """Predicted class of every image file: path, class, the training objects of that class,
    probability. Unreadable files get a row with the error instead."""
    rows, images, index = [], [], []
    for p in paths:
        try:
            images.append(read_input_image(p, saved.preprocessing))
            index.append(len(rows))
            rows.append({"path": str(p)})
        except HandoverError as exc:
            rows.append({"path": str(p), "error": str(exc)})
    if images:
        proba = predict_proba(saved.model, np.stack(images), batch_size)
        for i, pr in zip(index, proba):
            c = saved.classes[int(pr.argmax())]
            rows[i].update({"class": c, "objects": ",".join(saved.class_objects.get(c, [])),
                            "probability": float(pr.max())})
    return pd.DataFrame(rows)


def evaluate_prepared(model: torch.nn.Module, classes: Sequence[str], table: pd.DataFrame,
                      images: np.ndarray) -> pd.DataFrame:
    """Predict prepared images with a trained network: ``table`` and ``images`` as
    :func:`~handoverlib.rgbd.prepare.read_prepared_folder` reads them (``labels.csv``: image,
    object, class); images of classes the network does not know are left out."""
    keep = table["class"].isin(classes).to_numpy()
    table = table[keep].reset_index(drop=True)
    proba = predict_proba(model, images[keep], 32)
    predicted = [classes[i] for i in proba.argmax(axis=1)]
    return table.assign(predicted=predicted, probability=proba.max(axis=1),
                        correct=table["class"].to_numpy() == np.array(predicted))
