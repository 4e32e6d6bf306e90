"""The clustering stage's input tables, read and checked: a samples table and a truth table.

:func:`read_samples` reads a samples table (``samples.parquet`` from ``handover extract``, or a CSV
of the same columns) and :func:`check_samples` checks one already in memory; :func:`read_classes`
reads an object -> class table (a twin's ``truth/objects.csv``) and :func:`check_classes` checks it
against the samples. Every problem is a :class:`~handoverlib.clustering.ClusteringError` naming the
file (when there is one) and the column: a file whose content is not what its name says (a CSV
named ``.parquet``), an empty or unreadable file, a missing column, a feature that is not a number,
NaN, infinite or too large to scale, a sample without an object. Nothing is dropped silently:
such samples are refused, to be fixed or dropped by whoever made the table.
"""
from __future__ import annotations

import codecs
from pathlib import Path

import numpy as np
import pandas as pd

from handoverlib.errors import ClusteringError
from handoverlib.frames.features import CLUSTERED_FEATURES

#: The first (and last) bytes of every Parquet file.
PARQUET_MAGIC = b"PAR1"

#: Columns that need not be present, but must hold numbers when they are (the class settings'
#: grasp shape, :func:`~handoverlib.clustering.cluster_settings`); NaN there means unknown.
OPTIONAL_NUMERIC = ("grasp_width", "grasp_height", "grasp_angle")

_TRUE, _FALSE = {"true", "1", "yes"}, {"false", "0", "no"}


# ----------------------------------------------------------------------------- files
def read_samples(path: str | Path, features=CLUSTERED_FEATURES) -> pd.DataFrame:
    """Read and check a samples table.

    Parameters
    ----------
    path : str or Path
        A Parquet file named ``.parquet``, or a UTF-8 CSV file under any other name.
    features : sequence of str
        The clustered features, which must be numbers (:data:`CLUSTERED_FEATURES` by default).

    Returns
    -------
    DataFrame
        The table as :func:`check_samples` returns it.

    Raises
    ------
    ClusteringError
        The file is missing, empty, not what its name says or unreadable, or its table fails
        :func:`check_samples`; the message names the file.
    """
    path = Path(path)
    return check_samples(read_table(path, "samples table"), features, source=path)


def read_table(path: Path, what: str) -> pd.DataFrame:
    """A Parquet (named ``.parquet``) or CSV (any other name) file as a DataFrame, unchecked.

    Parameters
    ----------
    path : Path
        The file.
    what : str
        What the file is, for the messages (``"samples table"``).

    Returns
    -------
    DataFrame

    Raises
    ------
    ClusteringError
        The file is missing, a folder, empty (0 bytes), named ``.parquet`` but not Parquet (or the
        other way round), binary but not Parquet, or cannot be parsed.
    """
    if _table_format(path, what) == "parquet":
        return _read_parquet(path, what)
    return _read_csv(path, what)


def _table_format(path: Path, what: str) -> str:
    """``"parquet"`` or ``"csv"``, from the file's first bytes, which must agree with its name."""
    head = _head(path, what)
    parquet, named_parquet = head.startswith(PARQUET_MAGIC), path.suffix.lower() == ".parquet"
    if named_parquet and not parquet:
        looks = "text (a CSV file? name it .csv)" if _is_text(head) else "not Parquet either"
        raise ClusteringError(f"{path}: the {what} is named .parquet but is not a Parquet file: it is {looks}")
    if parquet and not named_parquet:
        raise ClusteringError(f"{path}: the {what} is a Parquet file; name it .parquet to read it as one")
    if not parquet and not _is_text(head):
        raise ClusteringError(f"{path}: the {what} is neither a Parquet file nor a UTF-8 CSV text file")
    return "parquet" if parquet else "csv"


def _head(path: Path, what: str, size: int = 4096) -> bytes:
    """The first ``size`` bytes of an existing, non-empty regular file."""
    if not path.exists():
        raise ClusteringError(f"{path}: no such {what}")
    if not path.is_file():
        raise ClusteringError(f"{path}: the {what} is a folder or a special file, not a regular file")
    try:
        with path.open("rb") as f:
            head = f.read(size)
    except OSError as exc:
        raise ClusteringError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from exc
    if not head:
        raise ClusteringError(f"{path}: the {what} is empty (0 bytes)")
    return head


