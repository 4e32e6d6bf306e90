"""The thesis assets: the download path (served from the local copy on loopback), and the study adapter."""
import csv
import functools
import http.server
import threading

import pytest

from handoverlib.study.assets import AssetsError, assemble_study, download_thesis_assets, read_manifest
from handoverlib.study.layout import Study

pytestmark = pytest.mark.thesis_data


@pytest.fixture(scope="module")
def mirror(thesis_data, tmp_path_factory):
    """The author's repository layout, made of links to the local copy, served over HTTP on loopback."""
    root = tmp_path_factory.mktemp("mirror")
    for f in read_manifest():
        target = root / f.source
        target.parent.mkdir(parents=True, exist_ok=True)
        if not target.exists():
            target.symlink_to(thesis_data / f.path)
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(root))
    handler.log_message = lambda *a: None
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield root, f"http://127.0.0.1:{server.server_port}/"
    server.shutdown()


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_download_reproduces_the_local_copy(mirror, thesis_data, tmp_path):
    _, url = mirror
    dest = download_thesis_assets(tmp_path / "assets", url=url, progress=False)
    for f in read_manifest():
        assert (dest / f.path).read_bytes() == (thesis_data / f.path).read_bytes(), f.path
    # the two tables the repository lacks are rebuilt: labels by name, shots by detecting their tag
    assert _rows(dest / "test-images-sample" / "labels.csv") == _rows(thesis_data / "test-images-sample" / "labels.csv")
    assert _rows(dest / "captures" / "captures.csv") == _rows(thesis_data / "captures" / "captures.csv")


def test_a_corrupted_file_fails_its_checksum_naming_it(mirror, tmp_path):
    root, url = mirror
    victim = root / read_manifest()[0].source
    original = victim.resolve()
    victim.unlink()
    victim.write_bytes(original.read_bytes()[:-10] + b"0123456789")
    try:
        with pytest.raises(AssetsError, match=read_manifest()[0].path):
            download_thesis_assets(tmp_path / "assets", url=url, progress=False)
    finally:
        victim.unlink()
        victim.symlink_to(original)


def test_assets_read_as_a_study(thesis_data, tmp_path):
    study = Study.open(assemble_study(thesis_data, tmp_path / "study"))
    captures = study.captures("train")
    assert "unused object" not in captures and "unused-object" not in captures
    assert sum(len(v) for v in captures.values()) == 25          # 27 shots, 2 of the unused object
    assert len(captures["tube"]) == 4 and len(captures["bottle"]) == 1
    assert set(study.objects) == {2, 3, 4, 5, 12, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23}
    assert study.description["test_objects"][100] == ["beer glass", "B"]
    assert study.sessions == []
    assert not any((thesis_data / p).exists() for p in ("study.yaml", "prepared-test"))


def test_a_folder_that_is_not_the_assets_is_a_clear_error(tmp_path):
    with pytest.raises(AssetsError, match="make thesis-assets"):
        assemble_study(tmp_path, tmp_path / "study")
