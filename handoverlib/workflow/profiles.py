"""Parameter profiles (``params/<name>.yaml``): one schema, loaded, validated, made ready to run.

The schema is :class:`ProfileConfig`: a dataclass per section (:class:`~handoverlib.synth.SynthConfig`
for ``study``, :class:`~handoverlib.clustering.ClusteringConfig`, :class:`ClassificationSectionConfig`),
types from the annotations and choices from ``Literal``. Whatever the entry point (the command
line, the runner, a notebook), an unknown key, a wrong type or a missing data folder is a
:class:`~handoverlib.errors.ProfileError` naming the key, raised before any work.

A profile may say ``extends: <profile>`` and list only what differs; sections are merged key by
key (``extends: default`` with ``classification: {epochs: 2}`` keeps every other key of default).
"""
from __future__ import annotations

import dataclasses
import inspect
import re
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal


from handoverlib.classification.config import ClassificationConfig
from handoverlib.clustering.settings import ClusteringConfig
from handoverlib.config import MAX_SEED, Validated, excerpt, from_mapping, read_yaml_mapping, to_mapping
from handoverlib.errors import ProfileError, SettingsError
from handoverlib.synth.study import SynthConfig
from handoverlib.transfer.learn import TransferConfig
from handoverlib.workflow.workspace import Workspace


@dataclass(frozen=True)
class ClassificationSectionConfig(ClassificationConfig):
    """The profile's ``classification:`` section: the stage's settings plus where its labels and
    extra test images come from (read by :mod:`handoverlib.workflow.pipeline`)."""

    classes: Literal["clustering", "thesis"] = field(default="clustering", metadata={
        "doc": "where the training labels come from: clustering (ours) or thesis (Table 4.2)"})
    prepared_test: str | None = field(default=None, metadata={
        "doc": "a folder of prepared RG-D test images with labels.csv added to the test set, "
               "e.g. thesis-data/test-images-sample"})

    def stage_config(self, weights: Path | None = None) -> ClassificationConfig:
        """The library's :class:`ClassificationConfig` (``weights`` resolved to a path)."""
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(ClassificationConfig)}
        if weights is not None:
            values["weights"] = str(weights)
        return ClassificationConfig(**values)


@dataclass(frozen=True)
class ProfileConfig(Validated):
    """Every key of a profile; see ``params/README.md`` (generated from these fields)."""

    description: str = field(default="", metadata={"doc": "one line saying what the profile is for"})
    seed: int = field(default=0, metadata={"min": 0, "max": MAX_SEED,
        "doc": "seed of every random choice (the twin's and the classifier's too, unless their section sets one)"})
    convention: Literal["corrected", "thesis-code"] = field(default="corrected", metadata={
        "doc": "feature definitions: corrected (the thesis's text) or thesis-code (its author's code)"})
    observation: Literal["tag", "tagless"] = field(default="tag", metadata={
        "doc": "how the extraction finds each frame's object: tag (its AprilTag, the thesis's way) or tagless "
               "(from the reference objects' photographs, no tag needed: handoverlib.frames.tagless)"})
    study_dir: str | None = field(default=None, metadata={
        "doc": "the study to run on; null: data/synthetic/<profile>, generated from `study` when missing"})
    assets_dir: str | None = field(default=None, metadata={
        "doc": "the thesis's published assets (thesis-data, or data/thesis-assets after `make thesis-assets`); "
               "set: the study is assembled from them, its missing recordings rendered by the twin of `study` "
               "with the real objects"})
    objects_dir: str | None = field(default=None, metadata={
        "doc": "reference objects (objects.db + images); null: the study's; 'thesis-data/objects': the published ones"})
    scheduler: str | None = field(default=None, metadata={
        "doc": "where extraction and the twin run: null: processes on this machine; 'tcp://HOST:PORT': the "
               "workers of that Dask cluster (they must see the study's folder); 'local': a Dask LocalCluster"})
    study: SynthConfig | None = field(default=None, metadata={
        "doc": "the synthetic twin's knobs (null: the profile has no twin)"})
    clustering: ClusteringConfig = field(default_factory=ClusteringConfig, metadata={
        "doc": "the clustering stage"})
    classification: ClassificationSectionConfig = field(default_factory=ClassificationSectionConfig, metadata={
        "doc": "the classification stage"})
    new_objects: TransferConfig = field(default_factory=TransferConfig, metadata={
        "doc": "handover settings for new objects (`handover settings`, notebook 07)"})

    def check(self):
        from handoverlib.engine import EngineError, check_scheduler

        if self.observation == "tagless" and self.convention != "corrected":
            raise SettingsError("observation: tagless takes the corrected convention (thesis-code is the author's "
                                "tag detection)")
        if self.assets_dir is not None and self.study_dir is not None:
            raise SettingsError("assets_dir and study_dir: set one (assets_dir assembles the study)")
        if self.scheduler is not None:
            try:
                check_scheduler(self.scheduler)
            except EngineError as exc:
                raise SettingsError(f"scheduler: {exc}") from None


