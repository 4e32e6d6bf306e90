"""Hostile input to the clustering stage: every bad samples table, k range, truth table or output
folder is a ClusteringError naming the problem (one stderr line and exit status 2 from
``handover cluster``), never a traceback and never a silent wrong result."""
import warnings

import numpy as np
import pandas as pd
import pytest

from conftest import WORKSPACE
from handoverlib.clustering import (TABLE_FILES, ClusteringError, HandoverClustering, assign_objects,
                                    assignment_table, check_classes, check_output_folder, check_samples,
                                    read_classes, read_samples, write_clustering_tables)
from handoverlib.clustering.tables import clustering_tables
from handoverlib.frames.features import CLUSTERED_FEATURES
from handoverlib.workflow.cli import main
from test_cluster import OBJECTS, samples

SMALL_K = ["--k-min", "2", "--k-max", "3"]


@pytest.fixture
def table(rng) -> pd.DataFrame:
    """24 samples of 6 objects in 3 styles."""
    return samples(rng, per_object=4)


@pytest.fixture
def workspace(monkeypatch):
    monkeypatch.setenv("HANDOVER_WORKSPACE", str(WORKSPACE.root))


def cluster(capsys, *args) -> tuple[int, list[str]]:
    """``handover cluster ARGS`` -> exit status and the lines it wrote on stderr."""
    capsys.readouterr()
    status = main(["cluster", *map(str, args)])
    return status, capsys.readouterr().err.strip().splitlines()


def assert_refused(capsys, args, *words) -> str:
    """The command exits 2 with one stderr line holding every one of ``words``; that line."""
    status, err = cluster(capsys, *args)
    assert status == 2 and len(err) == 1, err
    for word in words:
        assert word in err[0], err[0]
    return err[0]


def truth_table() -> pd.DataFrame:
    return pd.DataFrame({"object": list(OBJECTS), "class": list(OBJECTS.values()), "training": True})


# ----------------------------------------------------------------------------- bad samples files
def csv_named_parquet(path, table):
    table.to_csv(path, index=False)


def zero_bytes(path, table):
    path.write_bytes(b"")


def binary_junk(path, table):
    path.write_bytes(bytes(range(256)) * 8)


def truncated_parquet(path, table):
    path.write_bytes(b"PAR1" + bytes(range(256)))


def parquet_named_csv(path, table):
    table.to_parquet(path)


def header_only(path, table):
    table.iloc[:0].to_csv(path, index=False)


def blank_lines(path, table):
    path.write_text("\n\n\n")


def ragged_csv(path, table):
    path.write_text("object,rotation_z\nhammer,0.1\npen,0.1,0.2,0.3\n")


def latin1_text(path, table):
    path.write_bytes("object,caf\xe9\n".encode("latin-1"))


def missing_feature(path, table):
    table.drop(columns="area_ratio").to_csv(path, index=False)


def _with(table, column, row, value):
    out = table.copy()
    out[column] = out[column].astype(object)
    out.loc[row, column] = value
    return out


def text_in_feature(path, table):
    _with(table, "area_ratio", 3, "abc").to_csv(path, index=False)


def nan_feature(path, table):
    _with(table, "area_ratio", 3, np.nan).to_csv(path, index=False)


def inf_feature(path, table):
    _with(table, "direction_x", 5, np.inf).to_parquet(path)


def huge_feature(path, table):
    _with(table, "distance_ratio", 2, 1e300).astype({"distance_ratio": float}).to_parquet(path)


def null_objects(path, table):
    out = table.copy()
    out.loc[:9, "object"] = None
    out.to_parquet(path)


def identical_samples(path, table):
    pd.DataFrame([table.iloc[0]] * 30).to_csv(path, index=False)


def text_in_grasp_width(path, table):
    table.assign(grasp_width="wide").to_csv(path, index=False)


