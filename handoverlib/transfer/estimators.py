"""Central values of angles and offsets that a few wrong samples do not drag.

Angles are degrees; the circular statistics treat -179 and 179 as 2 degrees apart.
``"circular-mean"`` is the mean direction (the resultant of the unit vectors);
``"robust"`` is a consensus in the manner of RANSAC over the observations (Chan et al. 2015
found distance minimisation with RANSAC the best of the mean-orientation methods they
compared): every observed angle is a hypothesis, the one with the most observations within
``tolerance`` degrees wins, and the circular mean of those inliers is the estimate; the other
values of the setting are the medians of the same inliers, so one wrong sample (a grasp
measured on the receiver's hand, a second handover style) is out of all of them at once.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from handoverlib.transfer.frame import wrap_degrees

Estimator = Literal["robust", "circular-mean"]
ESTIMATORS: tuple[str, ...] = ("robust", "circular-mean")


def circular_mean(angles_deg) -> float:
    """Mean direction of angles (degrees), in (-180, 180]; NaN for none."""
    a = np.radians(np.asarray(angles_deg, np.float64))
    if a.size == 0:
        return float("nan")
    return wrap_degrees(np.degrees(np.arctan2(np.sin(a).mean(), np.cos(a).mean())))


def circular_sd(angles_deg) -> float:
    """Circular standard deviation, degrees: ``sqrt(-2 ln R)`` of the mean resultant length R."""
    a = np.radians(np.asarray(angles_deg, np.float64))
    if a.size == 0:
        return float("nan")
    r = np.hypot(np.sin(a).mean(), np.cos(a).mean())
    return float(np.degrees(np.sqrt(-2 * np.log(max(r, 1e-12)))))


def angular_difference(a, b):
    """``a - b`` in degrees, wrapped into (-180, 180]."""
    return wrap_degrees(np.asarray(a, np.float64) - np.asarray(b, np.float64))


def consensus(angles_deg, tolerance: float = 20.0) -> np.ndarray:
    """The inliers (boolean mask) of the largest set of angles within ``tolerance`` degrees of
    one of them; ties go to the tighter set."""
    a = np.asarray(angles_deg, np.float64)
    if a.size == 0:
        return np.zeros(0, bool)
    distance = np.abs(angular_difference(a[:, None], a[None, :]))
    within = distance <= tolerance
    count = within.sum(axis=1)
    spread = np.where(within, distance, 0).sum(axis=1)
    best = int(np.lexsort((spread, -count))[0])
    return within[best]


@dataclass(frozen=True)
class Estimate:
    """An angle's estimate, its spread and the observations it rests on."""

    angle: float
    spread: float
    inliers: np.ndarray


def estimate_angle(angles_deg, estimator: Estimator = "robust", tolerance: float = 20.0) -> Estimate:
    """The central angle of observations by ``estimator`` (see the module), with the circular
    standard deviation of the observations it used."""
    a = np.asarray(angles_deg, np.float64)
    if estimator == "circular-mean":
        inliers = np.ones(a.size, bool)
    elif estimator == "robust":
        inliers = consensus(a, tolerance)
    else:
        raise ValueError(f"unknown estimator {estimator!r}: use one of {', '.join(ESTIMATORS)}")
    return Estimate(circular_mean(a[inliers]), circular_sd(a[inliers]), inliers)


def location(values, inliers: np.ndarray, estimator: Estimator = "robust") -> tuple[float, float]:
    """Centre and spread of ``values`` over ``inliers``: the median and 1.4826 x the median
    absolute deviation (``"robust"``), or the mean and standard deviation."""
    v = np.asarray(values, np.float64)[inliers]
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    if estimator == "robust":
        centre = float(np.median(v))
        return centre, float(1.4826 * np.median(np.abs(v - centre)))
    return float(v.mean()), float(v.std())
