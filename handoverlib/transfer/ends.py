"""Which end of an object is up, learned from the shapes of the training objects' ends.

A frame's axis leaves two ends. Each end is described by its width profile over the last
``END_SHARE`` of the length (:func:`end_features`): its mean and smallest width over the
object's widest, how uniform it is (a handle is a bar of even width; a head widens, narrows or
ends in a point), how pointed its tip is and where along it the width peaks. An
:class:`EndModel` is a logistic regression on the difference of the two ends' features
(antisymmetric: swapping the ends flips the answer), fitted per class on the training objects'
reference silhouettes, each seen both ways up, turned and scaled as a capture shows them.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from handoverlib.transfer.frame import ObjectFrame, reference_frame

END_SHARE = 0.4           # the share of the length that makes an end
BINS = 40                 # width samples along the length
END_FEATURES = ("mean_width", "min_width", "unevenness", "tip_width", "peak_position")


def width_profile(frame: ObjectFrame, bins: int = BINS) -> np.ndarray:
    """The silhouette's width (px) in ``bins`` slices from its up end to its down end."""
    coords = frame.to_frame(frame.points)
    lo, hi = frame.along_range
    index = np.clip(((hi - coords[:, 0]) / max(hi - lo, 1e-9) * bins).astype(int), 0, bins - 1)
    widths = np.zeros(bins)
    for i in range(bins):
        across = coords[index == i, 1]
        widths[i] = across.max() - across.min() + 1 if across.size else 0.0
    return widths


