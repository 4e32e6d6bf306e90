"""Parameter profiles (``params/<name>.yaml``): loaded, validated, handed to the notebooks.

A profile is data: every notebook cell that does work reads its numbers from the injected
parameters. Unknown keys, wrong types and missing data folders are :class:`ProfileError` s naming
the key, raised before any notebook runs.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from handoverlib.errors import ProfileError
from handoverlib.thesis import thesis_data_dir

REPO_ROOT = Path(__file__).resolve().parent.parent
PARAMS_DIR = REPO_ROOT / "params"

#: key -> (allowed types, description). ``None`` in the types admits null.
SCHEMA: dict[str, tuple[tuple[type, ...], str]] = {
    "description": ((str,), "one line saying what the profile is for"),
    "seed": ((int,), "seed of every random choice (the twin's too, unless study.seed says otherwise)"),
    "study": ((dict,), "settings of the synthetic twin (handoverlib.synth.SynthConfig)"),
    "study_dir": ((str, type(None)), "where the study lives; null: data/synthetic/<profile>, generated when missing"),
    "assets_dir": ((str, type(None)), "the thesis's published assets (thesis-data, or data/thesis-assets from "
                                      "`make thesis-assets`); set: the study is assembled from them, its missing "
                                      "recordings rendered by the twin of `study` with the real objects"),
    "objects_dir": ((str, type(None)), "objects folder (objects.db + images); null: the study's; "
                                       "'thesis-data/...': inside the thesis's published assets"),
    "convention": ((str,), "feature conventions: corrected (the thesis text) or thesis-code"),
    "clustering": ((dict,), "the clustering stage (keys in SECTIONS['clustering'])"),
    "classification": ((dict,), "the classification stage (keys in SECTIONS['classification'])"),
}

#: The keys of the profile's sections, checked like the top level (a wrong key names the section).
SECTIONS: dict[str, dict[str, tuple[tuple[type, ...], str]]] = {
    "clustering": {
        "n_components": ((int, float), "PCA components, or the share of variance to keep (0-1)"),
        "k_range": ((list,), "[smallest, largest] k of the k-means sweep"),
        "n_init": ((int,), "k-means restarts per k"),
        "rule": ((str,), "objects without a majority cluster: plurality (the thesis) or majority (unassigned)"),
    },
    "classification": {
        "copies_per_photo": ((int,), "augmented images made from each RG-D photograph"),
        "folds": ((int,), "cross-validation folds over the training objects' photographs"),
        "batch_size": ((int,), "images per optimisation step (thesis: 128)"),
        "learning_rate": ((float, int), "Adam's learning rate (thesis: 0.0001; YAML reads 1e-4 as text, write 1.0e-4)"),
        "epochs": ((int,), "passes over the training images per fold (thesis: 20)"),
        "dropout": ((float, int), "dropout of fc6 and fc7 (thesis: 0.5)"),
        "trainable": ((list, str), "layers that train: a list of names (thesis: [fc6, fc7, fc8, head]) or 'all'"),
        "weights": ((str, type(None)), "pretrained AlexNet weights file (bvlc_alexnet.npy or a torch state dict); "
                                       "null: from scratch"),
        "balance": ((str,), "class_and_object (the thesis) or objects (as many objects per class)"),
        "leakage_free": ((bool,), "folds split by source photograph (true) or the thesis's split (false)"),
        "device": ((str,), "cpu, cuda or auto"),
        "autocast": ((str,), "bfloat16, off or auto (bfloat16 where the CPU runs it faster)"),
        "impact_steps": ((list,), "object-impact study: numbers of object pairs to train on, e.g. [1, 2, 3, 4, 5]"),
        "init": ((str,), "initialisation of layers not loaded from weights: he (default) or krizhevsky"),
        "leave_one_object_out": ((bool,), "also score each training object with a network trained without it"),
        "classes": ((str,), "where the training labels come from: clustering (ours) or thesis (Table 4.2)"),
        "prepared_test": ((str, type(None)), "a folder of prepared RG-D test images with labels.csv added to "
                                             "the test set, e.g. thesis-data/test-images-sample"),
    },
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
    for section, keys in SECTIONS.items():
        _validate_section(params.get(section) or {}, keys, f"{where}: {section}")
    clustering = params.get("clustering") or {}
    k_range = clustering.get("k_range", [2, 15])
    if len(k_range) != 2 or not all(isinstance(k, int) for k in k_range) or not 2 <= k_range[0] <= k_range[1]:
        raise ProfileError(f"{where}: clustering.k_range must be [smallest, largest] with 2 <= smallest <= largest")
    if clustering.get("rule", "plurality") not in ("plurality", "majority"):
        raise ProfileError(f"{where}: clustering.rule must be 'plurality' or 'majority'")
    classification = params.get("classification") or {}
    choices = {"classes": ("clustering", "thesis"), "balance": ("class_and_object", "objects"),
               "device": ("cpu", "cuda", "auto"), "autocast": ("bfloat16", "off", "auto"),
               "init": ("he", "krizhevsky")}
    for key, allowed in choices.items():
        if key in classification and classification[key] not in allowed:
            raise ProfileError(f"{where}: classification.{key} must be one of {', '.join(allowed)}")
    return params


def _validate_section(section: dict[str, Any], keys: dict, where: str) -> None:
    for key, value in section.items():
        if key not in keys:
            raise ProfileError(f"{where}: unknown key {key!r} (known: {', '.join(keys)})")
        types, _ = keys[key]
        if not isinstance(value, types) or (isinstance(value, bool) and bool not in types):
            names = " or ".join(t.__name__ for t in types)
            raise ProfileError(f"{where}.{key} must be {names}, not {type(value).__name__} {value!r}")


def clustering_settings(params: dict[str, Any]) -> dict[str, Any]:
    """The profile's clustering section with defaults: ``HandoverClustering`` keywords plus ``rule``."""
    section = {"n_components": 3, "k_range": [2, 15], "n_init": 10, "rule": "plurality",
               **(params.get("clustering") or {})}
    section["k_range"] = tuple(section["k_range"])
    return section


