"""Text vs code: the two conventions' classings compared, their clusters lined up."""
import numpy as np
import pandas as pd

from handoverlib.clustering.conventions import _matching, compare_conventions
from handoverlib.clustering.settings import ClusteringConfig
from handoverlib.frames.features import CLUSTERED_FEATURES


def test_clusters_are_renumbered_to_match_the_reference():
    reference = pd.Series({"a": 0, "b": 0, "c": 1, "d": 2})
    labels = pd.Series({"a": 2, "b": 2, "c": 0, "d": 1})
    assert _matching(labels, reference, [0, 1, 2]) == {2: 0, 0: 1, 1: 2}
    more = pd.Series({"a": 3, "b": 3, "c": 0, "d": 1})          # a cluster more than the reference has
    mapping = _matching(more, reference, [0, 1, 2, 3])
    assert mapping[3] == 0 and sorted(mapping.values()) == [0, 1, 2, 3]


def _samples(seed, shift):
    rng = np.random.default_rng(seed)
    rows = [{"object": f"o{i}", **{f: rng.normal((i % 3) * 3 + shift, 0.1) for f in CLUSTERED_FEATURES}}
            for i in range(9) for _ in range(6)]
    return pd.DataFrame(rows)


def test_the_same_classes_under_two_conventions_agree_fully():
    comparison = compare_conventions({"corrected": _samples(0, 0.0), "thesis-code": _samples(1, 0.5)},
                                     ClusteringConfig(k_range=(2, 4)),
                                     {f"o{i}": str(i % 3) for i in range(9)})
    assert comparison.summary.loc["ari_vs_other_convention"].tolist() == [1.0, 1.0]
    assert comparison.summary.loc["ari_vs_truth"].tolist() == [1.0, 1.0]
    assert (comparison.classes["corrected"] == comparison.classes["thesis-code"]).all()   # lined up
    assert comparison.results()["thesis-code"]["chosen_k"] == 3
