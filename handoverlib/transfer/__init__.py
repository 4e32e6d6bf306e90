"""Handover settings for new objects: the class's setting learned in the objects' own frames
and placed on an object never seen, from one RGB-D photograph.

``frame`` (an object's frame from its silhouette, which end is up), ``estimators`` (circular
and robust centres), ``learn`` (settings from the observed handovers, the settings file),
``place`` (a setting in a picture's pixels), ``predict`` (:func:`predict_settings`, ``handover
settings``) and ``evaluate`` (against the twin's truth, with the thesis's and the
nearest-object baselines).
"""
from handoverlib.transfer.estimators import ESTIMATORS, circular_mean, circular_sd, consensus, estimate_angle
from handoverlib.transfer.evaluate import (ERROR_COLUMNS, METHODS, SettingsEvaluation, evaluate_settings,
                                           read_setting_truth, summarise_errors)
from handoverlib.transfer.frame import (Alignment, FrameError, ObjectFrame, align_frame, principal_frame,
                                        reference_frame)
from handoverlib.transfer.learn import (Setting, SettingsFileError, SettingsModel, learn_settings, load_settings,
                                        observed_settings)
from handoverlib.transfer.place import PlacedSetting, box_iou, place_setting, place_thesis_mean
from handoverlib.transfer.predict import (NoDepthError, NoObjectError, Rejection, SettingPrediction, TwoObjectsError,
                                          object_mask, predict_settings)

__all__ = ["ERROR_COLUMNS", "ESTIMATORS", "METHODS", "Alignment", "FrameError", "NoDepthError", "NoObjectError",
           "ObjectFrame", "PlacedSetting", "Rejection", "Setting", "SettingPrediction", "SettingsEvaluation",
           "SettingsFileError", "SettingsModel", "TwoObjectsError", "align_frame", "box_iou", "circular_mean",
           "circular_sd", "consensus", "estimate_angle", "evaluate_settings", "learn_settings", "load_settings",
           "object_mask", "observed_settings", "place_setting", "place_thesis_mean", "predict_settings",
           "principal_frame", "read_setting_truth", "reference_frame", "summarise_errors"]
