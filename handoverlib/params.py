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
    "seed": ((int,), "seed of every random choice (the twin's too, unless study.seed says otherwise)"),
    "study": ((dict,), "settings of the synthetic twin (handoverlib.synth.SynthConfig)"),
    "study_dir": ((str, type(None)), "where the study lives; null: data/synthetic/<profile>, generated when missing"),
    "objects_dir": ((str, type(None)), "objects folder (objects.db + images); null: the study's; "
                                       "'thesis-data/...': inside the thesis's published assets"),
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


def resolve_path(value: str) -> Path:
    """A profile path: ``thesis-data/...`` inside the thesis assets, else relative to the repo."""
    if value == "thesis-data" or value.startswith("thesis-data/"):
        return thesis_data_dir() / value[len("thesis-data/"):]
    return REPO_ROOT / value


def resolve_study_dir(params: dict[str, Any], profile: str) -> Path:
    """The study folder of a profile (it may not exist yet: the twin is generated on demand)."""
    value = params.get("study_dir")
    return REPO_ROOT / "data" / "synthetic" / profile if value is None else resolve_path(value)


def synth_config(params: dict[str, Any]):
    """The twin's :class:`~handoverlib.synth.SynthConfig` of a profile (seed defaults to the profile's)."""
    from .synth import SynthConfig

    study = dict(params.get("study") or {})
    study.setdefault("seed", params.get("seed", 0))
    return SynthConfig.from_dict(study, "study")


def resolve_objects_dir(params: dict[str, Any], profile: str = "default") -> Path:
    """The objects folder a profile names (null: the study's ``objects/``)."""
    value = params.get("objects_dir")
    return resolve_study_dir(params, profile) / "objects" if value is None else resolve_path(value)


def check_data(params: dict[str, Any], profile: str) -> None:
    """Data folders a profile names must exist, except a synthetic study that will be generated."""
    if params.get("objects_dir") is not None:
        folder = resolve_objects_dir(params, profile)
        if not (folder / "objects.db").is_file():
            raise ProfileError(f"objects_dir: no objects.db in {folder}")
    if params.get("study_dir") is not None and "study" not in params:
        folder = resolve_study_dir(params, profile)
        if not (folder / "study.yaml").is_file():
            raise ProfileError(f"study_dir: no study.yaml in {folder}")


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
    if "study" in params:
        synth_config(params)
    check_data(params, path.stem)
    return params
