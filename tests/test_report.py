"""The report runner: stamps skip unchanged notebooks, a broken profile stops before any runs,
the comparison table and the index page."""
import json

import nbformat
import pandas as pd
import pytest

from handoverlib.workflow.comparison import comparison_table
from handoverlib.errors import ProfileError
from handoverlib.workflow.index_page import ReportItem, write_index
from handoverlib.workflow.runner import parameters_read, run_notebooks, stage_table


def _notebook(path, code):
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    cell = nbformat.v4.new_code_cell("seed = 0\nclustering = {}\noutput_dir = ''")
    cell.metadata["tags"] = ["parameters"]
    nb.cells = [cell, nbformat.v4.new_code_cell(code)]
    nbformat.write(nb, path)


@pytest.fixture()
def project(tmp_path):
    """Two tiny notebooks (one reads `seed`, one reads `clustering`), a study folder and a profile."""
    notebooks = tmp_path / "notebooks"
    notebooks.mkdir()
    _notebook(notebooks / "01_seed.ipynb", "from pathlib import Path\nPath(output_dir).mkdir(parents=True, exist_ok=True)\n"
              "(Path(output_dir) / 'seed.txt').write_text(str(seed))")
    _notebook(notebooks / "02_k.ipynb", "assert clustering.get('n_init', 10) > 0")
    study = tmp_path / "study"
    study.mkdir()
    (study / "study.yaml").write_text("name: tiny\n")
    elsewhere = tmp_path / "elsewhere"                     # an assembled study links its parts
    elsewhere.mkdir()
    (elsewhere / "frame.jpg").write_bytes(b"1")
    (study / "recordings").symlink_to(elsewhere, target_is_directory=True)
    profile = tmp_path / "tiny.yaml"

    def write(seed=0, n_init=10, extra=""):
        profile.write_text(f"description: tiny\nseed: {seed}\nstudy_dir: {study}\nclustering: {{n_init: {n_init}}}\n{extra}")
        return profile
    write()
    return notebooks, tmp_path / "reports", write


def _status(runs):
    return dict(zip(stage_table(runs)["notebook"], stage_table(runs)["status"]))


def test_unchanged_notebooks_are_skipped_and_a_parameter_reruns_its_readers(project):
    notebooks, reports, write = project
    first = run_notebooks(str(write()), notebooks, reports, page=False)
    assert _status(first) == {"01_seed.ipynb": "ran", "02_k.ipynb": "ran"}
    assert (reports / "tiny" / "seed" / "seed.txt").read_text() == "0"
    assert _status(run_notebooks(str(write()), notebooks, reports, page=False)) == {
        "01_seed.ipynb": "unchanged", "02_k.ipynb": "unchanged"}
    assert _status(run_notebooks(str(write(seed=1)), notebooks, reports, page=False)) == {
        "01_seed.ipynb": "ran", "02_k.ipynb": "unchanged"}
    assert (reports / "tiny" / "seed" / "seed.txt").read_text() == "1"
    assert _status(run_notebooks(str(write(seed=1, n_init=3)), notebooks, reports, page=False)) == {
        "01_seed.ipynb": "unchanged", "02_k.ipynb": "ran"}
    assert _status(run_notebooks(str(write(seed=1, n_init=3)), notebooks, reports, force=True, page=False)) == {
        "01_seed.ipynb": "ran", "02_k.ipynb": "ran"}


def test_a_changed_study_file_behind_a_link_or_a_lost_output_reruns(project, tmp_path):
    notebooks, reports, write = project
    run_notebooks(str(write()), notebooks, reports, page=False)
    (tmp_path / "elsewhere" / "frame.jpg").write_bytes(b"22")
    assert _status(run_notebooks(str(write()), notebooks, reports, page=False)) == {
        "01_seed.ipynb": "ran", "02_k.ipynb": "ran"}
    (reports / "tiny" / "seed" / "seed.txt").unlink()
    assert _status(run_notebooks(str(write()), notebooks, reports, page=False)) == {
        "01_seed.ipynb": "ran", "02_k.ipynb": "unchanged"}
    assert (reports / "tiny" / "seed" / "seed.txt").is_file()


def test_a_failing_notebook_names_itself_and_its_cell_and_reruns_next_time(project):
    from handoverlib.workflow.runner import NotebookFailed

    notebooks, reports, write = project
    with pytest.raises(NotebookFailed, match=r"02_k.ipynb, cell 3: AssertionError"):
        run_notebooks(str(write(n_init=0)), notebooks, reports, page=False)
    assert not (reports / "tiny" / ".stamps" / "02_k.json").exists()
    assert (reports / "tiny" / "02_k.ipynb").is_file()         # kept, with the error in it


