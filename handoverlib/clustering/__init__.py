"""Handover samples -> handover classes (thesis sections 3.3.3 and 4.1).

``estimator`` (:class:`HandoverClustering`: scaler, PCA, k-means sweep, elbow + silhouette; the
object assignment; the class settings; other clusterers compared), ``settings`` (the profile
section), ``tables`` (the stage's tables under the report's file names, for the command line and the
notebook), ``inputs`` (a samples table and a truth table, read and checked) and ``explorer`` (the cluster explorer's data side, cached sweeps).
"""
from handoverlib._lazy import lazy_exports

_EXPORTS = {
    "estimator": ("CLUSTERERS", "ClusteringError", "HandoverClustering", "assign_objects", "assignment_table",
                  "class_agreement", "cluster_settings", "compare_clusterers", "make_clusterer"),
    "inputs": ("check_classes", "check_samples", "read_classes", "read_samples"),
    "settings": ("ClusteringSettings",),
    "tables": ("TABLE_FILES", "ClusteringTables", "check_output_folder", "clustering_tables", "write_clustering_tables"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
