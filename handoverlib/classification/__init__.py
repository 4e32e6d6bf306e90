"""RG-D photographs -> the handover class of an object never seen (thesis section 4.2).

The photographs are read and prepared by the image layer, :mod:`handoverlib.rgbd`.

Submodules, in the order the data flows:

================  ===================================================================================
``augment``       flips, rotations and shifts of the RG-D crops
``dataset``       augmented image sets of a study, balancing, leakage-free folds
``alexnet``       the thesis's network (:class:`AlexNet`, :func:`build_alexnet`, :func:`set_trainable`)
``compact``       a small CNN trained whole with on-the-fly augmentation (:class:`CompactNet`)
``descriptors``   a kernel model on the object's shape descriptors (:class:`DescriptorNet`)
``weights``       pretrained weight files (:func:`load_weights`, :func:`read_npy_weights`)
``devices``       devices and bfloat16 autocast
``inference``     conv features, the inputs of the trainable part (:func:`network_inputs`), predictions
``training``      the training loop (:func:`train`, :class:`TrainConfig`, :class:`History`), checkpoints
``model_files``   trained models as files (:func:`save_model`, :func:`load_model`, :class:`SavedModel`)
``metrics``       accuracies, confusion matrices, fold summaries
``config``        the stage's settings (:class:`ClassificationConfig`)
``constants``     the layer names, the input size and the pretrained weights' image mean
``experiments``   the stage's experiments: data, network inputs, cross-validation, object impact
``final``         the final model: trained on every image, saved, applied to files and prepared images
``methods``       the learners side by side on the same folds (:func:`compare_methods`)
``figures``       the stage's plots: RG-D panels, image grids, predictions, training curves,
                  confusion matrices, object impact (no PyTorch)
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
    "descriptors": ("DescriptorNet",),
    "experiments": ("ClassificationData", "CrossValidation", "ExperimentInputs", "cross_validate", "experiment_inputs",
                    "leave_one_object_out", "object_impact", "prepare_data"),
    "final": ("evaluate_prepared", "predict_files", "save_trained", "train_final"),
    "methods": ("compare_methods",),
    "inference": ("NetworkInputs", "extract_features", "network_inputs", "predict", "predict_proba"),
    "model_files": ("SavedModel", "load_model", "save_model"),
    "training": ("History", "TrainConfig", "train"),
    "weights": ("load_weights",),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