BAD_FILES = [
    (csv_named_parquet, "s.parquet", ["named .parquet", "not a Parquet file"]),
    (zero_bytes, "s.parquet", ["empty (0 bytes)"]),
    (zero_bytes, "s.csv", ["empty (0 bytes)"]),
    (binary_junk, "s.csv", ["neither a Parquet file nor"]),
    (binary_junk, "s.parquet", ["not a Parquet file"]),
    (truncated_parquet, "s.parquet", ["not a readable Parquet file"]),
    (parquet_named_csv, "s.csv", ["name it .parquet"]),
    (header_only, "s.csv", ["no samples (no rows)"]),
    (blank_lines, "s.csv", ["no header row"]),
    (ragged_csv, "s.csv", ["not a readable CSV file"]),
    (latin1_text, "s.csv", ["UTF-8"]),
    (missing_feature, "s.csv", ["no column 'area_ratio'"]),
    (text_in_feature, "s.csv", ["column 'area_ratio'", "not a number", "'abc'", "row 3"]),
    (nan_feature, "s.csv", ["column 'area_ratio'", "NaN", "row 3"]),
    (inf_feature, "s.parquet", ["column 'direction_x'", "infinite", "row 5"]),
    (huge_feature, "s.parquet", ["column 'distance_ratio'", "cannot be scaled", "1e+300"]),
    (null_objects, "s.parquet", ["10 of 24 samples have no object"]),
    (identical_samples, "s.csv", ["all alike"]),
    (text_in_grasp_width, "s.csv", ["column 'grasp_width'", "not a number"]),
]


@pytest.mark.parametrize("write, name, words", BAD_FILES, ids=[f"{w.__name__}-{n}" for w, n, _ in BAD_FILES])
def test_a_bad_samples_file_is_a_named_error(tmp_path, table, workspace, capsys, write, name, words):
    path = tmp_path / name
    write(path, table)
    line = assert_refused(capsys, [path, "--out", tmp_path / "out", *SMALL_K], str(path), *words)
    assert line.startswith("handover cluster: ")
    with pytest.raises(ClusteringError) as caught:
        HandoverClustering(k_range=(2, 3), n_init=1).fit(read_samples(path))
    assert all(word in str(caught.value) for word in words if word != str(path)), caught.value
    assert not (tmp_path / "out").exists()                     # refused before anything was written


def test_a_missing_file_or_a_folder_is_not_a_samples_table(tmp_path, workspace, capsys):
    assert_refused(capsys, [tmp_path / "nope.csv", "--out", tmp_path / "out"], "no such samples table")
    assert_refused(capsys, [tmp_path, "--out", tmp_path / "out"], "not a regular file")
    with pytest.raises(ClusteringError, match="no such samples table"):
        read_samples(tmp_path / "nope.parquet")


# ----------------------------------------------------------------------------- k range
@pytest.mark.parametrize("options, words", [
    (["--k-min", "0"], ["--k-min 0", "at least 2"]),
    (["--k-min", "9", "--k-max", "3"], ["--k-min 9 is larger than --k-max 3"]),
    (["--k-max", "1"], ["--k-max 1", "at least 2"]),
    (["--k-min", "20"], ["--k-min 20 is larger than the profile's largest k"]),
    (["--k-min", "40", "--k-max", "50"], ["24 samples cannot be split into 40 or more clusters", "k_range=(40, 50)"]),
    ([*SMALL_K, "--k", "0"], ["--k 0", "at least 1"]),
    ([*SMALL_K, "--k", "99"], ["n_clusters=99", "only 24 distinct points"]),
])
def test_a_k_range_that_cannot_work_is_a_named_error(tmp_path, table, workspace, capsys, options, words):
    table.to_csv(tmp_path / "s.csv", index=False)
    assert_refused(capsys, [tmp_path / "s.csv", "--out", tmp_path / "out", *options], *words)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("k_range, message", [
    ((0, 3), "2 <= smallest <= largest"), ((9, 3), "2 <= smallest <= largest"), ((2.5, 3), "whole numbers"),
    ((True, 3), "whole numbers"), ("ab", "whole numbers"), (None, "give the smallest and the largest"),
    ((2, 3, 4), "give the smallest and the largest"), ((30, 40), "cannot be split"),
])
def test_the_estimator_checks_its_k_range(table, k_range, message):
    with pytest.raises(ClusteringError, match=message):
        HandoverClustering(k_range=k_range, n_init=1).fit(table)


@pytest.mark.parametrize("n_clusters", [0, -2, 2.5, True, "3"])
def test_the_estimator_checks_n_clusters(table, n_clusters):
    with pytest.raises(ClusteringError, match="n_clusters"):
        HandoverClustering(k_range=(2, 3), n_clusters=n_clusters, n_init=1).fit(table)


