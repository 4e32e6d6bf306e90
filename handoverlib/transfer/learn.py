"""Handover settings learned from observed handovers, in the objects' own frames.

Every sample of the extraction (:func:`~handoverlib.study.extraction.extract_study`) is put in
its object's :func:`~handoverlib.transfer.frame.reference_frame`:

* ``rotation_deg``: where the object's ``up`` pointed in the handover frame, degrees clockwise
  from the image's up (the presented rotation ``rotation_deg`` of the sample plus the frame's
  own angle in the reference pose);
* ``along``, ``across``: the grasp centre's offset from the object centre along and across the
  frame, in units of the object's size (``unit``: its frame-aligned diagonal, the default, or
  its length);
* ``area_share``: the grasp rectangle's area over the object's (contour) area;
* ``across_fill``: the grasp's extent across the axis over the object's width there.

A class's setting is the robust centre of its objects' samples (:mod:`~handoverlib.transfer.estimators`);
each object's own setting is kept too (the nearest-object baseline), and so are the thesis's
class means of its clustered features, for the thesis's baseline.
"""
from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
import pandas as pd

from handoverlib.config import Validated, excerpt
from handoverlib.errors import HandoverError
from handoverlib.files import write_text_atomically
from handoverlib.imageio import read_bounded
from handoverlib.transfer.ends import END_FEATURES, END_PRECISION, EndCalibration, EndRule, calibrate_ends, choose_end_rule
from handoverlib.transfer.estimators import Estimator, estimate_angle, location
from handoverlib.transfer.frame import (TEMPLATE_SIZE, ObjectFrame, frame_template, reference_frame,
                                        untagged_silhouette, wrap_degrees)

log = logging.getLogger(__name__)

Unit = Literal["diagonal", "length"]
#: The settings file's name beside its model (``handover train`` writes both).
SETTINGS_FILE = "settings.json"
SETTINGS_FORMAT = "handoverlib-settings/1"
MAX_SETTINGS_BYTES = 16 << 20      # a settings file of many classes and objects is well under 1 MB
OBSERVED_COLUMNS = ("object", "rotation_deg", "along", "across", "area_share", "across_fill")


class SettingsFileError(HandoverError):
    """A settings file that is missing, not JSON, or outside the schema (the key is named)."""


def size_of(frame: ObjectFrame, unit: Unit) -> float:
    """The object's size in ``unit``, px."""
    if unit == "diagonal":
        return frame.diagonal
    if unit == "length":
        return frame.length
    raise ValueError(f"unknown unit {unit!r}: use 'diagonal' or 'length'")


@dataclass(frozen=True)
class TransferConfig(Validated):
    """How settings are learned and placed (a profile's ``new_objects:`` section)."""

    unit: Unit = field(default="diagonal", metadata={
        "doc": "the size grasp offsets are measured in: the object's frame-aligned diagonal or its length"})
    estimator: Estimator = field(default="robust", metadata={
        "doc": "robust (consensus of the rotations, medians of their inliers) or circular-mean (means of all)"})
    tolerance_deg: float = field(default=20.0, metadata={
        "min": 1, "max": 90, "doc": "degrees within which a rotation agrees with the consensus (robust)"})
    end_precision: float = field(default=END_PRECISION, metadata={
        "min": 0.5, "max": 1, "doc": "the share of the ends said that must be right on the training objects, each "
                                     "left out in turn: it sets the end threshold"})
    end_threshold: float | None = field(default=None, metadata={
        "min": 0, "max": 1, "doc": "null: the threshold calibrated for end_precision; a number: the raw end "
                                   "confidence (0-1) from which an untagged object's end is said"})

    def learn_params(self) -> dict:
        """The keywords of :func:`learn_settings`."""
        return {"unit": self.unit, "estimator": self.estimator, "tolerance": self.tolerance_deg,
                "end_precision": self.end_precision}