def resolve_path(value: str) -> Path:
    """A profile path: ``thesis-data/...`` inside the thesis assets, else relative to the repo."""
    if value == "thesis-data" or value.startswith("thesis-data/"):
        return thesis_data_dir() / value[len("thesis-data/"):]
    return REPO_ROOT / value


def resolve_study_dir(params: dict[str, Any], profile: str) -> Path:
    """The study folder of a profile (it may not exist yet: the twin is generated on demand).

    With ``assets_dir`` it is ``data/studies/<profile>``, assembled from the assets by
    :func:`prepare_study`; otherwise ``study_dir`` or the twin's ``data/synthetic/<profile>``.
    """
    if params.get("assets_dir"):
        return REPO_ROOT / "data" / "studies" / profile
    value = params.get("study_dir")
    return twin_dir(profile) if value is None else resolve_path(value)


def twin_dir(profile: str) -> Path:
    """Where a profile's synthetic twin is generated."""
    return REPO_ROOT / "data" / "synthetic" / profile


def prepare_study(params: dict[str, Any], profile: str, progress: bool = True) -> Path:
    """Make the profile's study ready: generate its twin when missing or stale, assemble the
    assets study when ``assets_dir`` is set; returns the study folder."""
    twin = None
    if "study" in params and (params.get("study_dir") is None or params.get("assets_dir")):
        from handoverlib.synth.study import ensure_study
        twin = ensure_study(synth_config(params), twin_dir(profile), name=f"synthetic-{profile}", progress=progress)
    if params.get("assets_dir"):
        from handoverlib.study.assets import assemble_study
        return assemble_study(resolve_path(params["assets_dir"]), resolve_study_dir(params, profile), twin,
                              name=profile)
    return resolve_study_dir(params, profile)


def synth_config(params: dict[str, Any]):
    """The twin's :class:`~handoverlib.synth.SynthConfig` of a profile (seed defaults to the profile's)."""
    from handoverlib.synth import SynthConfig

    study = dict(params.get("study") or {})
    study.setdefault("seed", params.get("seed", 0))
    return SynthConfig.from_dict(study, "study")


def resolve_objects_dir(params: dict[str, Any], profile: str = "default") -> Path:
    """The objects folder a profile names (null: the study's ``objects/``)."""
    value = params.get("objects_dir")
    return resolve_study_dir(params, profile) / "objects" if value is None else resolve_path(value)


def check_data(params: dict[str, Any], profile: str) -> None:
    """Data folders a profile names must exist, except a synthetic study that will be generated."""
    classification = params.get("classification") or {}
    for key, marker in (("prepared_test", "labels.csv"), ("weights", None)):
        value = classification.get(key)
        if value:
            path = resolve_path(value)
            if not (path / marker if marker else path).exists():
                raise ProfileError(f"classification.{key}: {path / marker if marker else path} does not exist")
    if params.get("assets_dir"):
        from handoverlib.study.assets import is_assets_folder
        folder = resolve_path(params["assets_dir"])
        if not is_assets_folder(folder):
            raise ProfileError(f"assets_dir: {folder} is not the thesis assets (objects/objects.db and "
                               "captures/registered/); `make thesis-assets` downloads them to data/thesis-assets")
        if params.get("study_dir") is not None:
            raise ProfileError("assets_dir and study_dir: set one (assets_dir assembles the study)")
    if params.get("objects_dir") is not None:
        folder = resolve_objects_dir(params, profile)
        if not (folder / "objects.db").is_file():
            raise ProfileError(f"objects_dir: no objects.db in {folder}")
    if params.get("study_dir") is not None:          # a named study is never generated: it must exist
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
