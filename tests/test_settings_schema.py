"""Every settings dataclass checks itself the same way, from a profile or from Python: types,
choices and bounds from its fields, one error (SettingsError), one suffix (``Config``)."""
import dataclasses
import importlib
import pkgutil
import typing

import pytest

import handoverlib
from handoverlib.config import Validated
from handoverlib.errors import ProfileError, SettingsError


def _settings_classes() -> list[type]:
    found = {}
    for info in pkgutil.walk_packages(handoverlib.__path__, "handoverlib."):
        if info.name.startswith("handoverlib.workflow.explore") or info.name.endswith("explorer_app"):
            continue                                   # widgets: need the explorer's extras
        module = importlib.import_module(info.name)
        for value in vars(module).values():
            if (isinstance(value, type) and dataclasses.is_dataclass(value) and value.__module__ == module.__name__
                    and value.__name__.endswith("Config")):
                found[value.__qualname__] = value
    return [found[name] for name in sorted(found)]


SETTINGS = _settings_classes()


def test_the_settings_classes_are_found():
    names = {cls.__name__ for cls in SETTINGS}
    assert {"ClassificationConfig", "TrainConfig", "AugmentConfig", "ExtractionConfig", "StudyExtractionConfig",
            "ClusteringConfig", "ExplorerConfig", "TransferConfig", "MaskConfig", "SegmentationConfig",
            "CaptureRigConfig", "SynthConfig", "ProfileConfig", "ClassificationSectionConfig"} <= names


def test_no_settings_class_is_named_otherwise():
    """One suffix: no dataclass of the package named ``*Settings`` (that word is the handover's)."""
    for info in pkgutil.walk_packages(handoverlib.__path__, "handoverlib."):
        if info.name.startswith("handoverlib.workflow.explore") or info.name.endswith("explorer_app"):
            continue
        module = importlib.import_module(info.name)
        named = [n for n, v in vars(module).items() if isinstance(v, type) and dataclasses.is_dataclass(v)
                 and v.__module__ == module.__name__ and n.endswith(("Settings", "Thresholds"))]
        assert not named, f"{info.name}: {named}"


@pytest.mark.parametrize("cls", SETTINGS, ids=lambda c: c.__name__)
def test_every_settings_class_runs_the_schema_check(cls):
    assert issubclass(cls, Validated)
    cls()                                                     # the defaults pass their own schema


def _field_of_type(cls, kind):
    hints = typing.get_type_hints(cls)
    return next((f for f in dataclasses.fields(cls) if f.init and hints[f.name] is kind), None)


@pytest.mark.parametrize("cls", SETTINGS, ids=lambda c: c.__name__)
def test_a_wrong_type_from_python_is_a_settings_error_naming_the_field(cls):
    field = _field_of_type(cls, int) or _field_of_type(cls, float) or _field_of_type(cls, bool)
    if field is None:
        pytest.skip(f"{cls.__name__} has no plain number or flag field")
    with pytest.raises(SettingsError, match=field.name):
        cls(**{field.name: "not a number"})


@pytest.mark.parametrize("cls", [c for c in SETTINGS if any("min" in f.metadata or "above" in f.metadata
                                                           for f in dataclasses.fields(c))], ids=lambda c: c.__name__)
def test_a_value_below_its_bound_from_python_is_a_settings_error(cls):
    field = next(f for f in dataclasses.fields(cls) if "min" in f.metadata or "above" in f.metadata)
    low = field.metadata.get("min", field.metadata.get("above"))
    hint = typing.get_type_hints(cls)[field.name]
    value = low - 1 if hint is int or typing.get_origin(hint) is tuple else low - 1.0
    if typing.get_origin(hint) is tuple:
        value = tuple(value for _ in getattr(cls(), field.name))
    with pytest.raises(SettingsError, match=field.name):
        cls(**{field.name: value})


def test_the_same_error_from_a_profile_mapping_and_from_python():
    from handoverlib.classification.config import ClassificationConfig
    from handoverlib.config import from_mapping

    with pytest.raises(SettingsError, match="classification.folds must be >= 2") as from_yaml:
        from_mapping(ClassificationConfig, {"folds": 1}, "classification")
    with pytest.raises(SettingsError, match="classification.folds must be >= 2") as from_python:
        ClassificationConfig(folds=1)
    assert str(from_yaml.value) == str(from_python.value)
    assert isinstance(from_python.value, (ProfileError, ValueError))   # what callers caught before