@dataclass(frozen=True)
class Setting:
    """A handover setting in an object's own frame (see the module for each value's meaning).

    The ``*_sd`` are the spreads of the samples the centre rests on (circular standard deviation
    for the rotation, degrees; robust standard deviations for the rest); ``n`` their number and
    ``inlier_share`` their share of all the samples.
    """

    rotation_deg: float
    along: float
    across: float
    area_share: float
    across_fill: float
    rotation_sd: float = 0.0
    along_sd: float = 0.0
    across_sd: float = 0.0
    area_share_sd: float = 0.0
    n: int = 0
    inlier_share: float = 1.0


def fit_setting(observed: pd.DataFrame, estimator: Estimator = "robust", tolerance: float = 20.0) -> Setting:
    """The central setting of observed settings (rows of :func:`observed_settings`)."""
    angle = estimate_angle(observed["rotation_deg"], estimator, tolerance)
    values = {name: location(observed[name], angle.inliers, estimator)
              for name in ("along", "across", "area_share", "across_fill")}
    fill = values["across_fill"][0]
    fill = fill if np.isfinite(fill) else 1.0        # no grasp centre inside the silhouette: the whole width
    return Setting(angle.angle, values["along"][0], values["across"][0], values["area_share"][0], fill,
                   angle.spread, values["along"][1], values["across"][1], values["area_share"][1], int(angle.inliers.sum()),
                   float(angle.inliers.mean()) if len(angle.inliers) else 0.0)


def _box(row) -> np.ndarray:
    return cv2.boxPoints(((row.grasp_cx, row.grasp_cy), (row.grasp_width, row.grasp_height), row.grasp_angle))


def observed_settings(samples: pd.DataFrame, frames: Mapping[str, ObjectFrame], unit: Unit = "diagonal") -> pd.DataFrame:
    """Every sample's setting in its object's frame (:data:`OBSERVED_COLUMNS`).

    Parameters
    ----------
    samples : DataFrame
        A samples table (``object``, ``rotation_deg``, ``grasp_cx``, ``grasp_cy``,
        ``grasp_width``, ``grasp_height``, ``grasp_angle``), reference-pose px.
    frames : mapping
        Object name -> its :func:`~handoverlib.transfer.frame.reference_frame`; samples of
        other objects are left out.
    """
    rows = []
    for row in samples.itertuples(index=False):
        frame = frames.get(row.object)
        if frame is None or not np.isfinite(row.grasp_cx):
            continue
        size = size_of(frame, unit)
        (along, across), = frame.to_frame([row.grasp_cx, row.grasp_cy])
        corners = frame.to_frame(_box(row))
        width = frame.width_at(along)
        rows.append({"object": row.object, "rotation_deg": float(row.rotation_deg) + frame.angle_deg,
                     "along": along / size, "across": across / size,
                     "area_share": row.grasp_width * row.grasp_height / frame.area,
                     "across_fill": (np.ptp(corners[:, 1]) / width) if width > 0 else np.nan})
    table = pd.DataFrame(rows, columns=list(OBSERVED_COLUMNS))
    table["rotation_deg"] = (table["rotation_deg"] + 180) % 360 - 180
    return table


@dataclass(frozen=True)
class ThesisMeans:
    """A class's means of the thesis's features, as its clustering centroid holds them:
    rotation (degrees, the arithmetic mean of the signed turns x 360), the grasp direction
    (unit vector's mean, reference px) and distance over the diagonal, and the grasp
    rectangle's width, height (reference px) and angle (degrees)."""

    rotation_deg: float
    direction_x: float
    direction_y: float
    distance_ratio: float
    grasp_width: float
    grasp_height: float
    grasp_angle: float


def thesis_means(samples: pd.DataFrame) -> ThesisMeans:
    """The thesis's class means of a class's samples (the arithmetic means of its features)."""
    # the rotation from rotation_deg: the same mean as the corrected convention's signed turns x 360,
    # whatever convention the samples were extracted with (the author's rotation_z is in half turns)
    return ThesisMeans(float(wrap_degrees(samples["rotation_deg"].to_numpy()).mean()),
                       *(float(samples[c].mean()) for c in ("direction_x", "direction_y", "distance_ratio",
                                                            "grasp_width", "grasp_height", "grasp_angle")))