#: The schema's sections, for the generated documentation.
SECTIONS = {"study": SynthConfig, "clustering": ClusteringConfig, "classification": ClassificationSectionConfig,
            "new_objects": TransferConfig}


@dataclass(frozen=True)
class Profile:
    """A validated profile, placed in its workspace.

    Attributes
    ----------
    name : str
        The file's stem: names the profile's twin, extraction cache and report folders.
    path : Path
        The YAML file.
    settings : ProfileConfig
    values : dict
        The merged mapping (``extends`` resolved), as the profile page shows it.
    workspace : Workspace
    """

    name: str
    path: Path
    settings: ProfileConfig
    values: dict
    workspace: Workspace

    # ------------------------------------------------------------------ where its data is
    @property
    def twin_dir(self) -> Path | None:
        """The profile's synthetic twin (None when it has none)."""
        twin = self.settings.study is not None and (self.settings.study_dir is None or self.settings.assets_dir)
        return self.workspace.twin_dir(self.name) if twin else None

    @property
    def tagfree_twin_dir(self) -> Path | None:
        """The profile's twin rendered without tags (``study.tagged_objects`` false: the same
        sessions, poses and truth; :func:`prepare_tagfree_twin`); None when it has no twin."""
        return self.workspace.twin_dir(f"{self.name}-tagfree") if self.twin_dir is not None else None

    @property
    def study_dir(self) -> Path:
        """The study folder (it may not exist yet: see :func:`prepare_study`)."""
        s = self.settings
        if s.assets_dir:
            return self.workspace.assembled_study_dir(self.name)
        return self.workspace.twin_dir(self.name) if s.study_dir is None else self.workspace.resolve(s.study_dir)

    @property
    def objects_dir(self) -> Path:
        """The reference objects: ``objects_dir``, else the study's ``objects/``."""
        value = self.settings.objects_dir
        return self.study_dir / "objects" if value is None else self.workspace.resolve(value)

    @property
    def assets_dir(self) -> Path | None:
        return self.workspace.resolve(self.settings.assets_dir) if self.settings.assets_dir else None

    @property
    def prepared_test(self) -> Path | None:
        value = self.settings.classification.prepared_test
        return self.workspace.resolve(value) if value else None

    @property
    def weights(self) -> Path | None:
        value = self.settings.classification.weights
        return self.workspace.resolve(value) if value else None

    def extraction_dir(self, variant: str = "auto") -> Path:
        return self.workspace.extraction_dir(self.name, variant)

    @property
    def report_dir(self) -> Path:
        return self.workspace.report_dir(self.name)

    def classification_config(self) -> ClassificationConfig:
        """The classification stage's settings, weights resolved in the workspace."""
        return self.settings.classification.stage_config(self.weights)

    def named_paths(self) -> dict[str, Path]:
        """The folders and files the profile names besides the study (their contents are inputs)."""
        named = {"objects_dir": self.settings.objects_dir and self.objects_dir,
                 "prepared_test": self.prepared_test, "weights": self.weights}
        return {k: v for k, v in named.items() if v}


