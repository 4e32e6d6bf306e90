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
import reprlib
import sys
import types
import typing
from typing import Any, Literal, Mapping, TypeVar, Union

from handoverlib.errors import ProfileError, SettingsError

T = TypeVar("T")

#: Largest YAML file read (a profile, ``study.yaml``, ``session.yaml``), bytes.
MAX_YAML_BYTES = 1024 * 1024


def read_yaml_mapping(path, error: type[Exception] = ProfileError, limit: int = MAX_YAML_BYTES) -> dict:
    """A YAML file that must hold a mapping (an empty file is an empty one).

    The file is read bounded (at most ``limit`` bytes), and its document is checked before it is
    built: at most :data:`MAX_YAML_DEPTH` levels deep and :data:`MAX_YAML_VALUES` values once its
    aliases are expanded (an alias chain, 1 KB of ``&a``/``*a``, can stand for billions of
    values), and no alias refers to the value it is part of.

    Raises
    ------
    error
        Not a regular file or larger than ``limit`` bytes, not UTF-8, not YAML (the line is named),
        nested too deeply, expanding past the bound, holding a number too long to read, or not a
        mapping; the message names the file.
    """
    from handoverlib.imageio import read_bounded

    data = read_bounded(path, limit, error=error)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{path}: not UTF-8 text (byte {exc.start})") from exc
    value = load_yaml(text, str(path), error)
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise error(f"{path}: must be a mapping of keys to values, not a {type(value).__name__}")
    return value


#: The deepest nesting of lists and mappings a YAML document may have.
MAX_YAML_DEPTH = 32
#: The most values (scalars, lists and mappings, each key too) a YAML document may stand for,
#: counting every use of an alias in full.
MAX_YAML_VALUES = 100_000


def load_yaml(text: str, where: str = "<yaml>", error: type[Exception] = ProfileError) -> Any:
    """One YAML document as plain data, its size and depth checked before it is built
    (see :func:`read_yaml_mapping`).

    Raises
    ------
    error
        Not YAML, nested deeper than :data:`MAX_YAML_DEPTH`, more than :data:`MAX_YAML_VALUES`
        values with its aliases expanded, an alias inside the value it names, or a number too long
        to read (Python's limit of 4300 digits).
    """
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)(text)
    try:
        try:
            node = loader.get_single_node()
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = f" at line {mark.line + 1}" if mark is not None else ""
            raise error(f"{where}: not valid YAML{line}: {_cut(getattr(exc, 'problem', None) or str(exc))}") \
                from None
        except RecursionError:
            raise error(f"{where}: nested too deeply to read (at most {MAX_YAML_DEPTH} levels)") from None
        if node is None:
            return None
        _check_yaml_node(node, where, error)
        try:
            return loader.construct_document(node)
        except yaml.YAMLError as exc:
            raise error(f"{where}: not valid YAML: {_cut(getattr(exc, 'problem', None) or str(exc))}") \
                from None
        except ValueError as exc:            # int(): more digits than Python converts (sys.get_int_max_str_digits)
            raise error(f"{where}: holds a number too long to read (more than {sys.get_int_max_str_digits()} "
                        "digits)") from None
    finally:
        loader.dispose()


def _check_yaml_node(root, where: str, error: type[Exception]) -> None:
    """The document under ``root`` within :data:`MAX_YAML_DEPTH` and :data:`MAX_YAML_VALUES`
    (each alias counted in full, at the depth it is used; each node measured once), with no alias
    inside itself."""
    import yaml

    measured: dict[int, tuple[int, int]] = {}        # node -> (values, levels) of the value it stands for
    open_nodes: set[int] = set()

    def measure(node, level: int) -> tuple[int, int]:
        key = id(node)
        if key in open_nodes:
            line = f" (line {node.start_mark.line + 1})" if node.start_mark is not None else ""
            raise error(f"{where}: an alias refers to the value it is part of{line}; write the value out")
        if key not in measured:
            if level > MAX_YAML_DEPTH:
                raise error(f"{where}: nested more than {MAX_YAML_DEPTH} levels deep")
            if isinstance(node, yaml.SequenceNode):
                children = node.value
            elif isinstance(node, yaml.MappingNode):
                children = [part for pair in node.value for part in pair]
            else:
                children = ()
            open_nodes.add(key)
            total, height = 1, 0
            for child in children:
                values, levels = measure(child, level + 1)
                total, height = total + values, max(height, levels + 1)
                if total > MAX_YAML_VALUES:
                    raise error(f"{where}: stands for more than {MAX_YAML_VALUES} values once its aliases (*name) "
                                "are expanded; write the values out, or use fewer aliases")
            open_nodes.discard(key)
            measured[key] = (total, height)
        if level + measured[key][1] > MAX_YAML_DEPTH:
            raise error(f"{where}: nested more than {MAX_YAML_DEPTH} levels deep")
        return measured[key]

    measure(root, 0)


#: The longest excerpt of a value an error message quotes, characters.
EXCERPT_CHARS = 60


