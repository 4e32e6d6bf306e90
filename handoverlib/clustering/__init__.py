"""Handover samples -> handover classes (thesis sections 3.3.3 and 4.1).

``estimator`` (:class:`HandoverClustering`: scaler, PCA, k-means sweep, elbow + silhouette; the
object assignment; the class settings; other clusterers compared), ``settings`` (the profile
section), ``tables`` (the stage's tables under the report's file names, for the command line and the
notebook) and ``explorer`` (the cluster explorer's data side, cached sweeps).
"""
from handoverlib.clustering.estimator import (CLUSTERERS, ClusteringError, HandoverClustering, assign_objects,
                                              assignment_table, class_agreement, cluster_settings, compare_clusterers,
                                              make_clusterer)
from handoverlib.clustering.settings import ClusteringSettings
from handoverlib.clustering.tables import TABLE_FILES, ClusteringTables, clustering_tables, write_clustering_tables

__all__ = ["CLUSTERERS", "TABLE_FILES", "ClusteringError", "ClusteringSettings", "ClusteringTables", "HandoverClustering",
           "assign_objects", "assignment_table", "class_agreement", "cluster_settings", "clustering_tables",
           "compare_clusterers", "make_clusterer", "write_clustering_tables"]
