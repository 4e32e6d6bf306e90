import json
import subprocess
import sys

from handoverlib.workflow.cli import main
from handoverlib.imageio import write_image
from test_extract import background, patch_for, render


def test_extract_frame_prints_the_observation(tmp_path, synthetic_objects, synthetic_objects_dir, rng, capsys):
    obj = synthetic_objects[2]
    write_image(tmp_path / "frame.jpg", render(obj, 60, 0.7, rng, patch_for(obj, (60, 40))), mirrored=True)
    assert main(["extract-frame", str(tmp_path / "frame.jpg"), "--objects", str(synthetic_objects_dir)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["status"] == "observation" and data["object"] == "hammer"
    assert abs(data["rotation_degrees"] - 60) < 1
    assert len(data["features"]) == 13


def test_extract_frame_reports_a_rejection(tmp_path, synthetic_objects_dir, rng, capsys):
    write_image(tmp_path / "empty.jpg", background(rng))
    assert main(["extract-frame", str(tmp_path / "empty.jpg"), "--objects", str(synthetic_objects_dir)]) == 1
    assert json.loads(capsys.readouterr().out)["reason"] == "no-tag-in-roi"


def test_missing_objects_folder_is_a_clear_error(tmp_path, capsys):
    assert main(["extract-frame", str(tmp_path / "f.jpg"), "--objects", str(tmp_path / "nope")]) == 2
    assert "objects.db" in capsys.readouterr().err


def test_console_script_is_installed():
    out = subprocess.run([sys.executable, "-m", "handoverlib.workflow.cli", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and "handoverlib" in out.stdout


def notebook_files(source: str) -> set[str]:
    """The files a notebook's source writes itself through its Section (``nb``)."""
    import re

    tables = {f"{key}.csv" for key in re.findall(r'nb\.table\("([^"]+)"', source)}
    figure_data = {f"{key}.csv" for key in re.findall(r'nb\.figure\("([^"]+)"[^\n]*data=', source)}
    return tables | figure_data | set(re.findall(r'nb\.path\("([^"]+)"\)', source))


def test_cluster_writes_the_clustering_notebooks_file_names(tmp_path, rng, monkeypatch, capsys):
    from conftest import WORKSPACE
    from handoverlib.clustering.tables import TABLE_FILES
    from handoverlib.workflow.registry import ITEMS
    from test_cluster import samples

    monkeypatch.setenv("HANDOVER_WORKSPACE", str(WORKSPACE.root))
    samples(rng, per_object=10).to_csv(tmp_path / "samples.csv", index=False)
    profile = tmp_path / "small.yaml"
    profile.write_text("clustering: {k_range: [2, 5], rule: majority}\n")
    assert main(["cluster", str(tmp_path / "samples.csv"), "--out", str(tmp_path / "out"),
                 "--profile", str(profile)]) == 0
    written = {p.name for p in (tmp_path / "out").iterdir()}
    assert written == set(TABLE_FILES.values())
    sweep = (tmp_path / "out" / "fig4_2_k_sweep.csv").read_text().splitlines()
    assert sweep[0] == "k,inertia,mean_silhouette" and sweep[-1].startswith("5,")     # the profile's k_range
    assert main(["cluster", str(tmp_path / "samples.csv"), "--out", str(tmp_path / "k4"), "--profile", str(profile),
                 "--k-max", "4", "--k", "4"]) == 0                                  # the command line over it
    assert json.loads((tmp_path / "k4" / "choice.json").read_text())["k"] == 4
    # the notebook writes the same tables with the same function, and none of them under another name
    source = (WORKSPACE.notebooks / "02_clustering.py").read_text()
    assert "write_clustering_tables(" in source
    own = notebook_files(source)
    assert own & written <= {"choice.json"}
    registered = {f"{i.key}.csv" for i in ITEMS if i.section == "clustering" and i.kind == "table"}
    assert registered - own <= written
    keys = {i.key for i in ITEMS if i.section == "clustering"}        # the report's items (figures' numbers too)
    assert {name.rsplit(".", 1)[0] for name in written} - keys == {"choice", "clusterers_assignment", "cluster_settings"}