class _ShortRepr(reprlib.Repr):
    """``repr`` cut short at every level (a few items of a list, a few levels deep), and an
    integer too long to print named by its size."""

    def __init__(self, limit: int):
        super().__init__()
        self.maxlevel, self.maxstring, self.maxother, self.maxlong = 3, limit, limit, limit
        self.maxlist = self.maxtuple = self.maxdict = self.maxset = self.maxfrozenset = self.maxdeque = 4

    def repr_int(self, x, level):
        if x.bit_length() > 200:
            return f"<an integer of about {int(x.bit_length() * 0.30103) + 1} digits>"
        return super().repr_int(x, level)


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """A short ``repr`` of ``value`` for an error message: at most ``limit`` characters, however
    large or deep the value (an alias bomb, a 5000-digit integer), computed without walking all of it."""
    try:
        text = _ShortRepr(limit).repr(value)
    except Exception:                     # noqa: BLE001 - a value whose repr fails is still named
        text = f"<a {type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _cut(text: str, limit: int = 120) -> str:
    """``text`` on one line, at most ``limit`` characters."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _key_name(key: Any) -> str:
    """A mapping key as an error names it: itself when a short printable string, else an excerpt."""
    return key if isinstance(key, str) and len(key) <= 40 and key.isprintable() else excerpt(key, 40)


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
        raise SettingsError(f"{where or 'settings'}: a section is a mapping of keys to values, not {excerpt(data)}")
    hints = typing.get_type_hints(cls)
    known = {f.name: f for f in dataclasses.fields(cls) if f.init}
    values = {}
    for key, value in data.items():
        name = f"{where}.{_key_name(key)}" if where else _key_name(key)
        if key not in known:
            raise SettingsError(f"{name}: unknown key (known: {', '.join(known)})")
        values[key] = convert(value, hints[key], name)
        check_bounds(values[key], known[key].metadata, name)
    return cls(**values)


#: Field metadata keys of numeric bounds: how each reads, and its test.
BOUNDS = {"min": (">=", operator.ge), "above": (">", operator.gt), "max": ("<=", operator.le),
          "below": ("<", operator.lt)}


#: The largest seed a setting takes (NumPy's and PyTorch's generators take any seed this size).
MAX_SEED = 2 ** 32 - 1

#: The largest whole number any setting holds (a seed, a count): what NumPy and PyTorch take.
MAX_INTEGER = 2 ** 63 - 1


def check_bounds(value: Any, metadata: Mapping, name: str) -> None:
    """A number (or each number of a list, or each value of a mapping) finite, a whole number
    within :data:`MAX_INTEGER`, and within the field's ``min``/``above``/``max``/``below``."""
    if isinstance(value, Mapping):
        items = [(f"{name}.{_key_name(k)}", v) for k, v in value.items()]
    elif isinstance(value, (list, tuple)):
        items = [(name, v) for v in value]
    else:
        items = [(name, value)]
    for where, number in items:
        if not isinstance(number, (int, float)) or isinstance(number, bool):
            continue
        if isinstance(number, float) and not math.isfinite(number):
            raise SettingsError(f"{where} must be a finite number, not {excerpt(number)}")
        for key, (sign, holds) in BOUNDS.items():
            if key in metadata and not holds(number, metadata[key]):
                raise SettingsError(f"{where} must be {sign} {metadata[key]}, not {excerpt(number)}")
        if isinstance(number, int) and abs(number) > MAX_INTEGER:
            raise SettingsError(f"{where}: {excerpt(number)} is beyond any setting's range (at most {MAX_INTEGER})")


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
        raise SettingsError(f"{name} must be {describe(hint)}, not {type(value).__name__} {excerpt(value)}")
    if origin is Literal:
        if value not in args:
            raise SettingsError(f"{name} must be one of {', '.join(map(repr, args))}, not {excerpt(value)}")
        return value
    if dataclasses.is_dataclass(hint):
        return value if isinstance(value, hint) else from_mapping(hint, value, name)
    if origin is tuple or hint is tuple:
        if not isinstance(value, (list, tuple)):
            raise SettingsError(f"{name} must be a list, not {type(value).__name__} {excerpt(value)}")
        if args and args[-1] is not Ellipsis and len(args) != len(value):
            raise SettingsError(f"{name} must be a list of {len(args)} values, not {excerpt(value)}")
        item_types = args[:1] * len(value) if args and args[-1] is Ellipsis else args or (Any,) * len(value)
        return tuple(convert(v, t, f"{name}[{i}]") for i, (v, t) in enumerate(zip(value, item_types)))
    if origin is list or hint is list:
        if not isinstance(value, (list, tuple)):
            raise SettingsError(f"{name} must be a list, not {type(value).__name__} {excerpt(value)}")
        return [convert(v, args[0], f"{name}[{i}]") for i, v in enumerate(value)] if args else list(value)
    if origin is dict or hint is dict:
        if not isinstance(value, Mapping):
            raise SettingsError(f"{name} must be a mapping, not {type(value).__name__} {excerpt(value)}")
        if not args:
            return dict(value)
        return {convert(k, args[0], f"{name} key"): convert(v, args[1], f"{name}.{k}") for k, v in value.items()}
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint in (int, float) and isinstance(value, numbers.Integral if hint is int else numbers.Real) \
            and not isinstance(value, bool):
        return value                    # NumPy's numbers too, from Python callers
    if isinstance(hint, type) and (not isinstance(value, hint) or (isinstance(value, bool) and hint is not bool)):
        raise SettingsError(f"{name} must be {describe(hint)}, not {type(value).__name__} {excerpt(value)}")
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
