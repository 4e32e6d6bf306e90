"""Handover samples -> handover classes (thesis sections 3.3.3 and 4.1).

``estimator`` (:class:`HandoverClustering`: scaler, PCA, k-means sweep, elbow + silhouette; the
object assignment; the class settings; other clusterers compared), ``settings`` (the profile
section), ``tables`` (the stage's tables under the report's file names, for the command line and the
notebook), ``inputs`` (a samples table and a truth table, read and checked) and ``explorer`` (the cluster explorer's data side, cached sweeps).
"""
from handoverlib.clustering.estimator import (CLUSTERERS, ClusteringError, HandoverClustering, assign_objects,
                                              assignment_table, class_agreement, cluster_settings, compare_clusterers,
                                              make_clusterer)
from handoverlib.clustering.inputs import check_classes, check_samples, read_classes, read_samples
from handoverlib.clustering.settings import ClusteringSettings
from handoverlib.clustering.tables import (TABLE_FILES, ClusteringTables, check_output_folder, clustering_tables,
                                           write_clustering_tables)

__all__ = ["CLUSTERERS", "TABLE_FILES", "ClusteringError", "ClusteringSettings", "ClusteringTables", "HandoverClustering",
           "assign_objects", "assignment_table", "check_classes", "check_output_folder", "check_samples",
           "class_agreement", "cluster_settings", "clustering_tables", "compare_clusterers", "make_clusterer",
           "read_classes", "read_samples", "write_clustering_tables"]
