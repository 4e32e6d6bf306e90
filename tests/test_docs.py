"""The front door and the documents: a short README whose first screen says how to start, and no
file citing a document the repository does not hold."""
import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIRST_SCREEN = 50         # lines


def test_the_readme_is_short_and_its_first_screen_says_how_to_start():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 250
    first = "\n".join(lines[:FIRST_SCREEN])
    for needed in ("Prerequisites", "Python 3.11", "make figures PROFILE=ci", "make figures", "make test",
                   "docs/guide/own-recordings.md"):
        assert needed in first, needed


def _tracked_text_files() -> list[Path]:
    out = subprocess.run(["git", "-C", str(ROOT), "ls-files", "--cached", "--others", "--exclude-standard"],
                         capture_output=True, text=True, check=True).stdout.split()
    return [ROOT / f for f in out if Path(f).suffix in (".md", ".py", ".yaml", ".toml", ".txt", ".rst", "")
            and (ROOT / f).is_file()]


#: A document named in a file: a Markdown link's target, or a path ending in .md in prose or code.
DOCUMENT = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)|((?:\.\./|[\w./-]*/)?[\w.-]+\.md)\b")


def test_no_file_cites_a_document_the_repository_does_not_hold():
    missing = []
    for path in _tracked_text_files():
        text = path.read_text(errors="replace")
        for link, bare in DOCUMENT.findall(text):
            target = link or bare
            if re.match(r"[a-z]+://", target) or target.startswith("../shared/") or "<" in target:
                continue            # a web address; the data folder beside the repository (not a document of it)
            if link and not (target.endswith(".md") or "/" in target):
                continue            # a link to a page name that Sphinx resolves (api/index.rst)
            candidates = [path.parent / target, ROOT / target, ROOT / "docs" / target]
            if not any(c.exists() for c in candidates) and not target.startswith(("api/", "notebooks-ci/")):
                missing.append(f"{path.relative_to(ROOT)}: {target}")
    assert not missing, "\n".join(sorted(set(missing)))
