"""RG-D photographs -> the handover class of an object never seen (thesis section 4.2).

``rgbd`` (captures, the object located, the RG-D image), ``augment``, ``dataset`` (balanced,
leakage-free folds), ``alexnet`` (the network and its weight files), ``training`` (the loop and
model files), ``metrics`` and ``experiments`` (cross-validation, object impact, prediction).
"""
from handoverlib.classification.experiments import (ClassificationConfig, cross_validate, object_impact,
                                                    predict_files, prepare_data)

__all__ = ["ClassificationConfig", "cross_validate", "object_impact", "predict_files", "prepare_data"]