# ----------------------------------------------------------------------------- loading
def read_profile_values(path: Path, workspace: Workspace, _seen: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The profile's mapping with ``extends`` resolved (parents first, sections merged key by key)."""
    if not path.is_file():
        known = ", ".join(workspace.profile_names())
        raise ProfileError(f"no profile {path.stem!r} ({path}); known profiles: {known}")
    if path.resolve() in _seen:
        raise ProfileError(f"{path}: extends itself ({' -> '.join(p.stem for p in _seen)})")
    values = read_yaml_mapping(path, ProfileError)
    parent = values.pop("extends", None)
    if parent is None:
        return values
    if not isinstance(parent, str) or not parent.strip():
        raise ProfileError(f"{path}: extends must name a profile (a name in params/ or a .yaml file), "
                           f"not {excerpt(parent)}")
    named_file = Path(parent).suffix in (".yaml", ".yml")
    base_file = path.parent / parent if named_file else workspace.profile_file(parent)
    base = read_profile_values(base_file, workspace, (*_seen, path.resolve()))
    return merge(base, values)


def check_profile_name(path: Path) -> None:
    """A profile's name (its file's stem) names its twin, cache and report folders: letters,
    digits, ``-``, ``_`` and ``.`` only, starting with a letter or digit (``..yaml`` would name
    ``data/synthetic/.``)."""
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", path.stem) or path.suffix not in (".yaml", ".yml"):
        raise ProfileError(f"{path}: a profile is a .yaml file named with letters, digits, '-', '_' and '.', "
                           "starting with a letter or digit")


def merge(base: dict, override: dict) -> dict:
    """``override`` over ``base``, mappings merged key by key (a null section removes it)."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def settings_from_values(values: dict[str, Any], where: str = "") -> ProfileConfig:
    """Validate a profile's mapping into :class:`ProfileConfig`; the sections' seeds default to the profile's."""
    values = dict(values)
    seed = values.get("seed", 0)
    if "classification" not in values:
        values["classification"] = {}
    for section in ("study", "classification"):
        if isinstance(values.get(section), dict) and "seed" not in values[section]:
            values[section] = {**values[section], "seed": seed}
    try:
        return from_mapping(ProfileConfig, values)
    except ProfileError as exc:
        raise ProfileError(f"{where}: {exc}" if where else str(exc)) from None


def load_profile(name_or_path: str | Path, workspace: Workspace | None = None, *,
                 overrides: dict[str, Any] | None = None, check: bool = True) -> Profile:
    """Read, merge and validate a profile; with ``check``, the data folders it names must exist.

    Parameters
    ----------
    name_or_path : str or Path
        A name in ``params/`` or a YAML file.
    workspace : Workspace, optional
        Default: :meth:`Workspace.find` from the working directory.
    overrides : dict, optional
        Values merged over the file's (sections key by key), e.g. ``{"classification": {"epochs": 1}}``.
    """
    workspace = workspace or Workspace.find()
    path = workspace.profile_file(name_or_path)
    check_profile_name(path)
    if overrides is not None and not isinstance(overrides, dict):
        raise ProfileError(f"overrides must be a mapping of profile keys to values, e.g. "
                           f"{{'classification': {{'epochs': 1}}}}, not {type(overrides).__name__} {excerpt(overrides)}")
    values = read_profile_values(path, workspace)
    if overrides:
        settings_from_values(values, str(path))          # the file's own fault is the file's
        values = merge(values, overrides)
        where = f"overrides (over {path})"
    else:
        where = str(path)
    profile = Profile(path.stem, path, settings_from_values(values, where), values, workspace)
    if check:
        check_data(profile)
    return profile


def check_data(profile: Profile) -> None:
    """Data folders a profile names must exist, except a synthetic study that will be generated; a
    CUDA ``classification.device`` needs a GPU on this machine."""
    s = profile.settings
    if s.classification.device == "cuda":         # only CUDA needs PyTorch to check
        from handoverlib.classification.devices import device_unavailable

        problem = device_unavailable(s.classification.device)
        if problem:
            raise ProfileError(f"{profile.path}: classification.device: {problem}")
    if profile.prepared_test and not (profile.prepared_test / "labels.csv").is_file():
        raise ProfileError(f"classification.prepared_test: {profile.prepared_test / 'labels.csv'} does not exist")
    if profile.weights and not profile.weights.exists():
        raise ProfileError(f"classification.weights: {profile.weights} does not exist")
    if s.assets_dir:
        from handoverlib.study.assets import is_assets_folder
        if not is_assets_folder(profile.assets_dir):
            raise ProfileError(f"assets_dir: {profile.assets_dir} is not the thesis assets (objects/objects.db and "
                               "captures/registered/); `make thesis-assets` downloads them to data/thesis-assets")
    if s.objects_dir is not None and not (profile.objects_dir / "objects.db").is_file():
        raise ProfileError(f"objects_dir: no objects.db in {profile.objects_dir}")
    if s.study_dir is not None and not (profile.study_dir / "study.yaml").is_file():
        raise ProfileError(f"study_dir: no study.yaml in {profile.study_dir}")
    if s.study is not None and s.study.objects_source == "real" and profile.twin_dir is not None:
        if not (profile.workspace.thesis_data / "objects" / "objects.db").is_file():
            raise ProfileError(f"study.objects_source: 'real' needs the thesis objects at "
                               f"{profile.workspace.thesis_data / 'objects'}")


def report_lock(profile: Profile, output: Path | None = None):
    """The lock of the profile's report folder (:func:`~handoverlib.files.output_lock`): one run at a
    time writes ``reports/<profile>/`` (``handover figures``, ``handover train``); a second is a
    :class:`~handoverlib.errors.BusyError` naming the first. With ``output`` outside that folder, the
    lock of ``output``'s folder instead (a model file and the settings beside it)."""
    from handoverlib.files import LOCK_NAME, output_lock

    folder = profile.report_dir
    if output is not None and not Path(output).resolve().is_relative_to(folder.resolve()):
        output = Path(output)
        return output_lock(output.parent / LOCK_NAME, f"the model {output} and its settings")
    return output_lock(folder / LOCK_NAME, f"the report of profile {profile.name!r} ({folder})")


def prepare_study(profile: Profile, progress: bool = True) -> Path:
    """Make the profile's study ready: generate its twin when missing or stale, assemble the
    assets study when ``assets_dir`` is set; returns the study folder."""
    from handoverlib.synth.study import ensure_study

    twin = None
    if profile.twin_dir is not None:
        twin = ensure_study(profile.settings.study, profile.twin_dir, name=f"synthetic-{profile.name}",
                            progress=progress, real_objects=profile.workspace.thesis_data / "objects",
                            scheduler=profile.settings.scheduler)
    if profile.assets_dir is not None:
        from handoverlib.study.assets import assemble_study
        return assemble_study(profile.assets_dir, profile.study_dir, twin, name=profile.name)
    return profile.study_dir


def prepare_tagfree_twin(profile: Profile, progress: bool = True) -> Path | None:
    """The profile's tag-free twin (:attr:`Profile.tagfree_twin_dir`), generated when missing or
    stale; None when the profile has no twin."""
    from dataclasses import replace

    from handoverlib.synth.study import ensure_study

    if profile.tagfree_twin_dir is None:
        return None
    return ensure_study(replace(profile.settings.study, tagged_objects=False), profile.tagfree_twin_dir,
                        name=f"synthetic-{profile.name}-tagfree", progress=progress,
                        real_objects=profile.workspace.thesis_data / "objects", scheduler=profile.settings.scheduler)


# ----------------------------------------------------------------------------- documentation
def docstring_markdown(cls) -> str:
    """A settings class's description as Markdown: its docstring's paragraphs before the first
    numpydoc section (the fields are the table's), roles and literals made Markdown code."""
    lines = inspect.getdoc(cls).splitlines() if cls.__doc__ else []
    text = []
    for i, line in enumerate(lines):
        if i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"} and line.strip():
            break
        text.append(line)
    body = "\n".join(text).strip()
    body = re.sub(r":[a-z]+:`~?(?:[\w.]+\.)?([\w]+)`", r"`\1`", body)
    return body.replace("``", "`")


def schema_markdown() -> str:
    """The key tables of ``params/README.md``, from the schema's fields."""
    from handoverlib.config import bounds_text, describe

    def table(cls, prefix=""):
        rows = ["| key | type | default | meaning |", "|---|---|---|---|"]
        defaults = to_mapping(cls())
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            kind = describe(hints[f.name]).replace("|", "\\|")
            limits = bounds_text(f.metadata)
            kind += f" ({limits})" if limits else ""
            default = defaults[f.name]
            shown = ("section" if dataclasses.is_dataclass(hints[f.name]) or f.name in SECTIONS
                     else "`null`" if default is None else f"`{default!r}`")
            rows.append(f"| `{prefix}{f.name}` | {kind} | {shown} | {f.metadata.get('doc', '')} |")
        return "\n".join(rows)

    parts = ["## Top level", "", table(ProfileConfig)]
    for name, cls in SECTIONS.items():
        parts += ["", f"## `{name}:`", "", docstring_markdown(cls), "", table(cls, f"{name}.")]
    return "\n".join(parts) + "\n"