@pytest.mark.parametrize("extra, message", [
    ("sede: 1\n", "unknown key 'sede'"),
    ("classification: {epochs: many}\n", "classification.epochs must be int"),
    ("objects_dir: no/such/folder\n", "objects_dir: no objects.db"),
])
def test_a_broken_profile_fails_before_any_notebook_runs(project, extra, message):
    notebooks, reports, write = project
    with pytest.raises(ProfileError, match=message):
        run_notebooks(str(write(extra=extra)), notebooks, reports, page=False)
    assert not (reports / "tiny").exists()


def test_parameters_read_looks_at_the_code_not_the_parameters_cell(project):
    notebooks, _, _ = project
    names = {"seed", "clustering", "output_dir", "study_dir"}
    assert parameters_read(notebooks / "01_seed.ipynb", names) == {"seed", "output_dir"}
    assert parameters_read(notebooks / "02_k.ipynb", names) == {"clustering"}


REFERENCE = {
    "clustering_results": {"chosen_k": 6, "elbow_range": [5, 8], "pca_variance_kept": 0.8,
                           "mean_silhouette_by_k": {5: 0.5, 6: 0.54}, "cluster_assignment": {"one": ["knife", "pen"]}},
    "classification": {"results": {"table_4_4": {"test": {"mean": 0.906}}},
                       "object_impact": {"table_4_9": {2: {"test": [0.8, 0.86, 0.841, 0.02]}}}},
}


def test_the_comparison_puts_ours_next_to_the_thesis_and_leaves_missing_numbers_empty(tmp_path):
    (tmp_path / "clustering").mkdir()
    (tmp_path / "clustering" / "choice.json").write_text(json.dumps({"k": 5, "elbow_range": [4, 8]}))
    pd.DataFrame({"k": [5, 6], "mean_silhouette": [0.6, 0.55]}).to_csv(tmp_path / "clustering" / "fig4_2_k_sweep.csv",
                                                                      index=False)
    pd.DataFrame({"cluster": [2, 3]}, index=pd.Index(["knife", "pen"], name="object")).to_csv(
        tmp_path / "clustering" / "table4_2_assignment.csv")
    (tmp_path / "classification").mkdir()
    pd.DataFrame({"run": ["ours, leakage-free", "thesis"], "set": ["test", "test"], "mean": [0.7, 0.906]}).to_csv(
        tmp_path / "classification" / "table4_4_accuracy.csv", index=False)
    table = comparison_table(tmp_path, REFERENCE).set_index("quantity")
    assert table.loc["chosen k", "ours"] == 5 and table.loc["chosen k", "difference"] == -1
    assert table.loc["mean silhouette, k = 5 (Fig 4.2)", "difference"] == pytest.approx(0.1)
    assert table.loc["test accuracy, mean over folds (Table 4.4)", "ours"] == pytest.approx(0.7)
    assert pd.isna(table.loc["variance kept by the PCA (Table 4.1, Fig 4.1)", "ours"])       # not produced
    assert pd.isna(table.loc["test accuracy with 2 objects, mean (Table 4.9)", "ours"])
    assert table.loc["test accuracy with 2 objects, min (Table 4.9)", "thesis"] == 0.8
    assert table.loc["our clusters of the objects of thesis cluster 'one' (Table 4.2)", "ours"] == "knife: 2, pen: 3"
    assert comparison_table(tmp_path, None).empty


def test_the_index_shows_each_produced_item_with_the_thesis_figure(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (tmp_path / "a").mkdir()
    fig, _ = plt.subplots()
    fig.savefig(tmp_path / "a" / "fig.png")
    pd.DataFrame({"x": [1, 2]}).to_csv(tmp_path / "a" / "t.csv", index=False)
    thesis = tmp_path / "published"
    thesis.mkdir()
    (thesis / "pub.jpg").write_bytes(b"jpeg")
    items = (ReportItem("a", "fig", "Fig 1: ours", thesis=("pub",)), ReportItem("a", "t", "Table 1", "table"),
             ReportItem("a", "absent", "Fig 2: not produced"))
    page = write_index(tmp_path, profile="p", description="d", version="0", stages=pd.DataFrame({"notebook": ["n"]}),
                       comparison=pd.DataFrame(), thesis_figures=thesis, items=items).read_text()
    assert "Fig 1: ours" in page and "src='a/fig.png'" in page and "src='thesis-figures/pub.jpg'" in page
    assert "Table 1" in page and "Fig 2: not produced</figcaption><p class='missing'>not produced by this profile" in page
    assert (tmp_path / "thesis-figures" / "pub.jpg").read_bytes() == b"jpeg"
