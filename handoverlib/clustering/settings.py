"""The clustering stage's settings (a profile's ``clustering:`` section) and the stage applied with them."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

from handoverlib.config import Validated
from handoverlib.errors import SettingsError
from handoverlib.frames.features import CLUSTERED_FEATURES

if TYPE_CHECKING:
    import pandas as pd

    from handoverlib.clustering.estimator import HandoverClustering


#: The largest number of clusters a sweep tries (the thesis's went to 15; each k is a k-means run).
MAX_K = 100


@dataclass(frozen=True)
class ClusteringConfig(Validated):
    """How samples become handover classes; the defaults are the thesis's (section 3.3.3).

    ``n_components``, ``k_range`` and ``n_init`` are :class:`HandoverClustering`'s keywords
    (:meth:`estimator_params`); ``rule`` is :func:`assign_objects`'s.
    """

    n_components: int | float = field(default=3, metadata={
        "doc": f"PCA components (an int from 1 to {len(CLUSTERED_FEATURES)}), or the share of variance to keep "
               "(a float in (0, 1))"})
    k_range: tuple[int, int] = field(default=(2, 15), metadata={"min": 2, "max": MAX_K,
                                                               "doc": "[smallest, largest] k of the k-means sweep"})
    n_init: int = field(default=10, metadata={"min": 1, "max": 1000, "doc": "k-means restarts per k"})
    rule: Literal["plurality", "majority"] = field(default="plurality", metadata={
        "doc": "objects without a majority cluster: plurality (the thesis's exception) or majority (unassigned)"})

    SECTION = "clustering"

    def check(self):
        if not 2 <= self.k_range[0] <= self.k_range[1]:
            raise SettingsError("clustering.k_range must be [smallest, largest] with 2 <= smallest <= largest")
        if isinstance(self.n_components, float) and not 0 < self.n_components < 1:
            raise SettingsError("clustering.n_components: a float is a share of variance in (0, 1)")
        if isinstance(self.n_components, int) and not 1 <= self.n_components <= len(CLUSTERED_FEATURES):
            raise SettingsError(f"clustering.n_components: an int is a number of components, 1 to "
                               f"{len(CLUSTERED_FEATURES)} (the clustered features)")
        if self.n_init < 1:
            raise SettingsError("clustering.n_init must be at least 1")

    def estimator_params(self) -> dict:
        """The keywords of :class:`~handoverlib.clustering.HandoverClustering`."""
        return {"n_components": self.n_components, "k_range": tuple(self.k_range), "n_init": self.n_init}


@dataclass
class ClusteredSamples:
    """A fitted clustering of a samples table and the object assignment it gives."""

    model: "HandoverClustering"
    heat: "pd.DataFrame"
    assignment: "pd.DataFrame"
    rule: str


def cluster_samples(samples, settings: ClusteringConfig) -> ClusteredSamples:
    """Cluster a samples table with a profile's ``clustering`` settings: the model, the heat map
    (samples of each object in each cluster) and each object's cluster by ``settings.rule``."""
    from handoverlib.clustering.assignment import assign_objects, assignment_table
    from handoverlib.clustering.estimator import HandoverClustering

    model = HandoverClustering(**settings.estimator_params()).fit(samples)
    heat = assignment_table(samples["object"], model.labels_, model.k_)
    return ClusteredSamples(model, heat, assign_objects(heat, settings.rule), settings.rule)
