"""RG-D photographs -> the handover class of an object never seen (thesis section 4.2).

Submodules, in the order the data flows:

================  ===================================================================================
``rgbd``          RGB-D captures read from disk (:class:`RGBDCapture`), the object located in them
                  (:func:`locate_in_capture`), the R,G,Depth image (:func:`rgd_image`), prepared images
``augment``       flips, rotations and shifts of the RG-D crops
``dataset``       augmented image sets of a study, balancing, leakage-free folds
``alexnet``       the thesis's network (:class:`AlexNet`, :func:`build_alexnet`, :func:`set_trainable`)
``compact``       a small CNN trained whole with on-the-fly augmentation (:class:`CompactNet`)
``descriptors``   the object's shape descriptors and a kernel model on them (:class:`DescriptorNet`)
``weights``       pretrained weight files (:func:`load_weights`, :func:`read_npy_weights`)
``devices``       devices and bfloat16 autocast
``inference``     conv features, the inputs of the trainable part (:func:`network_inputs`), predictions
``training``      the training loop (:func:`train`, :class:`TrainConfig`, :class:`History`), checkpoints
``model_files``   trained models as files (:func:`save_model`, :func:`load_model`, :class:`SavedModel`)
``metrics``       accuracies, confusion matrices, fold summaries
``config``        the stage's settings (:class:`ClassificationConfig`)
``experiments``   the stage end to end: data, cross-validation, object impact, the final model,
                  predicting files
``methods``       the learners side by side on the same folds (:func:`compare_methods`)
================  ===================================================================================

The package exports the names a user needs (``__all__``), each imported on first use (so reading
a profile's :class:`ClassificationConfig` does not load PyTorch); everything else is imported
from its submodule.
"""
from handoverlib._lazy import lazy_exports

_EXPORTS = {
    "alexnet": ("AlexNet", "build_alexnet", "set_trainable"),
    "compact": ("CompactNet",),
    "config": ("ClassificationConfig",),
    "descriptors": ("DescriptorNet", "shape_descriptors"),
    "experiments": ("ClassificationData", "CrossValidation", "ExperimentInputs", "cross_validate", "experiment_inputs",
                    "leave_one_object_out", "object_impact", "predict_files", "prepare_data", "save_trained",
                    "train_final"),
    "methods": ("compare_methods",),
    "inference": ("NetworkInputs", "extract_features", "network_inputs", "predict", "predict_proba"),
    "model_files": ("SavedModel", "load_model", "save_model"),
    "rgbd": ("RGBDCapture", "locate_in_capture", "read_capture", "read_prepared", "rgd_image"),
    "training": ("History", "TrainConfig", "train"),
    "weights": ("load_weights",),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
