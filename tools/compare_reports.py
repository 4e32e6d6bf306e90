"""Compare two report folders (``reports/<profile>`` of two commits): every CSV table and every
``results.json`` value, timing columns and keys left out. Prints each difference and their count;
exit status 1 when there is one.

    python tools/compare_reports.py OLD/reports/default reports/default
"""
import json
import sys
from pathlib import Path

import pandas as pd

TIMING = ("seconds", "time", "timing", "elapsed", "wall", "per_s", "_s")


def _untimed(value):
    """``value`` with every timing key left out, at any depth."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if not any(t in str(k).lower() for t in TIMING)}
    return [_untimed(v) for v in value] if isinstance(value, list) else value


def differences(a: Path, b: Path) -> list[str]:
    found = []
    for f in sorted(a.rglob("*.csv")):
        rel = f.relative_to(a)
        if rel.name in ("timings.csv", "stages.csv"):
            continue
        if not (b / rel).exists():
            found.append(f"missing {rel}")
            continue
        x, y = pd.read_csv(f), pd.read_csv(b / rel)
        drop = [c for c in x.columns if any(t in str(c).lower() for t in TIMING)]
        if not x.drop(columns=drop).equals(y.drop(columns=[c for c in drop if c in y.columns])):
            found.append(f"table {rel}")
    for f in sorted(a.rglob("results.json")):
        rel = f.relative_to(a)
        if not (b / rel).exists():
            found.append(f"missing {rel}")
            continue
        x, y = _untimed(json.loads(f.read_text())), _untimed(json.loads((b / rel).read_text()))
        found += [f"{rel}: {k}" for k in x if x[k] != y.get(k)]
    return found


if __name__ == "__main__":
    found = differences(Path(sys.argv[1]), Path(sys.argv[2]))
    print("\n".join(found) + f"\n{len(found)} differences")
    sys.exit(1 if found else 0)
