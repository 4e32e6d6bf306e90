"""The report runner: stamps skip unchanged notebooks, a broken profile stops before any runs,
the comparison table (from the registry and the recorded results) and the index page."""
import json

import pandas as pd
import pytest

from handoverlib.errors import ProfileError
from handoverlib.workflow.comparison import comparison_table
from handoverlib.workflow.index_page import write_index
from handoverlib.workflow.registry import ReportItem
from handoverlib.workflow.runner import parameters_read, read_notebook, run_notebooks, stage_table
from handoverlib.workflow.workspace import Workspace

HEADER = """# %% tags=["parameters"]
profile = "tiny"
reports_dir = None
overrides = {}

# %%
from handoverlib.workflow.notebook import open_section
nb = open_section(profile, "SECTION", reports_dir=reports_dir, overrides=overrides)
"""


def _notebook(path, code):
    path.write_text(HEADER.replace("SECTION", path.stem.split("_", 1)[1]) + code + "\n")


@pytest.fixture()
def project(tmp_path):
    """A workspace of two tiny notebooks (one reads `seed`, one reads `clustering`), a study folder
    and a profile."""
    notebooks = tmp_path / "notebooks"
    notebooks.mkdir()
    (tmp_path / "params").mkdir()
    _notebook(notebooks / "01_seed.py", "nb.path('seed.txt').write_text(str(nb.settings.seed))")
    _notebook(notebooks / "02_k.py", "assert nb.settings.clustering.n_init > 2")
    study = tmp_path / "study"
    study.mkdir()
    (study / "study.yaml").write_text("name: tiny\n")
    elsewhere = tmp_path / "elsewhere"                     # an assembled study links its parts
    elsewhere.mkdir()
    (elsewhere / "frame.jpg").write_bytes(b"1")
    (study / "recordings").symlink_to(elsewhere, target_is_directory=True)
    profile = tmp_path / "params" / "tiny.yaml"

    def write(seed=0, n_init=10, extra=""):
        profile.write_text(f"description: tiny\nseed: {seed}\nstudy_dir: {study}\nclustering: {{n_init: {n_init}}}\n{extra}")
        return "tiny"
    write()
    return Workspace.at(tmp_path), tmp_path / "reports", write


def _status(runs):
    return dict(zip(stage_table(runs)["notebook"], stage_table(runs)["status"]))


def test_unchanged_notebooks_are_skipped_and_a_parameter_reruns_its_readers(project):
    workspace, reports, write = project
    first = run_notebooks(write(), workspace, reports, page=False)
    assert _status(first) == {"01_seed.py": "ran", "02_k.py": "ran"}
    assert (reports / "tiny" / "seed" / "seed.txt").read_text() == "0"
    assert _status(run_notebooks(write(), workspace, reports, page=False)) == {
        "01_seed.py": "unchanged", "02_k.py": "unchanged"}
    assert _status(run_notebooks(write(seed=1), workspace, reports, page=False)) == {
        "01_seed.py": "ran", "02_k.py": "unchanged"}
    assert (reports / "tiny" / "seed" / "seed.txt").read_text() == "1"
    assert _status(run_notebooks(write(seed=1, n_init=3), workspace, reports, page=False)) == {
        "01_seed.py": "unchanged", "02_k.py": "ran"}
    assert _status(run_notebooks(write(seed=1, n_init=3), workspace, reports, force=True, page=False)) == {
        "01_seed.py": "ran", "02_k.py": "ran"}


def test_only_the_chosen_notebooks_run_and_an_unknown_name_is_refused(project):
    from handoverlib.errors import HandoverError

    workspace, reports, write = project
    assert _status(run_notebooks(write(), workspace, reports, page=False, only=["k"])) == {
        "01_seed.py": "not selected", "02_k.py": "ran"}
    assert not (reports / "tiny" / "seed").exists()
    assert _status(run_notebooks(write(), workspace, reports, page=False, only=["01_seed.py", "02_k"])) == {
        "01_seed.py": "ran", "02_k.py": "unchanged"}
    with pytest.raises(HandoverError, match="no notebook 'clusters': choose from seed, k"):
        run_notebooks(write(), workspace, reports, page=False, only=["clusters"])


def test_a_changed_study_file_behind_a_link_or_a_lost_output_reruns(project, tmp_path):
    workspace, reports, write = project
    run_notebooks(write(), workspace, reports, page=False)
    (tmp_path / "elsewhere" / "frame.jpg").write_bytes(b"22")
    assert _status(run_notebooks(write(), workspace, reports, page=False)) == {
        "01_seed.py": "ran", "02_k.py": "ran"}
    (reports / "tiny" / "seed" / "seed.txt").unlink()
    assert _status(run_notebooks(write(), workspace, reports, page=False)) == {
        "01_seed.py": "ran", "02_k.py": "unchanged"}
    assert (reports / "tiny" / "seed" / "seed.txt").is_file()