@dataclass(frozen=True)
class ReferenceGeometry:
    """What the settings keep of a training object: its frame in its reference image (centre
    px, angle of ``up`` in degrees, extents px, area px²), its reference bounding-box diagonal
    (px, the thesis's ``distance_ratio`` unit) and its frame template."""

    centre: tuple[float, float]
    angle_deg: float
    along_range: tuple[float, float]
    across_range: tuple[float, float]
    area: float
    diagonal: float
    template: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class SettingsModel:
    """The learned settings: per class and per training object, and what placing them needs.

    Attributes
    ----------
    classes : dict
        Class -> its :class:`Setting`.
    objects : dict
        Training object -> its own :class:`Setting`.
    object_class : dict
        Training object -> class.
    references : dict
        Training object -> :class:`ReferenceGeometry`.
    thesis : dict
        Class -> :class:`ThesisMeans`.
    unit : {"diagonal", "length"}
        The size offsets are measured in.
    estimator : {"robust", "circular-mean"}
    ends : dict
        Class -> its :class:`~handoverlib.transfer.ends.EndRule`.
    end_calibration : EndCalibration or None
        What an untagged object's end confidence means, and from which confidence its end is
        said (:func:`~handoverlib.transfer.ends.calibrate_ends`); None: not recorded (an older
        file: no end is said).
    model : str or None
        The fingerprint of the model file these settings were learned with
        (:func:`~handoverlib.files.file_fingerprint`; ``handover train`` writes both):
        :meth:`check_model` refuses any other model. None: not recorded (an older file).
    """

    classes: dict[str, Setting]
    objects: dict[str, Setting]
    object_class: dict[str, str]
    references: dict[str, ReferenceGeometry]
    thesis: dict[str, ThesisMeans]
    unit: Unit = "diagonal"
    estimator: Estimator = "robust"
    ends: dict[str, EndRule] = field(default_factory=dict)
    model: str | None = None
    end_calibration: EndCalibration | None = None

    def check_model(self, model_path: str | Path, settings_path: str | Path = SETTINGS_FILE) -> None:
        """Refuse a model file other than the one these settings were learned with.

        Raises
        ------
        SettingsFileError
            The settings record another model's fingerprint: the pair comes from two trainings.
        """
        if self.model is None:
            log.warning("%s records no model fingerprint (written before 0.1.0's model binding): it is not "
                        "checked against %s", settings_path, model_path)
            return
        from handoverlib.files import file_fingerprint

        if file_fingerprint(model_path) != self.model:
            raise SettingsFileError(f"{settings_path} was learned with another model than {model_path} (the pair "
                                    "comes from two trainings, or a training was interrupted between them): use "
                                    "the settings.json written beside this model.pt, or run `handover train` again")

    def end_model(self, cls: str):
        """The :class:`~handoverlib.transfer.ends.EndModel` that tells class ``cls``'s ends, or None
        when its training silhouettes' votes do (:class:`~handoverlib.transfer.ends.EndRule`)."""
        rule = self.ends.get(cls)
        return rule.model if rule is not None and rule.rule == "shape" else None

    def templates(self, cls: str | None = None) -> dict[str, np.ndarray]:
        """The frame templates of the training objects of class ``cls`` (every object's: None)."""
        return {o: r.template for o, r in self.references.items() if cls is None or self.object_class.get(o) == cls}

    def save(self, path: str | Path) -> Path:
        """Write the model as JSON (written to a temporary file first, then renamed)."""
        path = Path(path)
        payload = {"format": SETTINGS_FORMAT, "unit": self.unit, "estimator": self.estimator,
                   "object_class": self.object_class,
                   "classes": {c: asdict(s) for c, s in self.classes.items()},
                   "objects": {o: asdict(s) for o, s in self.objects.items()},
                   "thesis": {c: asdict(m) for c, m in self.thesis.items()},
                   "ends": {c: {"rule": r.rule, "coef": list(r.coef), "accuracy": r.accuracy,
                                "confidences": list(r.confidences), "right": list(r.right),
                                "held_out": list(r.held_out)} for c, r in self.ends.items()},
                   **({"end_calibration": asdict(self.end_calibration)} if self.end_calibration is not None else {}),
                   "references": {o: {**{f.name: getattr(r, f.name) for f in fields(r) if f.name != "template"},
                                      "template": np.round(r.template, 3).tolist()} for o, r in self.references.items()},
                   **({"model": self.model} if self.model is not None else {})}
        return write_text_atomically(path, json.dumps(payload, indent=1, default=float, allow_nan=False))


