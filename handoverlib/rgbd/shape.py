"""Shape descriptors of the object in a prepared RG-D image (:func:`shape_descriptors`): its
silhouette, its height profile and those of its fragment cloud (:mod:`handoverlib.rgbd.mask`).

Units: px of the prepared image and grey levels of its depth channel.
"""
from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np
import pandas as pd

from handoverlib.rgbd.mask import (
    CLOUD_GAP_PX,
    MaskConfig,
    backgrounds,
    candidate_pixels,
    central_region,
    cloud_candidates,
    cloud_of,
    colour_difference,
    colour_noise,
)

DESCRIPTORS = ("area", "length", "width", "elongation", "solidity", "rect_fill", "width_ratio", "holes",
               "height_mean", "height_max", "contrast", "cloud_area", "cloud_elongation", "cloud_solidity",
               "cloud_contrast", "cloud_coverage")


COVERAGE_SIGMAS = 3.0
"""How far from the local background (in robust standard deviations of the image's colour noise,
:func:`colour_noise`) a pixel of the fragment cloud must be to count as covered in
``cloud_coverage`` (:func:`shape_descriptors`); at least :data:`COVERAGE_MIN_LEVELS`. The 3 of
the mask's depth test (:class:`MaskConfig` ``noise_sigmas``)."""

COVERAGE_MIN_LEVELS = 6.0
"""The least colour difference (grey levels) that counts as covered in ``cloud_coverage``, however
clean the image (JPEG's own error is a few levels)."""


DESCRIPTOR_VERSION = 7
"""The version of how :func:`shape_descriptors` computes :data:`DESCRIPTORS` and how
:class:`DescriptorNet` models them, recorded in a descriptor model's file: a model is only used
with the computation it was trained on. Raise it whenever a change to :func:`object_mask`,
:func:`fragment_cloud`, :func:`faint_lines`, their constants or :func:`shape_descriptors` changes
a value, or the model's layout changes. A model file that records no version is read as
version 1, with a warning. What each version changed is listed in the changelog
(``docs/changelog.md``).
"""


class _Outline(NamedTuple):
    """What :func:`_outline` measures of a set of pixels (px)."""

    area: float
    length: float
    width: float
    solidity: float
    direction_deg: float


def _outline(xs: np.ndarray, ys: np.ndarray) -> _Outline:
    """Of the pixels (``xs``, ``ys``): their number, the long and short sides of their
    minimum-area rectangle (the short one at least 1 px), their number over their convex hull's
    area, and the direction of the long side (degrees, image axes)."""
    points = np.column_stack([xs, ys]).astype(np.float32)
    (_, _), (w, h), angle = cv2.minAreaRect(points)
    area = float(len(xs))
    return _Outline(area, float(max(w, h)), float(max(min(w, h), 1.0)),
                    area / max(cv2.contourArea(cv2.convexHull(points)), 1.0), float(angle if w >= h else angle + 90))


def shape_descriptors(image: np.ndarray) -> dict[str, float]:
    """The :data:`DESCRIPTORS` of the object in one prepared RG-D image (px, grey levels).

    ``area`` px; ``length``, ``width`` the sides of its minimum-area rectangle; ``elongation``
    their ratio; ``solidity`` area over its convex hull's; ``rect_fill`` area over the
    rectangle's; ``width_ratio`` the widest cross-section over the median one along the long
    axis (a head, a bowl, a neck); ``holes`` the share of its pixels whose depth is 0 (no
    reading; after a JPEG round trip an isolated dropout is not 0 but counts as a reading: see
    the module's notes);
    ``height_mean``, ``height_max`` how much nearer than the table it is (depth levels);
    ``contrast`` its mean colour difference from the background (glass is faint);
    ``cloud_area``, ``cloud_elongation``, ``cloud_solidity`` and ``cloud_contrast`` the same of
    its :func:`fragment_cloud` (a glass found in fragments); ``cloud_coverage`` the share of the
    cloud's pixels whose colour differs from the background by :data:`COVERAGE_SIGMAS` times the
    image's colour noise (at least :data:`COVERAGE_MIN_LEVELS`): an opaque object covers its
    cloud, however faint it is against its background (a black spatula on the dark mat), a glass
    shows the background through it and covers only its outline and glints. All 0 when no object
    is found.
    """
    background = backgrounds(image)
    candidate = candidate_pixels(image, background, MaskConfig())
    mask = central_region(candidate)
    ys, xs = np.nonzero(mask)
    if len(xs) < 5:
        return dict.fromkeys(DESCRIPTORS, 0.0)
    contrast = colour_difference(image, background)
    area, length, width, solidity, direction = _outline(xs, ys)
    axis = np.radians(direction)
    along = (xs - xs.mean()) * np.cos(axis) + (ys - ys.mean()) * np.sin(axis)
    bins = np.bincount(np.clip((along - along.min()).astype(int), 0, None))
    profile = bins[bins > 0]
    depth = image[..., 0].astype(np.float32)
    table = background[..., 0].astype(np.float32)
    inside = mask > 0
    read = inside & (depth > 0)
    height = (table - depth)[read] if read.any() else np.zeros(1, np.float32)
    cloud = cloud_of(mask, cloud_candidates(image, candidate), CLOUD_GAP_PX) > 0
    cloud_area, cloud_length, cloud_width, cloud_solidity, _ = _outline(*np.nonzero(cloud)[::-1])
    covered = contrast[cloud] > max(COVERAGE_MIN_LEVELS, COVERAGE_SIGMAS * colour_noise(image, background))
    return {"area": area, "length": length, "width": width, "elongation": length / width,
            "solidity": solidity, "rect_fill": area / max(length * width, 1.0),
            "width_ratio": float(profile.max() / max(np.median(profile), 1.0)),
            "holes": float(1 - read.sum() / inside.sum()), "height_mean": float(np.mean(height)),
            "height_max": float(np.percentile(height, 95)), "contrast": float(contrast[inside].mean()),
            "cloud_area": cloud_area, "cloud_elongation": cloud_length / cloud_width,
            "cloud_solidity": cloud_solidity, "cloud_contrast": float(contrast[cloud].mean()),
            "cloud_coverage": float(covered.mean())}


def descriptor_table(images: np.ndarray) -> pd.DataFrame:
    """:func:`shape_descriptors` of every image of a stack (N, 227, 227, 3): one row each."""
    return pd.DataFrame([shape_descriptors(image) for image in images], columns=list(DESCRIPTORS))


