"""Handover settings for new objects: the class's setting learned in the objects' own frames
and placed on an object never seen, from one RGB-D photograph.

``frame`` (an object's frame from its silhouette, which end is up), ``tagged`` (its frame from
its tag, where one is seen), ``ends`` (the end rules and what their confidence means), ``estimators`` (circular
and robust centres), ``learn`` (settings from the observed handovers, the settings file),
``place`` (a setting in a picture's pixels), ``predict`` (:func:`predict_settings`, ``handover
settings``), ``evaluate`` (against the twin's truth, with the thesis's and the
nearest-object baselines) and ``figures`` (settings drawn on captures, errors per method).

The names below are imported on first use, so the twin's generator reads object frames
(``handoverlib.transfer.frame``) without loading the classifier.
"""
from handoverlib._lazy import lazy_exports

_EXPORTS = {
    "ends": ("EndCalibration", "EndRule", "calibrate_ends", "choose_end_rule"),
    "estimators": ("ESTIMATORS", "circular_mean", "circular_sd", "consensus", "estimate_angle"),
    "evaluate": ("ERROR_COLUMNS", "METHODS", "SettingsEvaluation", "evaluate_settings", "read_setting_truth",
                 "score_predictions", "segmentation_errors", "summarise_errors",
                 "summarise_segmentation"),
    "frame": ("Alignment", "FrameError", "ObjectFrame", "align_frame", "principal_frame", "reference_frame",
              "untagged_silhouette"),
    "learn": ("Setting", "SettingsFileError", "SettingsModel", "TransferConfig", "learn_settings", "load_settings",
              "observed_settings", "silhouettes"),
    "place": ("PlacedSetting", "box_iou", "on_object", "place_setting", "place_thesis_mean"),
    "predict": ("NoDepthError", "NoObjectError", "Rejection", "SettingPrediction", "TwoObjectsError", "object_mask",
                "predict_settings"),
    "tagged": ("TagFrame", "carried_frame", "tag_frame"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