def test_the_sweep_stops_at_the_distinct_samples(rng, caplog):
    three = samples(rng, per_object=1).iloc[[0, 3, 5]]
    repeated = pd.concat([three] * 10, ignore_index=True)          # 30 samples, 3 distinct points
    with warnings.catch_warnings():
        warnings.simplefilter("error")                              # no k-means ConvergenceWarning
        model = HandoverClustering(k_range=(2, 8), n_init=1).fit(repeated)
    assert model.sweep_.k.max() == 3 and "stops at k=3" in caplog.text
    with pytest.raises(ClusteringError, match="only 3 distinct points"):
        HandoverClustering(k_range=(4, 8), n_init=1).fit(repeated)
    with pytest.raises(ClusteringError, match="all alike"):
        HandoverClustering(k_range=(2, 3)).fit(pd.concat([three.iloc[:1]] * 30, ignore_index=True))


@pytest.mark.parametrize("scale", [True, False])
def test_features_too_large_to_scale_or_cluster_are_named(rng, scale):
    X = rng.normal(size=(20, 5))
    X[4, 2] = 1e300 if scale else 1e200
    with pytest.raises(ClusteringError, match="too large|cannot be scaled"):
        HandoverClustering(k_range=(2, 3), scale=scale, n_init=1).fit(X)


def test_nan_in_a_dataframe_names_the_feature(table):
    with pytest.raises(ClusteringError, match="NaN.*'area_ratio'"):
        HandoverClustering(k_range=(2, 3)).fit(_with(table, "area_ratio", 0, np.nan).astype({"area_ratio": float}))
    with pytest.raises(ClusteringError, match="column 'area_ratio'.*not a number"):
        HandoverClustering(k_range=(2, 3)).fit(_with(table, "area_ratio", 0, "x"))


def test_objects_must_be_named_for_the_heat_map():
    with pytest.raises(ClusteringError, match="1 of 3 samples have no object"):
        assignment_table(pd.Series(["a", None, "b"]), np.array([0, 1, 0]), 2)
    with pytest.raises(ClusteringError, match="one per sample"):
        assignment_table(pd.Series(["a", "b"]), np.array([0, 1, 0]), 2)


# ----------------------------------------------------------------------------- truth tables
def binary_truth(path):
    path.write_bytes(bytes(range(256)) * 4)


def wrong_columns(path):
    pd.DataFrame({"name": ["hammer"], "kind": ["tool"]}).to_csv(path, index=False)


def empty_truth(path):
    path.write_bytes(b"")


def header_only_truth(path):
    path.write_text("object,class\n")


def garbage_training(path):
    truth_table().assign(training="maybe").to_csv(path, index=False)


def two_classes(path):
    pd.concat([truth_table(), truth_table().iloc[:1].assign(**{"class": "box"})]).to_csv(path, index=False)


def no_class(path):
    truth_table().assign(**{"class": [None, *list(OBJECTS.values())[1:]]}).to_csv(path, index=False)


def other_objects(path):
    pd.DataFrame({"object": ["spoon", "fork"], "class": ["tool", "tool"]}).to_csv(path, index=False)


BAD_TRUTH = [
    (binary_truth, ["neither a Parquet file nor"]),
    (wrong_columns, ["needs 'object' and 'class' columns", "'name'"]),
    (empty_truth, ["empty (0 bytes)"]),
    (header_only_truth, ["no (training) objects"]),
    (garbage_training, ["column 'training'", "'maybe'"]),
    (two_classes, ["'hammer' has two classes"]),
    (no_class, ["1 of 6 rows have no class"]),
    (other_objects, ["only 0 of the samples' 6 objects have a class"]),
]


@pytest.mark.parametrize("write, words", BAD_TRUTH, ids=[w.__name__ for w, _ in BAD_TRUTH])
def test_a_bad_truth_table_is_a_named_error(tmp_path, table, workspace, capsys, write, words):
    table.to_csv(tmp_path / "s.csv", index=False)
    truth = tmp_path / "truth.csv"
    write(truth)
    assert_refused(capsys, [tmp_path / "s.csv", "--out", tmp_path / "out", "--truth", truth, *SMALL_K],
                   str(truth), *words)
    with pytest.raises(ClusteringError):
        check_classes(read_classes(truth), table["object"], truth)


