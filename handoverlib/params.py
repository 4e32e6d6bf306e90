"""Parameter profiles (``params/<name>.yaml``): loaded, validated, handed to the notebooks.

A profile is data: every notebook cell that does work reads its numbers from the injected
parameters. Unknown keys, wrong types and missing data folders are :class:`ProfileError` s naming
the key, raised before any notebook runs.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .errors import ProfileError
from .thesis import thesis_data_dir

REPO_ROOT = Path(__file__).resolve().parent.parent
PARAMS_DIR = REPO_ROOT / "params"

#: key -> (allowed types, description). ``None`` in the types admits null.
SCHEMA: dict[str, tuple[tuple[type, ...], str]] = {
    "description": ((str,), "one line saying what the profile is for"),
    "seed": ((int,), "seed of every random choice"),
    "objects_dir": ((str, type(None)), "objects folder (objects.db + images); null: the thesis's published objects"),
    "convention": ((str,), "feature conventions: corrected (the thesis text) or thesis-code"),
}


def profile_path(name_or_path: str | Path) -> Path:
    """``params/<name>.yaml`` for a profile name, or the path itself when it is a file."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml"):
        return path
    return PARAMS_DIR / f"{name_or_path}.yaml"


def validate(params: dict[str, Any], where: str = "profile") -> dict[str, Any]:
    """Check every key and type against :data:`SCHEMA`; return ``params``."""
    if not isinstance(params, dict):
        raise ProfileError(f"{where}: a profile is a mapping of keys to values")
    for key, value in params.items():
        if key not in SCHEMA:
            raise ProfileError(f"{where}: unknown key {key!r} (known: {', '.join(SCHEMA)})")
        types, _ = SCHEMA[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            names = " or ".join("null" if t is type(None) else t.__name__ for t in types)
            raise ProfileError(f"{where}: {key} must be {names}, not {type(value).__name__} {value!r}")
    if params.get("convention", "corrected") not in ("corrected", "thesis-code"):
        raise ProfileError(f"{where}: convention must be 'corrected' or 'thesis-code'")
    return params


def resolve_objects_dir(params: dict[str, Any]) -> Path:
    """The objects folder a profile names, checked to hold an ``objects.db``."""
    value = params.get("objects_dir")
    folder = thesis_data_dir() / "objects" if value is None else (REPO_ROOT / value)
    if not (folder / "objects.db").is_file():
        raise ProfileError(f"objects_dir: no objects.db in {folder}")
    return folder


def load_profile(name_or_path: str | Path) -> dict[str, Any]:
    """Read and validate a profile; the data folders it names must exist."""
    path = profile_path(name_or_path)
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in PARAMS_DIR.glob("*.yaml")))
        raise ProfileError(f"no profile {name_or_path!r} ({path}); known profiles: {known}")
    try:
        params = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ProfileError(f"{path}: not valid YAML: {exc}") from exc
    validate(params, str(path))
    resolve_objects_dir(params)
    return params