#: The values of the settings file that are (low, high) pairs; every other value is one number.
PAIRS = frozenset({"centre", "along_range", "across_range"})


def _finite(value, *, nan: bool = False) -> float | None:
    """``value`` as a float when it is a number (not a bool) within float range and finite (or
    NaN, with ``nan``); None otherwise."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) or (nan and math.isnan(number)) else None


def _numbers(where: str, mapping, names) -> dict:
    if not isinstance(mapping, dict):
        raise SettingsFileError(f"{where}: expected a mapping")
    out = {}
    for name in names:
        value = mapping.get(name)
        if name in PAIRS:
            pair = [_finite(v) for v in value] if isinstance(value, list) else []
            if len(pair) != 2 or None in pair:
                raise SettingsFileError(f"{where}.{name}: expected two finite numbers, found {excerpt(value)}")
            out[name] = tuple(pair)
        elif name == "n":
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise SettingsFileError(f"{where}.n: expected a count, found {excerpt(value)}")
            out[name] = value
        else:
            number = _finite(value, nan=name.endswith("_sd"))
            if number is None:
                raise SettingsFileError(f"{where}.{name}: expected a finite number, found {excerpt(value)}")
            out[name] = number
    return out


def load_settings(path: str | Path) -> SettingsModel:
    """Read a :meth:`SettingsModel.save` file, every key checked.

    Raises
    ------
    SettingsFileError
        A missing or unreadable file, not JSON, another format, or a key outside the schema.
    """
    path = Path(path)
    if not path.exists():
        raise SettingsFileError(f"{path}: no settings file (`handover train` writes settings.json beside model.pt)")
    data = read_bounded(path, MAX_SETTINGS_BYTES, error=SettingsFileError)      # never a FIFO, never unbounded
    try:
        payload = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:       # ValueError: a number of 5000 digits too
        raise SettingsFileError(f"{path}: not a settings file ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != SETTINGS_FORMAT:
        raise SettingsFileError(f"{path}: format is not {SETTINGS_FORMAT!r}")
    if payload.get("unit") not in ("diagonal", "length") or payload.get("estimator") not in ("robust", "circular-mean"):
        raise SettingsFileError(f"{path}: unit or estimator outside the schema")
    setting_names = [f.name for f in fields(Setting)]
    object_class = payload.get("object_class")
    if not isinstance(object_class, dict) or not all(isinstance(v, str) for v in object_class.values()):
        raise SettingsFileError(f"{path}: object_class: expected object -> class names")
    classes = {c: Setting(**_numbers(f"{path}: classes.{_short(c)}", s, setting_names))
               for c, s in _mapping(path, payload, "classes").items()}
    objects = {o: Setting(**_numbers(f"{path}: objects.{_short(o)}", s, setting_names))
               for o, s in _mapping(path, payload, "objects").items()}
    thesis = {c: ThesisMeans(**_numbers(f"{path}: thesis.{_short(c)}", m, [f.name for f in fields(ThesisMeans)]))
              for c, m in _mapping(path, payload, "thesis").items()}
    references = {}
    geometry_names = [f.name for f in fields(ReferenceGeometry) if f.name != "template"]
    for o, r in _mapping(path, payload, "references").items():
        values = _numbers(f"{path}: references.{_short(o)}", r, geometry_names)
        template = np.asarray(r.get("template"), dtype=object)
        if template.shape != (TEMPLATE_SIZE, TEMPLATE_SIZE):
            raise SettingsFileError(f"{path}: references.{_short(o)}.template: expected {TEMPLATE_SIZE}x{TEMPLATE_SIZE} numbers")
        try:
            template = template.astype(np.float32)
        except (TypeError, ValueError, OverflowError):
            raise SettingsFileError(f"{path}: references.{_short(o)}.template: expected numbers") from None
        if not np.isfinite(template).all():
            raise SettingsFileError(f"{path}: references.{_short(o)}.template: expected finite numbers")
        references[o] = ReferenceGeometry(**values, template=template)
    ends = {}
    if not isinstance(payload.get("ends", {}), dict):
        raise SettingsFileError(f"{path}: ends: expected class -> end rule")
    for c, r in payload.get("ends", {}).items():
        coef = [_finite(v) for v in r.get("coef")] if isinstance(r, dict) and isinstance(r.get("coef"), list) else []
        if (not isinstance(r, dict) or r.get("rule") not in ("evidence", "shape") or len(coef) != len(END_FEATURES)
                or None in coef):
            raise SettingsFileError(f"{path}: ends.{_short(c)}: expected a rule (evidence or shape) and "
                                    f"{len(END_FEATURES)} finite coefficients")
        accuracy = r.get("accuracy", {})
        shares = {str(k): _finite(v) for k, v in accuracy.items()} if isinstance(accuracy, dict) else {None: None}
        if None in shares.values():
            raise SettingsFileError(f"{path}: ends.{_short(c)}.accuracy: expected rule -> share")
        confidences, right, held = r.get("confidences", []), r.get("right", []), r.get("held_out", [])
        if (not all(isinstance(v, list) for v in (confidences, right, held))
                or not len(confidences) == len(right) == len(held) or any(_finite(v) is None for v in confidences)
                or not all(isinstance(v, bool) for v in right) or not all(isinstance(v, str) for v in held)):
            raise SettingsFileError(f"{path}: ends.{_short(c)}: confidences, right and held_out: expected as many "
                                    "numbers, booleans and object names")
        ends[c] = EndRule(r["rule"], tuple(coef), shares, tuple(float(v) for v in confidences), tuple(right),
                          tuple(held))
    model = payload.get("model")
    if model is not None and not (isinstance(model, str) and len(model) <= 64
                                  and all(c in "0123456789abcdef" for c in model)):
        raise SettingsFileError(f"{path}: model: expected the model file's fingerprint (hex digits), "
                                f"found {excerpt(model)}")
    calibration = _calibration(path, payload.get("end_calibration"))
    missing = (set(object_class.values()) ^ set(classes)) | (set(ends) - set(classes))
    if missing or set(references) != set(object_class) or set(thesis) != set(classes):
        raise SettingsFileError(f"{path}: classes, objects and references do not match")
    return SettingsModel(classes, objects, dict(object_class), references, thesis, payload["unit"], payload["estimator"],
                         ends, model, calibration)


def _calibration(path: Path, value) -> EndCalibration | None:
    """A settings file's ``end_calibration`` (None when it has none), every value checked."""
    if value is None:
        return None
    names = [f.name for f in fields(EndCalibration)]
    if not isinstance(value, dict) or set(value) != set(names):
        raise SettingsFileError(f"{path}: end_calibration: expected {', '.join(names)}")
    knots, probabilities = value["knots"], value["probabilities"]
    if (not isinstance(knots, list) or not isinstance(probabilities, list) or len(knots) != len(probabilities)
            or any(_finite(v) is None for v in knots + probabilities)):
        raise SettingsFileError(f"{path}: end_calibration: knots and probabilities: expected as many numbers")
    threshold = value["threshold"]
    if threshold is not None and _finite(threshold) is None:
        raise SettingsFileError(f"{path}: end_calibration.threshold: expected a number or null")
    numbers = {k: _finite(value[k]) for k in ("precision", "said_share")}
    said_precision = value["said_precision"]
    if (None in numbers.values() or isinstance(value["views"], bool) or not isinstance(value["views"], int)
            or (said_precision is not None and _finite(said_precision) is None)):
        raise SettingsFileError(f"{path}: end_calibration: precision, views and the said shares: expected numbers")
    return EndCalibration(tuple(float(v) for v in knots), tuple(float(v) for v in probabilities),
                          None if threshold is None else float(threshold), views=value["views"],
                          said_precision=said_precision, **numbers)


