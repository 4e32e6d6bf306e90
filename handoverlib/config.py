"""Settings dataclasses built from plain mappings (a profile's sections), checked against their annotations.

Every stage's settings are a frozen dataclass: its fields are the schema. :func:`from_mapping`
turns a mapping (what YAML gives) into one, naming the key of any unknown key, wrong type or value
outside a ``Literal``'s choices in a :class:`~handoverlib.errors.ProfileError`. Nested dataclasses
are sections; ``tuple`` fields accept YAML lists; ``float`` fields accept integers (YAML reads
``1e-4`` as text: write ``1.0e-4``).
"""
from __future__ import annotations

import dataclasses
import functools
import math
import numbers
import operator
import types
import typing
from typing import Any, Literal, Mapping, TypeVar, Union

from handoverlib.errors import ProfileError, SettingsError

T = TypeVar("T")

#: Largest YAML file read (a profile, ``study.yaml``, ``session.yaml``), bytes.
MAX_YAML_BYTES = 1024 * 1024


def read_yaml_mapping(path, error: type[Exception] = ProfileError, limit: int = MAX_YAML_BYTES) -> dict:
    """A YAML file that must hold a mapping (an empty file is an empty one).

    Raises
    ------
    error
        Not a regular file or larger than ``limit`` bytes, not UTF-8, not YAML (the line is named)
        or not a mapping; the message names the file.
    """
    import yaml

    from handoverlib.imageio import read_bounded

    data = read_bounded(path, limit, error=error)
    try:
        value = yaml.safe_load(data.decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start})") from exc
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise error(f"{path}: not valid YAML{where}: {getattr(exc, 'problem', None) or exc}") from exc
    except RecursionError as exc:
        raise error(f"{path}: nested too deeply to read") from exc
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise error(f"{path}: must be a mapping of keys to values, not a {type(value).__name__}")
    return value


def from_mapping(cls: type[T], data: Mapping[str, Any] | None, where: str = "") -> T:
    """Build dataclass ``cls`` from ``data``; missing keys take the field's default.

    Parameters
    ----------
    cls : dataclass type
    data : mapping or None
        Keys are field names; None is an empty mapping.
    where : str
        The section's name, put before every key in an error (``"clustering"`` ->
        ``"clustering.k_range"``).

    Raises
    ------
    ProfileError
        An unknown key, a value of the wrong type, or a value outside a ``Literal``'s choices;
        the message names the key.
    """
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise SettingsError(f"{where or 'settings'}: a section is a mapping of keys to values, not {data!r}")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    values = {}
    for key, value in data.items():
        name = f"{where}.{key}" if where else str(key)
        if key not in known:
            raise SettingsError(f"{name}: unknown key (known: {', '.join(known)})")
        values[key] = convert(value, hints[key], name)
        check_bounds(values[key], known[key].metadata, name)
    return cls(**values)


#: Field metadata keys of numeric bounds: how each reads, and its test.
BOUNDS = {"min": (">=", operator.ge), "above": (">", operator.gt), "max": ("<=", operator.le),
          "below": ("<", operator.lt)}


def check_bounds(value: Any, metadata: Mapping, name: str) -> None:
    """A number (or each number of a list) finite and within the field's ``min``/``above``/
    ``max``/``below``."""
    numbers = value if isinstance(value, (list, tuple)) else [value]
    for number in numbers:
        if not isinstance(number, (int, float)) or isinstance(number, bool):
            continue
        if isinstance(number, float) and not math.isfinite(number):
            raise SettingsError(f"{name} must be a finite number, not {number!r}")
        for key, (sign, holds) in BOUNDS.items():
            if key in metadata and not holds(number, metadata[key]):
                raise SettingsError(f"{name} must be {sign} {metadata[key]}, not {value!r}")


def bounds_text(metadata: Mapping) -> str:
    """The bounds of a field in words (``>= 1``, ``>= 0, < 1``), empty when it has none."""
    return ", ".join(f"{sign} {metadata[key]}" for key, (sign, _) in BOUNDS.items() if key in metadata)


