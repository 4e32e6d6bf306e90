"""Handover samples -> handover classes (thesis sections 3.3.3 and 4.1).

``estimator`` (:class:`HandoverClustering`: scaler, PCA, k-means sweep, elbow + silhouette),
``assignment`` (the heat map, each object's cluster, the class settings), ``comparison`` (other
clusterers compared, agreement with known classes), ``conventions`` (the clustering of each feature
convention's samples compared), ``settings`` (the profile section), ``tables`` (the stage's tables
under the report's file names, for the command line and the notebook), ``inputs`` (a samples table
and a truth table, read and checked), ``explorer`` (the cluster explorer's data side, cached
sweeps) and ``figures`` (Figs 4.1-4.6: PCA variance, k sweep, silhouettes, clusters, heat maps,
settings on the objects). :class:`ClusteringError` is :mod:`handoverlib.errors`'s, exported here too.
"""
from handoverlib._lazy import lazy_exports
from handoverlib.errors import ClusteringError

_EXPORTS = {
    "assignment": ("assign_objects", "assignment_table", "cluster_settings"),
    "comparison": ("CLUSTERERS", "class_agreement", "compare_clusterers", "make_clusterer"),
    "estimator": ("HandoverClustering",),
    "inputs": ("check_classes", "check_samples", "read_classes", "read_samples"),
    "settings": ("ClusteringConfig",),
    "tables": ("TABLE_FILES", "ClusteringTables", "check_output_folder", "clustering_tables", "write_clustering_tables"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted([*__all__, ClusteringError.__name__])