def _is_text(head: bytes) -> bool:
    """Whether the bytes start a UTF-8 text (no NUL byte; a character cut at the end is fine)."""
    if b"\x00" in head:
        return False
    try:
        codecs.getincrementaldecoder("utf-8")().decode(head, final=False)
    except UnicodeDecodeError:
        return False
    return True


def _read_parquet(path: Path, what: str) -> pd.DataFrame:
    import pyarrow as pa

    try:
        return pd.read_parquet(path)
    except (pa.ArrowException, OSError, ValueError, TypeError, NotImplementedError) as exc:
        raise ClusteringError(f"{path}: the {what} is not a readable Parquet file ({_reason(exc)})") from exc


def _read_csv(path: Path, what: str) -> pd.DataFrame:
    try:
        return pd.read_csv(path, encoding="utf-8-sig", low_memory=False)
    except pd.errors.EmptyDataError as exc:
        raise ClusteringError(f"{path}: the {what} has no header row (no columns)") from exc
    except (ValueError, OSError) as exc:            # ParserError and UnicodeDecodeError are ValueErrors
        raise ClusteringError(f"{path}: the {what} is not a readable CSV file ({_reason(exc)})") from exc


def _reason(exc: BaseException) -> str:
    """The first line of an exception's message, shortened."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


# ----------------------------------------------------------------------------- samples
def check_samples(samples: pd.DataFrame, features=CLUSTERED_FEATURES, source: str | Path | None = None) -> pd.DataFrame:
    """Check a samples table: what clustering it needs, or a named error.

    Parameters
    ----------
    samples : DataFrame
        One row per sample, with an ``object`` column and the clustered ``features``.
    features : sequence of str
        The clustered features (:data:`CLUSTERED_FEATURES` by default).
    source : str or Path, optional
        Where the table came from, to begin every message with.

    Returns
    -------
    DataFrame
        A copy with ``object`` as strings and every feature (and any of :data:`OPTIONAL_NUMERIC`)
        as float64; the other columns and the index unchanged.

    Raises
    ------
    ClusteringError
        Not a DataFrame; a missing or repeated column; no rows; a sample without an object (null
        or blank); a feature value that is not a number, is NaN or infinite, or is so large that
        the feature cannot be scaled (its variance overflows).
    """
    where = f"{source}: " if source is not None else ""
    if not isinstance(samples, pd.DataFrame):
        raise ClusteringError(f"{where}a samples table is a DataFrame, not {type(samples).__name__}")
    matrix = feature_matrix(samples, ["object", *features], where, numeric=list(features))
    if len(samples) == 0:
        raise ClusteringError(f"{where}the samples table has no samples (no rows)")
    out = samples.copy()
    out["object"] = _names(samples["object"], "object", where)
    for name in features:
        _check_finite(matrix[name], name, where)
        out[name] = matrix[name].to_numpy()
    _check_scalable(matrix[list(features)], where)
    for name in (c for c in OPTIONAL_NUMERIC if c in samples and c not in features):
        out[name] = _optional_numbers(samples, name, where)
    return out


def feature_matrix(frame: pd.DataFrame, columns, where: str = "", numeric=None) -> pd.DataFrame:
    """The ``columns`` of ``frame``, those in ``numeric`` (all by default) as float64 (NaN kept).

    Parameters
    ----------
    frame : DataFrame
    columns : sequence of str
        Columns that must be present, once each.
    where : str
        The beginning of every message (``"samples.csv: "``).
    numeric : sequence of str, optional
        Those of ``columns`` that must hold numbers (all of them when omitted).

    Returns
    -------
    DataFrame
        The columns, in the order given, with ``frame``'s index.

    Raises
    ------
    ClusteringError
        A column missing or present twice, or a value of a numeric column that is not a number.
    """
    _check_columns(frame, columns, where)
    numeric = list(columns) if numeric is None else list(numeric)
    out = frame[list(columns)].copy()
    for name in numeric:
        out[name] = numeric_column(frame[name], name, where)
    return out


def _check_columns(frame: pd.DataFrame, columns, where: str) -> None:
    present = list(frame.columns)
    missing = [c for c in columns if c not in present]
    if missing:
        shown = ", ".join(repr(c) for c in present[:8]) + (", ..." if len(present) > 8 else "")
        raise ClusteringError(f"{where}the samples table has no column {missing[0]!r} "
                              f"(its columns: {shown or 'none'})")
    twice = [c for c in columns if present.count(c) > 1]
    if twice:
        raise ClusteringError(f"{where}the samples table has the column {twice[0]!r} twice")


def numeric_column(values: pd.Series, name: str, where: str = "") -> np.ndarray:
    """A column as float64 (missing values as NaN), or a named error.

    Parameters
    ----------
    values : Series
        Numbers, or text or objects that are all numbers or missing.
    name : str
        The column's name, for the message.
    where : str
        The beginning of the message.

    Returns
    -------
    ndarray of float64

    Raises
    ------
    ClusteringError
        A value that is not a number (text, a date, True/False, a complex number...).
    """
    kind = values.dtype.kind
    if kind in "iuf":
        return values.to_numpy(dtype=np.float64, na_value=np.nan)
    if kind not in "OUS":
        raise ClusteringError(f"{where}column {name!r} holds {values.dtype} values, not numbers")
    objects = values.astype(object)
    numbers = pd.to_numeric(objects, errors="coerce")
    is_bool = objects.map(lambda v: isinstance(v, (bool, np.bool_)))
    bad = (numbers.isna() & objects.notna()) | is_bool
    if bad.any():
        raise ClusteringError(f"{where}column {name!r}: {_count(bad, 'value')} not a number "
                              f"(first {objects[bad].iloc[0]!r} at {_row(values, bad)})")
    return numbers.to_numpy(dtype=np.float64, na_value=np.nan)


def _names(values: pd.Series, column: str, where: str, rows: str = "samples") -> np.ndarray:
    """A column of names (objects, classes) as strings; a named error if a row has none."""
    names = values.astype(object).map(lambda v: None if _missing(v) else str(v).strip())
    bad = names.isna() | (names == "")
    if bad.any():
        raise ClusteringError(f"{where}{int(bad.sum())} of {len(values)} {rows} have no {column} (null or blank "
                              f"in column {column!r}, first at {_row(values, bad)}); give them one or drop them")
    return names.to_numpy(dtype=object)


def _missing(value) -> bool:
    """None, NaN, NA or NaT (a list or an array is a value, not a missing one)."""
    return bool(pd.api.types.is_scalar(value) and pd.isna(value))


def _check_finite(values: pd.Series, name: str, where: str) -> None:
    bad = ~np.isfinite(values.to_numpy())
    if bad.any():
        mask = pd.Series(bad, index=values.index)
        raise ClusteringError(f"{where}column {name!r}: {_count(mask, 'sample')} NaN, missing or infinite "
                              f"(first at {_row(values, mask)}); drop or fix them first")


def _check_scalable(matrix: pd.DataFrame, where: str) -> None:
    """Every feature's mean and variance must be finite (standardising needs them)."""
    with np.errstate(over="ignore", invalid="ignore"):
        values = matrix.to_numpy()
        ok = np.isfinite(values.mean(axis=0)) & np.isfinite(values.var(axis=0))
    if not ok.all():
        name = matrix.columns[int(np.argmin(ok))]
        largest = float(np.abs(matrix[name].to_numpy()).max())
        raise ClusteringError(f"{where}column {name!r}: values as large as {largest:.3g} cannot be scaled "
                              "(their variance overflows float64); fix or drop those samples")


