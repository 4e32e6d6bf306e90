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