def _short(key) -> str:
    """A settings file's key as an error names it: at most 40 characters."""
    return key if isinstance(key, str) and len(key) <= 40 else excerpt(key, 40)


def _mapping(path: Path, payload: dict, key: str) -> dict:
    value = payload.get(key)
    if not isinstance(value, dict) or not value:
        raise SettingsFileError(f"{path}: {key}: expected a non-empty mapping")
    return value


def reference_geometry(mask: np.ndarray, frame: ObjectFrame) -> ReferenceGeometry:
    """What :class:`SettingsModel` keeps of a training object's reference ``mask`` and ``frame``."""
    _, _, w, h = cv2.boundingRect((np.asarray(mask) > 0).astype(np.uint8))
    return ReferenceGeometry((float(frame.centre[0]), float(frame.centre[1])), frame.angle_deg, frame.along_range,
                             frame.across_range, frame.area, float(np.hypot(w, h)), frame_template(frame))


def silhouettes(objects) -> dict[str, np.ndarray]:
    """Each reference object's silhouette without its tag's label, by name
    (:func:`~handoverlib.transfer.frame.untagged_silhouette`): the shapes settings are learned on."""
    return {o.name: untagged_silhouette(o.mask, o.tag_corners) for o in objects}


def learn_settings(samples: pd.DataFrame, masks: Mapping[str, np.ndarray], object_class: Mapping[str, str], *,
                   unit: Unit = "diagonal", estimator: Estimator = "robust", tolerance: float = 20.0,
                   ends: Mapping[str, EndRule] | None = None, end_precision: float = END_PRECISION) -> SettingsModel:
    """Learn the handover settings of each class from a samples table.

    Parameters
    ----------
    samples : DataFrame
        The study's samples (reference-pose px), each with its ``object``.
    masks : mapping
        Training object -> its silhouette (0/255, unmirrored, reference pose up) without its tag's
        label, as a new object is seen (:func:`silhouettes`).
    object_class : mapping
        Training object -> class (the clustering's, or the thesis's).
    unit, estimator, tolerance
        See :func:`observed_settings` and :func:`~handoverlib.transfer.estimators.estimate_angle`.
    ends : mapping, optional
        Class -> its end rule, taken as it is rather than chosen again
        (:func:`~handoverlib.transfer.ends.choose_end_rule`, the slow step): an earlier learning's
        ``SettingsModel.ends`` over the same objects and classes, when only the estimator differs.
    end_precision : float
        The committed precision the end threshold is calibrated for
        (:func:`~handoverlib.transfer.ends.calibrate_ends`, on the left-out training objects).

    Raises
    ------
    HandoverError
        A class none of whose objects has a sample.
    """
    frames = {o: reference_frame(masks[o]) for o in object_class if o in masks}
    observed = observed_settings(samples, frames, unit)
    classes, thesis = {}, {}
    for cls in sorted(set(object_class.values())):
        members = [o for o, c in object_class.items() if c == cls]
        rows = observed[observed["object"].isin(members)]
        if rows.empty:
            raise HandoverError(f"class {cls}: no samples of its objects ({', '.join(members)})")
        classes[cls] = fit_setting(rows, estimator, tolerance)
        thesis[cls] = thesis_means(samples[samples["object"].isin(members)])
    objects = {o: fit_setting(rows, estimator, tolerance) for o, rows in observed.groupby("object")}
    references = {o: reference_geometry(masks[o], f) for o, f in frames.items()}
    kept = {o: c for o, c in object_class.items() if o in references}
    given = dict(ends or {})
    if set(given) - set(classes):
        raise HandoverError(f"end rules of classes {', '.join(sorted(set(given) - set(classes)))} that these "
                            "objects do not have: give the end rules of the same classes")
    ends = {c: given.get(c) or choose_end_rule({o: masks[o] for o, k in kept.items() if k == c}) for c in classes}
    return SettingsModel(classes, objects, kept, references, thesis, unit, estimator, ends,
                         end_calibration=calibrate_ends(ends, end_precision))
