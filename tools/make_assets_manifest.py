"""Write handoverlib/study/thesis_assets.csv: each file of the thesis assets, its path in the author's
repository and its SHA-256, taken from a local copy (``../shared/thesis-data``).

Only paths and checksums are committed, never the files. ``captures/captures.csv`` and
``test-images-sample/labels.csv`` are not in the repository: the download rebuilds them.
"""
import csv
import hashlib
import sys
from pathlib import Path

from handoverlib.study.assets import MANIFEST
from handoverlib.workflow.workspace import Workspace

#: local folder -> folder in the author's repository
FOLDERS = {
    "objects": "data/objects",
    "captures/registered": "data/objects/registered",
    "captures/depth": "data/objects/depth",
    "captures/rgb": "data/objects/rgb",
    "test-images-sample": "img/results/bad-images/all",
    "figure-frames": "img/methods/handovers",
    "published-figures": "img/results",
}


def main(source: Path) -> None:
    rows = []
    for local, remote in FOLDERS.items():
        for path in sorted((source / local).iterdir()):
            if path.is_file() and path.suffix != ".csv":
                rows.append({"path": f"{local}/{path.name}", "source": f"{remote}/{path.name}",
                             "sha256": hashlib.sha256(path.read_bytes()).hexdigest()})
    with open(MANIFEST, "w", newline="") as f:
        writer = csv.DictWriter(f, ["path", "source", "sha256"])
        writer.writeheader()
        writer.writerows(rows)
    print(f"{len(rows)} files -> {MANIFEST}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Workspace.find(Path(__file__).parent).thesis_data)