def _optional_numbers(samples: pd.DataFrame, name: str, where: str) -> np.ndarray:
    """An optional column (:data:`OPTIONAL_NUMERIC`) as float64: numbers or NaN, never infinite."""
    if list(samples.columns).count(name) > 1:
        raise ClusteringError(f"{where}the samples table has the column {name!r} twice")
    values = numeric_column(samples[name], name, where)
    bad = np.isinf(values)
    if bad.any():
        mask = pd.Series(bad, index=samples.index)
        raise ClusteringError(f"{where}column {name!r}: {_count(mask, 'sample')} infinite "
                              f"(first at {_row(samples, mask)})")
    return values


def _count(mask: pd.Series, noun: str) -> str:
    n = int(mask.sum())
    return f"1 {noun} is" if n == 1 else f"{n} {noun}s are"


def _row(values, mask: pd.Series) -> str:
    """Where the first flagged row is: its index label (the row number of a file read as is)."""
    position = int(np.flatnonzero(mask.to_numpy())[0])
    return f"row {values.index[position]!r}"


# ----------------------------------------------------------------------------- truth
def read_classes(path: str | Path) -> dict[str, str]:
    """Read an object -> class table (a twin's ``truth/objects.csv``).

    Parameters
    ----------
    path : str or Path
        A CSV (or ``.parquet``) file with ``object`` and ``class`` columns, and optionally a
        ``training`` column (True/False, 1/0, yes/no): then only its training objects count.

    Returns
    -------
    dict of str to str
        Object -> class.

    Raises
    ------
    ClusteringError
        The file is missing, empty or unreadable (as :func:`read_table`); a column is missing;
        it has no rows (no training rows); an object or class is missing; an object has two
        classes; a ``training`` value is not true or false.
    """
    path = Path(path)
    table = read_table(path, "truth table")
    where = f"{path}: "
    if not {"object", "class"} <= set(table.columns):
        raise ClusteringError(f"{where}a truth table needs 'object' and 'class' columns "
                              f"(it has {', '.join(map(repr, list(table.columns)[:8])) or 'none'})")
    if "training" in table:
        table = table[_booleans(table["training"], "training", where)]
    if len(table) == 0:
        raise ClusteringError(f"{where}the truth table has no (training) objects")
    objects = _names(table["object"], "object", where, rows="rows")
    classes = _names(table["class"], "class", where, rows="rows")
    return _one_class_each(objects, classes, where)


