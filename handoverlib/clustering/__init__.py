"""Handover samples -> handover classes (thesis sections 3.3.3 and 4.1).

``estimator`` (:class:`HandoverClustering`: scaler, PCA, k-means sweep, elbow + silhouette; the
object assignment; the class settings; other clusterers compared), ``settings`` (the profile
section) and ``explorer`` (the cluster explorer's data side, cached sweeps).
"""
from handoverlib.clustering.estimator import (ClusteringError, HandoverClustering, assign_objects, assignment_table,
                                              class_agreement, cluster_settings, compare_clusterers)
from handoverlib.clustering.settings import ClusteringSettings

__all__ = ["ClusteringError", "ClusteringSettings", "HandoverClustering", "assign_objects", "assignment_table",
           "class_agreement", "cluster_settings", "compare_clusterers"]
