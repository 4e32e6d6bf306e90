"""Small RG-D images the shape measures and the learners are tested on."""
from __future__ import annotations

import cv2
import numpy as np


def bar_image(length=120, width=14, angle=30.0, holes=False):
    image = np.empty((227, 227, 3), np.uint8)
    image[..., 0], image[..., 1:] = 150, 200                          # table depth level, white paper
    box = cv2.boxPoints(((113.0, 113.0), (length, width), angle)).astype(np.int32)
    cv2.fillConvexPoly(image, box, (140, 60, 60))                     # nearer and dark
    if holes:
        inside = np.zeros((227, 227), np.uint8)
        cv2.fillConvexPoly(inside, box, 1)
        image[(inside > 0) & (np.random.default_rng(0).random((227, 227)) < 0.3)] = 0
    return image


def toy_set(n=24):
    images = np.stack([bar_image(length=130 if i % 2 == 0 else 50, width=12 if i % 2 == 0 else 45,
                                  angle=15 * i) for i in range(n)])
    return images, np.arange(n) % 2