def test_truth_training_column_reads_true_and_false_text(tmp_path):
    truth = truth_table().assign(training=["True", "false", "1", "0", "yes", "No"])
    truth.to_csv(tmp_path / "truth.csv", index=False)
    assert read_classes(tmp_path / "truth.csv") == {"hammer": "tool", "knife": "tool", "glass": "container"}


# ----------------------------------------------------------------------------- output folder
def test_out_that_is_a_file_is_a_named_error(tmp_path, table, workspace, capsys):
    table.to_csv(tmp_path / "s.csv", index=False)
    (tmp_path / "file").write_text("not a folder")
    assert_refused(capsys, [tmp_path / "s.csv", "--out", tmp_path / "file", *SMALL_K],
                   str(tmp_path / "file"), "an existing file, not a folder")
    assert_refused(capsys, [tmp_path / "s.csv", "--out", tmp_path / "file" / "sub", *SMALL_K],
                   "a parent of the output folder")
    assert (tmp_path / "file").read_text() == "not a folder"


def test_writing_tables_into_a_file_or_over_a_folder_is_a_named_error(tmp_path, table):
    model = HandoverClustering(k_range=(2, 3), n_init=1).fit(table)
    heat = assignment_table(table["object"], model.labels_, model.k_)
    assignment = assign_objects(heat)
    (tmp_path / "file").write_text("x")
    with pytest.raises(ClusteringError, match="an existing file, not a folder"):
        write_clustering_tables(model, table, assignment, heat, tmp_path / "file")
    (tmp_path / "out" / TABLE_FILES["k_sweep"]).mkdir(parents=True)      # a folder where a table goes
    with pytest.raises(ClusteringError, match="cannot write the clustering table"):
        clustering_tables(model, table, assignment, heat).write(tmp_path / "out")
    assert check_output_folder(tmp_path / "new" / "folder") == tmp_path / "new" / "folder"
    assert not (tmp_path / "new").exists()                          # checking makes nothing


# ----------------------------------------------------------------------------- valid tables
@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_a_valid_small_table_still_clusters(tmp_path, table, workspace, capsys, suffix):
    path = tmp_path / f"samples{suffix}"
    table.to_parquet(path) if suffix == ".parquet" else table.to_csv(path, index=False)
    truth_table().to_csv(tmp_path / "truth.csv", index=False)
    status, err = cluster(capsys, path, "--out", tmp_path / "out", "--truth", tmp_path / "truth.csv", *SMALL_K)
    assert status == 0 and err == []
    assert {p.name for p in (tmp_path / "out").iterdir()} == set(TABLE_FILES.values())
    read = read_samples(path)
    assert read["object"].tolist() == table["object"].tolist()
    assert all(read[f].dtype == np.float64 for f in CLUSTERED_FEATURES)


def test_check_samples_converts_numbers_and_names(table):
    odd = table.assign(object=np.arange(len(table)) % 3, area_ratio=table["area_ratio"].astype(str),
                       rotation_z=pd.array((table["rotation_z"] * 1000).round().astype(int), dtype="Int64"))
    checked = check_samples(odd)
    assert checked["object"].tolist()[:3] == ["0", "1", "2"] and checked["area_ratio"].dtype == np.float64
    assert checked["rotation_z"].dtype == np.float64 and (odd.dtypes["area_ratio"] != np.float64)
    with pytest.raises(ClusteringError, match="is a DataFrame, not list"):
        check_samples(table.to_numpy().tolist())
    with pytest.raises(ClusteringError, match="'area_ratio' twice"):
        check_samples(pd.concat([table, table[["area_ratio"]]], axis=1))
    with pytest.raises(ClusteringError, match="holds bool values"):
        check_samples(table.assign(direction_x=True))
    with pytest.raises(ClusteringError, match="holds datetime"):
        check_samples(table.assign(direction_y=pd.Timestamp("2020-01-01")))
    with pytest.raises(ClusteringError, match="not a number.*True"):
        check_samples(_with(table, "area_ratio", 1, True))
    with pytest.raises(ClusteringError, match="1 of 24 samples have no object"):
        check_samples(_with(table, "object", 7, "  "))


# ----------------------------------------------------------------------------- property
VALUE_KINDS = ["float", "float", "float", "int", "numeric text", "text", "missing", "inf", "huge", "tiny",
               "bool", "date", "complex", "list", "constant", "nullable int", "category", "mixed"]