def test_a_failing_notebook_names_itself_and_its_cell_and_reruns_next_time(project):
    from handoverlib.workflow.runner import NotebookFailed

    workspace, reports, write = project
    with pytest.raises(NotebookFailed, match=r"02_k.py, cell 3: AssertionError"):
        run_notebooks(write(n_init=2), workspace, reports, page=False)
    assert not (reports / "tiny" / ".stamps" / "02_k.json").exists()
    assert (reports / "tiny" / "02_k.ipynb").is_file()         # kept, with the error in it


def test_a_notebook_run_with_overrides_is_run_again_by_the_runner(project):
    from handoverlib.workflow.notebook import open_section

    workspace, reports, write = project
    run_notebooks(write(), workspace, reports, page=False)
    section = open_section("tiny", "seed", reports_dir=reports, overrides={"seed": 5}, workspace=workspace)
    section.path("seed.txt").write_text(str(section.settings.seed))         # as JupyterLab would
    assert _status(run_notebooks(write(), workspace, reports, page=False)) == {
        "01_seed.py": "ran", "02_k.py": "unchanged"}
    assert (reports / "tiny" / "seed" / "seed.txt").read_text() == "0"


def test_a_notebook_that_no_longer_applies_leaves_no_old_outputs(project):
    workspace, reports, write = project
    run_notebooks(write(), workspace, reports, page=False)
    notebook = workspace.notebooks / "01_seed.py"
    notebook.write_text("# ---\n# jupyter:\n#   handover:\n#     requires:\n#     - twin_dir\n# ---\n\n"
                        + notebook.read_text())
    runs = run_notebooks(write(), workspace, reports, page=False)
    assert _status(runs)["01_seed.py"] == "not applicable"
    assert not (reports / "tiny" / "seed").exists() and not (reports / "tiny" / "01_seed.ipynb").exists()


@pytest.mark.parametrize("extra, message", [
    ("sede: 1\n", "sede: unknown key"),
    ("classification: {epochs: many}\n", "classification.epochs must be int"),
    ("objects_dir: no/such/folder\n", "objects_dir: no objects.db"),
])
def test_a_broken_profile_fails_before_any_notebook_runs(project, extra, message):
    workspace, reports, write = project
    with pytest.raises(ProfileError, match=message):
        run_notebooks(write(extra=extra), workspace, reports, page=False)
    assert not (reports / "tiny").exists()


def test_parameters_read_looks_at_the_code_not_the_parameters_cell(project):
    workspace, _, _ = project
    names = {"seed", "clustering", "study_dir", "reports_dir"}
    assert parameters_read(read_notebook(workspace.notebooks / "01_seed.py"), names) == {"seed", "reports_dir"}
    assert parameters_read(read_notebook(workspace.notebooks / "02_k.py"), names) == {"clustering", "reports_dir"}


REFERENCE = {
    "clustering_results": {"chosen_k": 6, "elbow_range": [5, 8], "pca_variance_kept": 0.8,
                           "mean_silhouette_by_k": {5: 0.5, 6: 0.54}, "cluster_assignment": {"one": ["knife", "pen"]}},
    "classification": {"results": {"table_4_4": {"test": {"mean": 0.906}}},
                       "object_impact": {"table_4_9": {2: {"test": [0.8, 0.86, 0.841, 0.02]}}}},
}


def test_the_comparison_puts_ours_next_to_the_thesis_and_leaves_missing_numbers_empty(tmp_path):
    (tmp_path / "clustering").mkdir()
    (tmp_path / "clustering" / "results.json").write_text(json.dumps({
        "chosen_k": 5, "elbow_range": [4, 8], "mean_silhouette_by_k": {"5": 0.6, "6": 0.55},
        "object_cluster": {"knife": 2, "pen": 3}}))
    (tmp_path / "classification").mkdir()
    (tmp_path / "classification" / "results.json").write_text(json.dumps({"table_4_4": {"test": {"mean": 0.7}}}))
    table = comparison_table(tmp_path, REFERENCE).set_index("quantity")
    assert table.loc["chosen k", "ours"] == 5 and table.loc["chosen k", "difference"] == -1
    assert table.loc["elbow range", "ours"] == "[4, 8]" and table.loc["elbow range", "thesis"] == "[5, 8]"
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
