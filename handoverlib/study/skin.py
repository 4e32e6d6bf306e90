"""Skin calibration per participant, instead of tuning the YCrCb range by hand.

The reference image says what the object looks like; whatever covers it in a frame (once the
frame's overall brightness is matched) is the hand holding it. The colours of those occluding
pixels, pooled over a giver's frames, give that giver's skin range: a robust centre (median) and
spread (median absolute deviation) in Cr and Cb, and a floor in Y.
"""
from __future__ import annotations

import numpy as np
import cv2

from handoverlib.frames.grasp import SkinRange

OCCLUSION_THRESHOLD = 45        # grey levels of difference (after gain) that mark an occluder


def occluder_pixels(observed: np.ndarray, reference: np.ndarray, mask: np.ndarray,
                    rng: np.random.Generator, max_pixels: int = 300, max_fraction: float = 0.6) -> np.ndarray:
    """YCrCb values (n, 3) of a sample of the pixels where ``observed`` departs from ``reference``.

    Both images are the object in reference pose (BGR); ``mask`` is the object's. The observed
    picture's brightness is matched to the reference's by the median ratio over the object.
    """
    # away from the outline, where the resampled edge mixes in the background; the pixels are
    # taken out first (a few percent of the image), then tested
    inner = np.flatnonzero(cv2.erode(mask, np.ones((9, 9), np.uint8)) > 0)     # of a bool array: 7x faster
    # pixels taken by index and tested channel by channel: 10x faster in NumPy than boolean
    # indexing of the (h, w, 3) images and reductions over their axis of 3
    observed = np.take(observed.reshape(-1, 3), inner, axis=0)
    seen = (observed[:, 0] | observed[:, 1] | observed[:, 2]) > 0
    if seen.sum() < 50:
        return np.zeros((0, 3), np.uint8)
    observed, reference = observed[seen], np.take(reference.reshape(-1, 3), inner[seen], axis=0)
    obs, ref = observed.astype(np.float32), reference.astype(np.float32)
    gain = np.median(obs[:, 0] + obs[:, 1] + obs[:, 2] + 1) / np.median(ref[:, 0] + ref[:, 1] + ref[:, 2] + 1)
    scaled = ref * gain
    difference = np.maximum(np.maximum(np.abs(obs[:, 0] - scaled[:, 0]), np.abs(obs[:, 1] - scaled[:, 1])),
                            np.abs(obs[:, 2] - scaled[:, 2]))
    occluded = difference > OCCLUSION_THRESHOLD
    if occluded.mean() > max_fraction:
        return np.zeros((0, 3), np.uint8)     # see-through (glass) or a wrong pose: not a hand
    occluding = observed[occluded]
    if not len(occluding):
        return np.zeros((0, 3), np.uint8)
    if len(occluding) > max_pixels:
        occluding = occluding[rng.choice(len(occluding), max_pixels, replace=False)]
    return cv2.cvtColor(occluding.reshape(-1, 1, 3), cv2.COLOR_BGR2YCrCb).reshape(-1, 3)


def calibrate_skin(pixels: np.ndarray, fallback: SkinRange = SkinRange(), *, k: float = 3.0,
                   min_half_width: int = 10, min_pixels: int = 500, peak_radius: float = 14.0
                   ) -> tuple[SkinRange, bool]:
    """A participant's skin range from their occluder pixels (YCrCb, shape (n, 3)).

    Returns the range and whether it was calibrated; with fewer than ``min_pixels`` pixels the
    ``fallback`` (the thesis's fixed range) is returned unchanged.
    """
    if len(pixels) < min_pixels:
        return fallback, False
    pixels = pixels.astype(np.float32)
    # the hand is the one colour that covers the objects frame after frame: the peak of the
    # Cr-Cb histogram; other occluders (the other hand, glare, a bad pose) scatter around it
    coloured = np.abs(pixels[:, 1] - 128) + np.abs(pixels[:, 2] - 128) > 8    # skin is never grey
    hist, _, _ = np.histogram2d(pixels[coloured, 1], pixels[coloured, 2], bins=64, range=[[0, 256], [0, 256]])
    hist = cv2.GaussianBlur(hist.astype(np.float32), (5, 5), 1.0)
    peak_cr, peak_cb = (np.array(np.unravel_index(np.argmax(hist), hist.shape)) + 0.5) * 4
    near = np.hypot(pixels[:, 1] - peak_cr, pixels[:, 2] - peak_cb) < peak_radius
    if near.sum() < min_pixels // 2:
        return fallback, False
    pixels = pixels[near]
    centre = np.median(pixels, axis=0)
    spread = np.median(np.abs(pixels - centre), axis=0) * 1.4826
    half = np.maximum(k * spread, min_half_width)
    y_low = float(max(0, np.percentile(pixels[:, 0], 2) - 20))
    lo = (int(y_low), int(max(0, centre[1] - half[1])), int(max(0, centre[2] - half[2])))
    hi = (255, int(min(255, centre[1] + half[1])), int(min(255, centre[2] + half[2])))
    return SkinRange(ycrcb_min=lo, ycrcb_max=hi, kernel=fallback.kernel), True