OBJECT_KINDS = ["names", "names", "names", "ints", "with none", "blank", "category", "mixed"]


def random_column(rng, kind: str, n: int):
    """A column of ``n`` values of one kind (hostile ones included)."""
    x = rng.normal(size=n)
    pick = {
        "float": lambda: x, "int": lambda: rng.integers(-3, 4, n), "numeric text": lambda: x.astype(str),
        "text": lambda: rng.choice(["a", "1.5", "", "nan", " 2 "], n),
        "missing": lambda: np.where(rng.random(n) < 0.3, np.nan, x), "inf": lambda: np.where(x > 1, np.inf, x),
        "huge": lambda: x * 1e300, "tiny": lambda: x * 1e-300, "bool": lambda: x > 0,
        "date": lambda: pd.date_range("2020-01-01", periods=n), "complex": lambda: x + 1j,
        "list": lambda: pd.Series([[v] for v in x], dtype=object), "constant": lambda: np.full(n, 0.5),
        "nullable int": lambda: pd.array([None if v > 1 else int(v * 10) for v in x], dtype="Int64"),
        "category": lambda: pd.Categorical(rng.choice(["0.1", "0.2"], n)),
        "mixed": lambda: pd.Series([v if i % 3 else str(v) if i % 2 else None for i, v in enumerate(x)], dtype=object),
    }
    return pick[kind]() if n else np.array([], dtype=float)


def random_objects(rng, kind: str, n: int):
    names = rng.choice(["hammer", "pen", "can", "box"], n)
    pick = {
        "names": lambda: names, "ints": lambda: rng.integers(0, 3, n),
        "with none": lambda: pd.Series([None if i == 0 else v for i, v in enumerate(names)], dtype=object),
        "blank": lambda: np.where(rng.random(n) < 0.2, "", names), "category": lambda: pd.Categorical(names),
        "mixed": lambda: pd.Series([i if i % 2 else v for i, v in enumerate(names)], dtype=object),
    }
    return pick[kind]() if n else np.array([], dtype=object)


def random_samples(rng) -> pd.DataFrame:
    n = int(rng.choice([0, 1, 2, 3, 5, 8, 12]))
    columns = {"object": random_objects(rng, str(rng.choice(OBJECT_KINDS)), n)}
    for feature in CLUSTERED_FEATURES:
        if rng.random() > 0.03:                                  # now and then a feature is missing
            columns[feature] = random_column(rng, str(rng.choice(VALUE_KINDS, p=_weights())), n)
    return pd.DataFrame(columns)


def _weights() -> np.ndarray:
    w = np.array([6.0 if k == "float" else 1.0 for k in VALUE_KINDS])
    return w / w.sum()


def test_any_samples_table_clusters_or_is_a_named_error(tmp_path):
    """Property (a seeded random search; Hypothesis is not installed): whatever the columns hold,
    clustering (the table as is, checked, or read back from a file) works or raises ClusteringError."""
    rng = np.random.default_rng(20240601)
    outcomes = {"clustered": 0, "refused": 0}
    for i in range(150):
        frame = random_samples(rng)
        for source in ("raw", "frame", "csv", "parquet"):
            try:
                table = _through(frame, source, tmp_path / f"t{i}")
                if table is None:
                    continue
                model = HandoverClustering(k_range=(2, 3), n_init=1).fit(table)
                assign_objects(assignment_table(table["object"], model.labels_, model.k_))
                outcomes["clustered"] += 1
            except ClusteringError:
                outcomes["refused"] += 1
            except Exception as exc:                             # noqa: BLE001 - the property under test
                pytest.fail(f"{type(exc).__name__} ({exc}) from a {source} of:\n{frame!r}")
    assert outcomes["clustered"] > 20 and outcomes["refused"] > 20, outcomes


def _through(frame: pd.DataFrame, source: str, stem) -> pd.DataFrame | None:
    """``frame`` as is, checked, or written to and read back from a file (None: it cannot be written)."""
    if source == "raw":
        return frame
    if source == "frame":
        return check_samples(frame)
    path = stem.with_suffix(f".{source}")
    try:
        frame.to_csv(path, index=False) if source == "csv" else frame.to_parquet(path)
    except Exception:                                            # noqa: BLE001 - pyarrow cannot store every frame
        return None
    return read_samples(path)