def convert(value: Any, hint: Any, name: str) -> Any:
    """``value`` checked against type ``hint`` (and converted: lists to tuples, ints to floats)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return value
    if origin in (Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        candidates = [a for a in args if a is not type(None)]
        if len(candidates) == 1:                # Optional[X]: X's own error names the key
            return convert(value, candidates[0], name)
        for arg in candidates:
            try:
                return convert(value, arg, name)
            except ProfileError:
                continue
        raise SettingsError(f"{name} must be {describe(hint)}, not {type(value).__name__} {value!r}")
    if origin is Literal:
        if value not in args:
            raise SettingsError(f"{name} must be one of {', '.join(map(repr, args))}, not {value!r}")
        return value
    if dataclasses.is_dataclass(hint):
        return value if isinstance(value, hint) else from_mapping(hint, value, name)
    if origin is tuple or hint is tuple:
        if not isinstance(value, (list, tuple)):
            raise SettingsError(f"{name} must be a list, not {type(value).__name__} {value!r}")
        if args and args[-1] is not Ellipsis and len(args) != len(value):
            raise SettingsError(f"{name} must be a list of {len(args)} values, not {value!r}")
        item_types = args[:1] * len(value) if args and args[-1] is Ellipsis else args or (Any,) * len(value)
        return tuple(convert(v, t, f"{name}[{i}]") for i, (v, t) in enumerate(zip(value, item_types)))
    if origin is list or hint is list:
        if not isinstance(value, (list, tuple)):
            raise SettingsError(f"{name} must be a list, not {type(value).__name__} {value!r}")
        return [convert(v, args[0], f"{name}[{i}]") for i, v in enumerate(value)] if args else list(value)
    if origin is dict or hint is dict:
        if not isinstance(value, Mapping):
            raise SettingsError(f"{name} must be a mapping, not {type(value).__name__} {value!r}")
        if not args:
            return dict(value)
        return {convert(k, args[0], f"{name} key"): convert(v, args[1], f"{name}.{k}") for k, v in value.items()}
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint in (int, float) and isinstance(value, numbers.Integral if hint is int else numbers.Real) \
            and not isinstance(value, bool):
        return value                    # NumPy's numbers too, from Python callers
    if isinstance(hint, type) and (not isinstance(value, hint) or (isinstance(value, bool) and hint is not bool)):
        raise SettingsError(f"{name} must be {describe(hint)}, not {type(value).__name__} {value!r}")
    return value


def describe(hint: Any) -> str:
    """A type annotation in words (``int or null``, ``one of 'a', 'b'``)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (Union, types.UnionType):
        return " or ".join(describe(a) for a in args)
    if origin is Literal:
        return "one of " + ", ".join(map(repr, args))
    if hint is type(None):
        return "null"
    if origin in (tuple, list) or hint in (tuple, list):
        return "a list" + (f" of {describe(args[0])}" if args else "")
    if dataclasses.is_dataclass(hint):
        return "a section"
    return getattr(hint, "__name__", str(hint))


@functools.lru_cache(maxsize=None)
def _schema(cls: type) -> tuple[tuple[str, Any, Mapping], ...]:
    """(name, type hint, metadata) of each init field of a settings dataclass (resolved once)."""
    hints = typing.get_type_hints(cls)
    return tuple((f.name, hints[f.name], f.metadata) for f in dataclasses.fields(cls) if f.init)


def validate(settings: Any, where: str = "") -> None:
    """Check every field of a settings dataclass against its annotation (type, ``Literal``
    choices, nested sections) and its metadata's bounds (``min``, ``above``, ``max``, ``below``).

    The values are checked, never changed (an ``int`` stays where a ``float`` is declared).

    Raises
    ------
    SettingsError
        The first field that fails, named ``<where>.<field>``.
    """
    prefix = where or _section_name(type(settings))
    for name, hint, metadata in _schema(type(settings)):
        value = getattr(settings, name)
        key = f"{prefix}.{name}" if prefix else name
        convert(value, hint, key)
        check_bounds(value, metadata, key)


def _section_name(cls: type) -> str:
    """How an error names a settings class's fields: its ``SECTION`` (the profile's key) if it has one."""
    return getattr(cls, "SECTION", "")


def bounded(default: Any, doc: str = "", **bounds) -> Any:
    """A settings field with ``default`` and numeric ``bounds`` (``min``, ``above``, ``max``,
    ``below``) that :func:`validate` checks, and an optional ``doc``."""
    return dataclasses.field(default=default, metadata={**bounds, **({"doc": doc} if doc else {})})


class Validated:
    """Base of every settings dataclass: its ``__post_init__`` runs :func:`validate`, so a value of
    the wrong type or out of bounds is a :class:`~handoverlib.errors.SettingsError` however the
    settings are built. A subclass with checks across fields adds them in :meth:`check`
    (raising :class:`~handoverlib.errors.SettingsError`)."""

    #: The profile key of the section (``"clustering"``), put before the field in an error; "" for none.
    SECTION: typing.ClassVar[str] = ""

    def __post_init__(self) -> None:
        validate(self)
        self.check()

    def check(self) -> None:
        """Checks across fields (none by default)."""


def to_mapping(settings: Any) -> dict[str, Any]:
    """A settings dataclass as plain data (tuples as lists), the inverse of :func:`from_mapping`."""
    def plain(value):
        if dataclasses.is_dataclass(value):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (list, tuple)):
            return [plain(v) for v in value]
        if isinstance(value, dict):
            return {k: plain(v) for k, v in value.items()}
        return value
    return plain(settings)