def end_features(profile: np.ndarray) -> np.ndarray:
    """The features (:data:`END_FEATURES`) of the end at the start of ``profile``."""
    n = max(2, int(round(END_SHARE * len(profile))))
    widest = max(float(profile.max()), 1e-9)
    end = profile[:n] / widest
    tip = float(end[: max(1, n // 8)].mean()) / max(float(end.mean()), 1e-9)
    return np.array([end.mean(), end.min(), end.std() / max(end.mean(), 1e-9), tip, float(np.argmax(end)) / n])


def end_difference(frame: ObjectFrame) -> np.ndarray:
    """The up end's features minus the down end's."""
    profile = width_profile(frame)
    return end_features(profile) - end_features(profile[::-1])


def _views(mask: np.ndarray, rng: np.random.Generator, copies: int) -> list[np.ndarray]:
    """``mask`` turned by random angles and shrunk to a capture's scale (a quarter to a half),
    the first copy as it is; the reference up is returned turned along with it."""
    views = [(mask, np.array([0.0, -1.0]))]
    h, w = mask.shape
    for _ in range(copies - 1):
        angle, scale = rng.uniform(-180, 180), rng.uniform(0.25, 0.5)
        turn = cv2.getRotationMatrix2D((w / 2, h / 2), -angle, scale)
        view = cv2.warpAffine(mask, turn, (w, h), flags=cv2.INTER_AREA)
        view = np.where(view > 127, 255, 0).astype(np.uint8)
        a = np.radians(angle)
        views.append((view, np.array([np.sin(a), -np.cos(a)])))
    return views


@dataclass(frozen=True)
class EndModel:
    """A logistic regression telling the up end from the down end (:func:`fit_end_model`).

    ``coef`` weighs :func:`end_difference`; ``p_up(frame)`` is the probability that ``frame``'s
    up is the object's up (0.5: it cannot tell)."""

    coef: np.ndarray
    intercept: float = 0.0

    def p_up(self, frame: ObjectFrame) -> float:
        z = float(end_difference(frame) @ self.coef)
        return float(1 / (1 + np.exp(-np.clip(z, -50, 50))))


def fit_end_model(masks: Mapping[str, np.ndarray], *, copies: int = 12, regularisation: float = 1.0,
                  seed: int = 0) -> EndModel:
    """Fit an :class:`EndModel` on reference silhouettes (name -> 0/255 mask, reference pose up):
    each seen in ``copies`` turned and shrunk views, both ways up (no intercept: the model is
    antisymmetric)."""
    from sklearn.linear_model import LogisticRegression

    rng = np.random.default_rng(seed)
    rows, labels = [], []
    for mask in masks.values():
        for view, up in _views(mask, rng, copies):
            if (view > 0).sum() < 20:
                continue
            frame = reference_frame(view, up)
            rows += [end_difference(frame), end_difference(frame.turned(2))]
            labels += [1, 0]
    if len(set(labels)) < 2:
        return EndModel(np.zeros(len(END_FEATURES)))
    model = LogisticRegression(C=regularisation, fit_intercept=False, max_iter=1000).fit(np.array(rows), labels)
    return EndModel(model.coef_[0].astype(np.float64))


@dataclass(frozen=True)
class EndRule:
    """How a class's new objects get their end: ``rule`` is "evidence" (the training silhouettes'
    votes, :func:`~handoverlib.transfer.frame.align_frame`) or "shape" (its :class:`EndModel`,
    coefficients ``coef``), whichever told the ends of the class's own training objects better
    when each was left out (``accuracy``: rule -> share of their views given the right end).

    ``confidences``, ``right`` and ``held_out`` are those left-out views under the chosen rule:
    the raw end confidence :func:`~handoverlib.transfer.frame.align_frame` gave each (0-1),
    whether its end was right and the training object it is a view of, what
    :func:`calibrate_ends` turns into a probability and a threshold."""

    rule: str
    coef: tuple[float, ...]
    accuracy: dict[str, float]
    confidences: tuple[float, ...] = ()
    right: tuple[bool, ...] = ()
    held_out: tuple[str, ...] = ()

    @property
    def model(self) -> EndModel:
        return EndModel(np.asarray(self.coef, np.float64))


def choose_end_rule(masks: Mapping[str, np.ndarray], *, copies: int = 12, seed: int = 0) -> EndRule:
    """The :class:`EndRule` of a class from its training objects' reference silhouettes: each
    object left out in turn, its turned and shrunk views given an end by the others' templates
    (evidence) and by the others' :class:`EndModel` (shape); the better rule wins, evidence on a
    tie or with fewer than two objects (which leaves no view to calibrate on)."""
    from handoverlib.transfer.frame import align_frame, frame_template

    model = fit_end_model(masks, copies=copies, seed=seed)
    if len(masks) < 2:
        return EndRule("evidence", tuple(model.coef), {})
    rng = np.random.default_rng(seed + 1)
    right = {"evidence": [], "shape": []}
    confidence = {"evidence": [], "shape": []}
    held_out = []
    templates = {o: frame_template(reference_frame(m)) for o, m in masks.items()}
    for held, mask in masks.items():
        others = {o: t for o, t in templates.items() if o != held}
        others_model = fit_end_model({o: m for o, m in masks.items() if o != held}, copies=copies, seed=seed)
        for view, up in _views(mask, rng, copies):
            if (view > 0).sum() < 20:
                continue
            alignment = align_frame(view, others)
            frame, p_up = alignment.frame, others_model.p_up(alignment.frame)
            shape = frame if p_up >= 0.5 else frame.turned(2)
            right["evidence"].append(bool(float(frame.up @ up) > np.cos(np.radians(45))))
            right["shape"].append(bool(float(shape.up @ up) > np.cos(np.radians(45))))
            confidence["evidence"].append(alignment.confidence)
            confidence["shape"].append(abs(2 * p_up - 1))
            held_out.append(held)
    accuracy = {rule: float(np.mean(v)) for rule, v in right.items()}
    rule = "shape" if accuracy["shape"] > accuracy["evidence"] else "evidence"
    return EndRule(rule, tuple(float(c) for c in model.coef), accuracy,
                   tuple(round(float(c), 4) for c in confidence[rule]), tuple(right[rule]), tuple(held_out))


#: The share of the ends said that must be right on the left-out training objects (a profile's
#: ``new_objects.end_precision``).
END_PRECISION = 0.95
#: The fewest left-out views a threshold's precision is judged on.
MIN_SAID = 10


@dataclass(frozen=True)
class EndCalibration:
    """What an end confidence means: the probability that the end is right, and from which
    confidence the end is said (:func:`calibrate_ends`).

    Attributes
    ----------
    knots, probabilities : tuple of float
        The isotonic map from a raw end confidence (0-1, :attr:`Alignment.confidence`) to the
        probability that the end is right, as (confidence, probability) steps.
    threshold : float or None
        The raw confidence from which an end is said; None: no confidence was reliable enough,
        every end is left to confirm.
    precision : float
        The committed precision the threshold was chosen for.
    views : int
        The left-out views it rests on.
    said_share : float
        The share of those views whose end it says.
    said_precision : float or None
        The share of those said that are right (None: none is said).
    """

    knots: tuple[float, ...]
    probabilities: tuple[float, ...]
    threshold: float | None
    precision: float = END_PRECISION
    views: int = 0
    said_share: float = 0.0
    said_precision: float | None = None

    def probability(self, confidence: float) -> float:
        """The probability that an end given with raw ``confidence`` is right."""
        if not self.knots:
            return 0.5
        return float(np.interp(confidence, self.knots, self.probabilities))

    def said(self, confidence: float) -> bool:
        """Whether an end given with raw ``confidence`` is said (else the robot must confirm it)."""
        return self.threshold is not None and confidence >= self.threshold


def calibrate_ends(rules: Mapping[str, EndRule], precision: float = END_PRECISION, min_said: int = MIN_SAID
                   ) -> EndCalibration:
    """The :class:`EndCalibration` of every class's left-out views together (:attr:`EndRule.confidences`).

    The probability is an isotonic regression of "the end was right" on the raw confidence
    (monotone: a higher confidence is never less likely right). The threshold is the lowest raw
    confidence ``c`` from which ends are said right on at least ``precision`` of the views at
    ``c`` or above, counted both over all views and over each left-out object's own (an object,
    not a view, is what differs from one new object to the next: a threshold that one training
    object fails is too low), and the same at every higher threshold said of at least
    ``min_said`` views. Chosen on the training objects, each judged by the others: never on a
    new object.
    """
    from sklearn.isotonic import IsotonicRegression

    confidence = np.array([c for r in rules.values() for c in r.confidences], np.float64)
    right = np.array([b for r in rules.values() for b in r.right], bool)
    objects = np.array([o for r in rules.values() for o in (r.held_out or ("",) * len(r.confidences))])
    if confidence.size == 0:
        return EndCalibration((), (), None, precision)
    iso = IsotonicRegression(y_min=0.0, y_max=1.0, increasing=True, out_of_bounds="clip").fit(confidence, right)
    threshold = None
    for c in np.unique(confidence)[::-1]:
        said = confidence >= c
        if said.sum() < min_said:
            continue
        worst = min(right[said & (objects == o)].mean() for o in np.unique(objects[said]))
        if right[said].mean() < precision or worst < precision:
            break
        threshold = float(c)
    said = confidence >= threshold if threshold is not None else np.zeros(confidence.size, bool)
    return EndCalibration(tuple(round(float(v), 4) for v in iso.X_thresholds_),
                          tuple(round(float(v), 4) for v in iso.y_thresholds_), threshold, precision,
                          int(confidence.size), float(said.mean()),
                          float(right[said].mean()) if said.any() else None)
