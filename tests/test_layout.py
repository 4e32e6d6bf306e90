"""The package's layout holds: the library never imports the application layer, never prints and
knows no checkout; every notebook has one source (jupytext py:percent) that JupyterLab saves without
outputs or churn; every result a notebook saves is declared in the registry."""
import ast
import difflib
import re
import shutil

import pytest

from conftest import REPO
from handoverlib.workflow import registry
from handoverlib.workflow.runner import notebook_files, read_notebook, section_name

PACKAGE = REPO / "handoverlib"
LIBRARY = sorted(p for p in PACKAGE.rglob("*.py") if "workflow" not in p.relative_to(PACKAGE).parts)


def _imports(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def test_the_library_does_not_import_the_application_layer():
    offenders = {p.relative_to(REPO).as_posix(): sorted(m for m in _imports(ast.parse(p.read_text()))
                                                       if m.startswith("handoverlib.workflow"))
                 for p in LIBRARY}
    assert not {p: m for p, m in offenders.items() if m}, offenders
    assert len(LIBRARY) > 30


def test_the_library_never_prints_and_knows_no_checkout():
    for path in LIBRARY:
        tree = ast.parse(path.read_text())
        prints = [n.lineno for n in ast.walk(tree)
                  if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "print"]
        assert not prints, f"{path.relative_to(REPO)} prints (lines {prints}); log instead"
        text = path.read_text()
        assert not re.search(r"__file__\)?\.resolve\(\)\.parent\.parent|parents\[1\]", text), \
            f"{path.relative_to(REPO)} locates the checkout from its own file"
        assert "params/" not in text.replace("``params/``", ""), f"{path.relative_to(REPO)} names params/"


def test_benchmarks_live_outside_the_package():
    assert not list(PACKAGE.rglob("bench*.py")) and (REPO / "benchmarks" / "bench.py").is_file()


def test_the_stage_subpackages_export_what_their_docstrings_map():
    import importlib

    for name in ("frames", "study", "clustering", "classification", "synth", "transfer", "workflow"):
        module = importlib.import_module(f"handoverlib.{name}")
        assert module.__doc__ and module.__all__, name
        for export in module.__all__:
            assert export in dir(module), f"handoverlib.{name}.{export} is not offered to tab completion"
            assert hasattr(module, export), f"handoverlib.{name}.{export}"



def test_a_notebook_kernel_reads_its_profile_without_pytorch_or_scikit_learn():
    # what every notebook's first cell and the runner import; the stages load when they run
    import subprocess
    import sys

    code = ("import sys; from handoverlib.workflow.notebook import open_section; "
            "from handoverlib.workflow.profiles import load_profile; from handoverlib.workflow.workspace import Workspace; "
            f"load_profile('ci', Workspace.at({str(REPO)!r})); "
            "print(sorted(m for m in ('torch', 'sklearn') if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert loaded.strip() == "[]"

# ----------------------------------------------------------------------------- notebooks
NOTEBOOKS = notebook_files(REPO / "notebooks")


def test_each_notebook_has_one_source():
    folder = REPO / "notebooks"
    assert [p.name for p in NOTEBOOKS] == sorted(p.name for p in folder.iterdir() if p.suffix in (".py", ".ipynb"))
    assert len(NOTEBOOKS) == 10 and not list(folder.glob("*.ipynb"))
    assert not (REPO / "tools" / "make_notebooks.py").exists()


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_a_notebook_is_py_percent_with_a_parameters_cell_of_the_profile_name(path):
    import jupytext

    notebook = read_notebook(path)
    assert notebook.metadata["jupytext"]["text_representation"]["format_name"] == "percent"
    parameters = [c for c in notebook.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(parameters) == 1
    names = {t.targets[0].id for t in ast.parse(parameters[0].source).body}
    assert names == {"profile", "reports_dir", "overrides"}
    setup = notebook.cells[notebook.cells.index(parameters[0]) + 1]
    assert f'open_section(profile, "{section_name(path)}"' in setup.source
    assert not any(c.get("outputs") for c in notebook.cells)
    assert jupytext.writes(notebook, fmt="py:percent") == path.read_text()      # reading and writing is no change


@pytest.mark.parametrize("path", NOTEBOOKS[:3], ids=lambda p: p.stem)
def test_saving_from_jupyterlab_changes_only_the_edited_cell(path, tmp_path):
    """JupyterLab saves through jupytext's contents manager: outputs, execution counts and cell
    ids never reach the file, and an edited cell changes only its own lines."""
    from jupyter_server.services.contents.largefilemanager import LargeFileManager
    from jupytext.sync_contentsmanager import build_sync_jupytext_contents_manager_class

    shutil.copy(path, tmp_path / path.name)
    manager = build_sync_jupytext_contents_manager_class(LargeFileManager)(root_dir=str(tmp_path))
    notebook = manager.get(path.name, type="notebook")["content"]
    code = [c for c in notebook.cells if c.cell_type == "code"]
    for i, cell in enumerate(code):
        cell.outputs = [{"output_type": "stream", "name": "stdout", "text": "output\n"}]
        cell.execution_count = i + 1
    code[-1].source += "\nprint('an analyst was here')"
    manager.save({"type": "notebook", "format": "json", "content": notebook}, path.name)
    diff = [line for line in difflib.unified_diff(path.read_text().splitlines(),
                                                  (tmp_path / path.name).read_text().splitlines(), lineterm="", n=0)
            if line[:1] in "+-" and not line.startswith(("+++", "---"))]
    assert diff == ["+print('an analyst was here')"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]       # no paired .ipynb appears


# ----------------------------------------------------------------------------- the registry
SAVES = re.compile(r"nb\.(figure|table)\(f?\"([\w{}]+)\"")


def test_every_result_a_notebook_saves_is_declared_once():
    keys = [item.key for item in registry.ITEMS]
    assert len(keys) == len(set(keys))
    declared = set()
    for path in NOTEBOOKS:
        for kind, key in SAVES.findall(path.read_text()):
            keys = [key.replace("{name}", n) for n in ("hammer", "cup")] if "{name}" in key else [key]
            for key in keys:
                item = registry.item(key, section_name(path))
                assert item.kind == kind, (path.name, key)
                declared.add(key)
    # notebook 02 writes its tables with the library's write_clustering_tables (as `handover cluster` does)
    from handoverlib.clustering.tables import TABLE_FILES

    for name in TABLE_FILES.values():
        stem = name.rsplit(".", 1)[0]
        if any(item.key == stem for item in registry.ITEMS):
            assert registry.item(stem).section == "clustering"
            declared.add(stem)
    missing = {item.key for item in registry.ITEMS} - declared
    assert not missing, f"declared but saved by no notebook: {missing}"
    with pytest.raises(registry.RegistryError, match="not a report item"):
        registry.item("fig9_9")
    with pytest.raises(registry.RegistryError, match="belongs to section 'clustering'"):
        registry.item("fig4_1_pca_variance", "classification")


def test_every_comparison_reads_a_result_some_notebook_records():
    recorded = {}
    for path in NOTEBOOKS:
        tree = ast.parse(read_notebook(path).cells and "\n".join(
            c.source for c in read_notebook(path).cells if c.cell_type == "code" and not c.source.startswith("%")))
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "record":
                recorded.setdefault(section_name(path), set()).update(k.arg for k in node.keywords)
    for comparison in registry.COMPARISONS:
        assert comparison.ours.split(".")[0] in recorded.get(comparison.section, set()), comparison


def test_a_notebook_reruns_for_the_profile_keys_it_reads_and_no_others():
    """Stamps: the names a notebook's code uses (imports left out) and its declared ``handover.reads``."""
    from handoverlib.config import to_mapping
    from handoverlib.workflow.profiles import load_profile
    from handoverlib.workflow.runner import parameters_read
    from handoverlib.workflow.workspace import Workspace

    names = set(to_mapping(load_profile("default", Workspace.at(REPO)).settings))
    reads = {p.stem: parameters_read(read_notebook(p), names) for p in NOTEBOOKS}
    assert {stem for stem, keys in reads.items() if "classification" in keys} == {
        "03_classification", "04_object_impact", "07_new_object_settings"}
    assert {stem for stem, keys in reads.items() if "clustering" in keys} == {
        "01_extraction", "02_clustering", "03_classification", "04_object_impact", "05_explore_clusters",
        "06_text_vs_code", "07_new_object_settings", "08_tagless"}
    # every notebook whose samples come from the profile's extraction (its observation: tag or tagless)
    assert {stem for stem, keys in reads.items() if "observation" in keys} == {
        "01_extraction", "02_clustering", "03_classification", "04_object_impact", "05_explore_clusters",
        "07_new_object_settings"}
    # notebook 03 trains the final model and learns its settings; 07 reads them, and learns the
    # settings again when new_objects changed (pipeline.final_model)
    assert {stem for stem, keys in reads.items() if "new_objects" in keys} == {"07_new_object_settings"}
    assert "objects_dir" in reads["00_reference_objects"] and "convention" in reads["01_extraction"]


def test_a_notebook_that_uses_another_sections_outputs_reruns_after_it(tmp_path):
    """Notebook 07 reads notebook 03's final model (``handover.uses``): 03's new stamp makes 07's key new."""
    import json

    from handoverlib.workflow.runner import sections_used

    files = sorted(NOTEBOOKS)
    notebook = read_notebook(REPO / "notebooks" / "07_new_object_settings.py")
    assert sections_used(notebook, files, tmp_path) == {"section classification": ""}
    (tmp_path / ".stamps").mkdir()
    (tmp_path / ".stamps" / "03_classification.json").write_text(json.dumps({"key": "abc"}))
    assert sections_used(notebook, files, tmp_path) == {"section classification": "abc"}
    assert sections_used(read_notebook(REPO / "notebooks" / "02_clustering.py"), files, tmp_path) == {}


def test_a_stamp_covers_the_modules_a_notebook_runs_and_no_others():
    from handoverlib.workflow.runner import PACKAGE_DIR, _imports_of, module_closure

    def closure(stem):
        notebook = read_notebook(REPO / "notebooks" / f"{stem}.py")
        files = module_closure(_imports_of(c.source for c in notebook.cells if c.cell_type == "code"))
        return {p.relative_to(PACKAGE_DIR).as_posix() for p in files}

    clustering = closure("02_clustering")
    assert {"clustering/estimator.py", "clustering/tables.py", "workflow/registry.py", "workflow/pipeline.py",
            "frames/extract.py", "study/extraction.py"} <= clustering
    assert not {"workflow/runner.py", "workflow/cli.py", "workflow/index_page.py", "workflow/browser.py"} & clustering
    assert "classification/inference.py" in closure("03_classification")
    assert "synth/study.py" in closure("00_synthetic_study")           # through synth's lazy exports


def test_notebook_07_uses_03s_model_only_when_it_was_made_from_the_same_values(tmp_path, monkeypatch, ci_study):
    """``final_model`` reads the model notebook 03 wrote when its record (model.json) matches the
    profile's values and study; trains again when it does not; learns only the settings again when
    only ``new_objects`` changed."""
    from types import SimpleNamespace

    from handoverlib.classification import model_files
    from handoverlib.transfer import learn
    from handoverlib.workflow import pipeline
    from handoverlib.workflow.profiles import load_profile
    from handoverlib.workflow.workspace import Workspace

    workspace = Workspace.at(REPO)
    profile = load_profile("ci", workspace)
    calls = []
    monkeypatch.setattr(pipeline, "train_final_model", lambda *a, **k: calls.append("train") or "trained")
    monkeypatch.setattr(pipeline, "_learn_and_save_settings",
                        lambda *a: calls.append("learn") or ("learned", tmp_path / "settings.json"))
    saved = SimpleNamespace(class_objects={"A": ["hammer"]})
    monkeypatch.setattr(model_files, "load_model", lambda path: saved)
    monkeypatch.setattr(learn, "load_settings", lambda path: "read")

    assert pipeline.final_model(ci_study, profile, tmp_path) == "trained" and calls == ["train"]   # none there
    (tmp_path / "model.pt").write_bytes(b"a model")
    (tmp_path / "settings.json").write_text("{}")
    pipeline._write_provenance(tmp_path, pipeline.model_provenance(ci_study, profile))
    calls.clear()
    final = pipeline.final_model(ci_study, profile, tmp_path)
    assert (final.saved, final.settings, calls) == (saved, "read", [])                          # read
    tolerance = load_profile("ci", workspace, overrides={"new_objects": {"tolerance_deg": 31.0}})
    assert pipeline.final_model(ci_study, tolerance, tmp_path).settings == "learned" and calls == ["learn"]
    epochs = load_profile("ci", workspace, overrides={"classification": {"descriptor_epochs": 7}})
    assert pipeline.final_model(ci_study, epochs, tmp_path) == "trained" and calls[-1] == "train"
