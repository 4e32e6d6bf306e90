"""The package's layers and its import cycles, as import-linter checks them (pyproject.toml), and
what the image layer spares a caller: PyTorch."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LINT = Path(sys.executable).with_name("lint-imports")


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = {"PATH": str(LINT.parent), "PYTHONPATH": str(root), "HOME": str(root)}
    return subprocess.run([str(LINT), "--no-cache"], cwd=root, env=env, capture_output=True, text=True, timeout=300)


def test_the_import_contracts_hold():
    result = _lint(ROOT)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-2000:]
    assert "BROKEN" not in result.stdout


def _copy_of_the_package(tmp_path: Path) -> Path:
    shutil.copytree(ROOT / "handoverlib", tmp_path / "handoverlib", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path)
    return tmp_path


@pytest.mark.parametrize("module, line, broken", [
    # a library stage importing the application, inside a function (where cycles used to hide)
    ("frames/geometry.py", "def _back():\n    from handoverlib.workflow import cli\n", "layered"),
    # the image layer loading PyTorch through the learner
    ("rgbd/shape.py", "from handoverlib.classification import descriptors\n", "PyTorch"),
    # a cycle inside one package: the constants leaf importing a network
    ("classification/constants.py", "from handoverlib.classification import training\n", "cycles"),
])
def test_a_back_import_breaks_the_contracts(tmp_path, module, line, broken):
    root = _copy_of_the_package(tmp_path)
    with (root / "handoverlib" / module).open("a") as f:
        f.write("\n\n" + line)
    result = _lint(root)
    assert result.returncode != 0
    broken_lines = [l for l in result.stdout.splitlines() if l.rstrip().endswith("BROKEN")]
    assert any(broken in l for l in broken_lines), result.stdout[-3000:]


def test_the_transfer_stage_and_a_captures_segmentation_load_no_torch():
    code = """
import sys
import numpy as np
import handoverlib.transfer
from handoverlib.rgbd.capture import RGBDCapture
from handoverlib.rgbd.segmentation import SegmentationConfig
from handoverlib.transfer.predict import object_mask

depth = np.full((424, 512), 700.0, np.float32)
depth[180:240, 200:330] = 660.0                       # a bar 40 mm above the table
colour = np.full((424, 512, 3), 120, np.uint8)
colour[180:240, 200:330] = 40
mask = object_mask(RGBDCapture(colour, depth, "bar"), SegmentationConfig(), {})
assert mask[210, 265] > 0 and mask[50, 50] == 0, "the bar is segmented"
assert "torch" not in sys.modules, sorted(m for m in sys.modules if m.startswith("torch"))[:5]
print("ok")
"""
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-3000:]