def _booleans(values: pd.Series, name: str, where: str) -> np.ndarray:
    """True/False, 1/0 or yes/no (any case) as booleans; a named error for anything else."""
    if values.dtype.kind == "b":
        return values.to_numpy(dtype=bool)
    text = values.astype(object).map(lambda v: str(v).strip().lower() if not _missing(v) else "")
    bad = ~text.isin(_TRUE | _FALSE)
    if bad.any():
        raise ClusteringError(f"{where}column {name!r}: {values[bad].iloc[0]!r} is not true or false "
                              f"(at {_row(values, bad)})")
    return text.isin(_TRUE).to_numpy()


def _one_class_each(objects: np.ndarray, classes: np.ndarray, where: str) -> dict[str, str]:
    result: dict[str, str] = {}
    for obj, cls in zip(objects, classes):
        if result.setdefault(obj, cls) != cls:
            raise ClusteringError(f"{where}object {obj!r} has two classes, {result[obj]!r} and {cls!r}")
    return result


def check_classes(classes: dict[str, str], objects, source: str | Path | None = None) -> None:
    """Check that at least two of the samples' objects have a class (to compare clusters with).

    Parameters
    ----------
    classes : dict of str to str
        Object -> class (:func:`read_classes`).
    objects : iterable of str
        The samples' objects (``samples["object"]``).
    source : str or Path, optional
        Where the classes came from, to begin the message with.

    Raises
    ------
    ClusteringError
        Fewer than two of the objects have a class.
    """
    names = set(pd.unique(pd.Series(list(objects), dtype=object)))
    known = names & set(classes)
    if len(known) < 2:
        where = f"{source}: " if source is not None else ""
        raise ClusteringError(f"{where}only {len(known)} of the samples' {len(names)} objects have a class in "
                              "the truth table; comparing clusters with classes needs two")
