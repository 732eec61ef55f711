"""Reading data sets for featsel: CSV and ARFF, with one-line errors.

Public functions
----------------
- :func:`read_table` reads a CSV or ARFF file into a :class:`Table`
  (numeric feature matrix, optional target column, the raw strings).
- :func:`write_table` writes selected feature columns (plus the target) as CSV,
  copying the original strings unchanged.
- :func:`default_data_dir` / :func:`load_dataset` find and load the shared UCI
  data sets (sonar, ionosphere, ecoli) without copying them into the repository.

How the target column is found (``target=None``)
------------------------------------------------
1. an explicit ``target`` name (must exist, else :class:`FeatselInputError`);
2. else a column named ``class`` (case-insensitive) if there is one;
3. else, for ARFF only, the last attribute if it is nominal (Weka's convention);
4. else there is no target and every column must be a numeric feature.

Checks (each raises :class:`FeatselInputError` with a message naming the file
and the problem): missing file, unparsable CSV/ARFF, ragged rows, non-numeric
feature columns, missing values (empty cell or ARFF ``?``), NaN or infinite
values, fewer than 2 rows, fewer than 2 feature columns, unknown target.
(Constant features are *not* an input error here; the selector handles them.)
"""

from __future__ import annotations

import csv
import io as _io
import math
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from featsel.errors import FeatselInputError

__all__ = [
    "Table",
    "read_table",
    "read_csv",
    "read_arff",
    "write_table",
    "default_data_dir",
    "load_dataset",
    "DATASETS",
]

#: The shared data sets of the paper (file stem in the data directory).
DATASETS = ("sonar", "ionosphere", "ecoli")

_MISSING = {"", "?"}


@dataclass
class Table:
    """A data set read from a file.

    Attributes
    ----------
    X : ndarray of shape (n_rows, n_features), float64
        The numeric feature columns, in file order (target excluded).
    y : ndarray of shape (n_rows,) of str, or None
        The target column as strings, or None when there is no target.
    feature_names : list of str
        Names of the feature columns (same order as the columns of ``X``).
    target_name : str or None
        Name of the target column, or None.
    raw_rows : list of list of str
        The original cell strings, one list per row, all columns.
    column_names : list of str
        Names of all columns in file order.
    source : str
        The path the table was read from (for messages).
    """

    X: np.ndarray
    y: np.ndarray | None
    feature_names: list[str]
    target_name: str | None
    raw_rows: list[list[str]] = field(repr=False)
    column_names: list[str] = field(repr=False)
    source: str = ""


# --------------------------------------------------------------------------- helpers


def _parse_float(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None


def _choose_target(column_names: list[str], target: str | None, source: str,
                   nominal_last: bool = False) -> int | None:
    if target is not None:
        if target in column_names:
            return column_names.index(target)
        lowered = [c.lower() for c in column_names]
        if lowered.count(target.lower()) == 1:
            return lowered.index(target.lower())
        shown = ", ".join(column_names[:8]) + (", ..." if len(column_names) > 8 else "")
        raise FeatselInputError(f"{source}: unknown target column {target!r} (columns: {shown})")
    lowered = [c.lower() for c in column_names]
    if "class" in lowered:
        return lowered.index("class")
    if nominal_last:
        return len(column_names) - 1
    return None


def _build_table(rows: list[list[str]], column_names: list[str], target_idx: int | None,
                 source: str) -> Table:
    n_cols = len(column_names)
    if len(set(column_names)) != n_cols:
        dup = next(c for c in column_names if column_names.count(c) > 1)
        raise FeatselInputError(f"{source}: duplicate column name {dup!r}")
    feat_idx = [k for k in range(n_cols) if k != target_idx]
    if len(rows) < 2:
        raise FeatselInputError(f"{source}: need at least 2 data rows, got {len(rows)}")
    if len(feat_idx) < 2:
        raise FeatselInputError(
            f"{source}: need at least 2 feature columns, got {len(feat_idx)}"
            + (f" (target column {column_names[target_idx]!r} excluded)" if target_idx is not None else "")
        )
    X = np.empty((len(rows), len(feat_idx)), dtype=np.float64)
    for r, row in enumerate(rows):
        line_no = r + 1
        for c, k in enumerate(feat_idx):
            cell = row[k].strip()
            if cell in _MISSING:
                raise FeatselInputError(
                    f"{source}: missing value in column {column_names[k]!r} (data row {line_no})"
                )
            value = _parse_float(cell)
            if value is None:
                raise FeatselInputError(
                    f"{source}: column {column_names[k]!r} is not numeric (data row {line_no}: {cell[:30]!r})"
                )
            if not math.isfinite(value):
                kind = "NaN" if math.isnan(value) else "infinite"
                raise FeatselInputError(
                    f"{source}: {kind} value in column {column_names[k]!r} (data row {line_no})"
                )
            X[r, c] = value
    y = None
    if target_idx is not None:
        labels = [row[target_idx].strip() for row in rows]
        for r, lab in enumerate(labels):
            if lab in _MISSING:
                raise FeatselInputError(
                    f"{source}: missing value in target column {column_names[target_idx]!r} "
                    f"(data row {r + 1})"
                )
        y = np.asarray(labels, dtype=str)
    return Table(
        X=X,
        y=y,
        feature_names=[column_names[k] for k in feat_idx],
        target_name=None if target_idx is None else column_names[target_idx],
        raw_rows=rows,
        column_names=list(column_names),
        source=source,
    )


def _read_text(path: str | os.PathLike) -> tuple[str, str]:
    source = str(path)
    p = Path(path)
    if not p.exists():
        raise FeatselInputError(f"{source}: no such file")
    if p.is_dir():
        raise FeatselInputError(f"{source}: is a directory, not a data file")
    try:
        data = p.read_bytes()
    except OSError as err:
        raise FeatselInputError(f"{source}: cannot read ({err.strerror or err})") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise FeatselInputError(f"{source}: not a text file (not valid UTF-8)") from None
    if "\x00" in text:
        raise FeatselInputError(f"{source}: not a text file (contains NUL bytes)")
    return text, source


# --------------------------------------------------------------------------- CSV


def read_csv(path: str | os.PathLike, target: str | None = None) -> Table:
    """Read a comma-separated file with a header row.

    The first row is the header unless every one of its cells is a number, in
    which case the columns are named ``f1 .. fn``.  See the module docstring for
    how the target column is chosen and which problems are reported.

    Parameters
    ----------
    path : str or path-like
        The CSV file.
    target : str or None, default=None
        Name of the target column (None: a column named ``class`` if present).

    Returns
    -------
    table : Table
    """
    text, source = _read_text(path)
    try:
        rows = [row for row in csv.reader(_io.StringIO(text), strict=True)]
    except csv.Error as err:
        raise FeatselInputError(f"{source}: unparsable CSV ({err})") from None
    rows = [row for row in rows if any(cell.strip() for cell in row)]
    if not rows:
        raise FeatselInputError(f"{source}: empty file, no header or data")
    header = [cell.strip() for cell in rows[0]]
    if all(_parse_float(c) is not None for c in header):
        column_names = [f"f{k + 1}" for k in range(len(header))]
        data = rows
    else:
        column_names = header
        data = rows[1:]
        if any(not c for c in column_names):
            raise FeatselInputError(f"{source}: empty column name in header (column {column_names.index('') + 1})")
    if len(column_names) < 2 and len(data) > 0 and len(data[0]) > 1:
        raise FeatselInputError(f"{source}: unparsable CSV (header has 1 column, rows have more)")
    if len(column_names) == 1:
        for sep, label in ((";", "semicolons"), ("\t", "tabs"), ("|", "bars")):
            if sep in rows[0][0]:
                raise FeatselInputError(f"{source}: unparsable CSV, only 1 column: fields must be separated by "
                                        f"commas, this file seems to use {label}")
    for r, row in enumerate(data):
        if len(row) != len(column_names):
            raise FeatselInputError(
                f"{source}: unparsable CSV, data row {r + 1} has {len(row)} fields, header has {len(column_names)}"
            )
    target_idx = _choose_target(column_names, target, source)
    return _build_table(data, column_names, target_idx, source)


# --------------------------------------------------------------------------- ARFF

_ATTR_RE = re.compile(r"""^@attribute\s+(?:'((?:[^'\\]|\\.)*)'|"((?:[^"\\]|\\.)*)"|(\S+))\s+(.+)$""",
                      re.IGNORECASE)


def _split_arff_values(line: str, source: str, line_no: int) -> list[str]:
    """Split one ARFF data line on commas, honouring single and double quotes."""
    try:
        fields = next(csv.reader([line], skipinitialspace=True, quotechar="'", strict=True))
    except (csv.Error, StopIteration) as err:
        raise FeatselInputError(f"{source}: unparsable ARFF data at line {line_no} ({err})") from None
    if any('"' in f for f in fields):
        try:
            fields = next(csv.reader([line], skipinitialspace=True, quotechar='"', strict=True))
        except (csv.Error, StopIteration) as err:
            raise FeatselInputError(f"{source}: unparsable ARFF data at line {line_no} ({err})") from None
    return [f.strip() for f in fields]


def read_arff(path: str | os.PathLike, target: str | None = None) -> Table:
    """Read a (dense) Weka ARFF file: numeric attributes plus nominal ones.

    Supported: ``@relation``, ``@attribute NAME numeric|real|integer|{a,b,..}``
    (names and values may be quoted), ``@data`` with comma-separated dense rows,
    ``%`` comments.  Not supported (reported as unparsable): sparse rows
    ``{..}``, relational attributes.  ``string`` and ``date`` attributes are
    allowed only as the target.  ``?`` is a missing value and is reported.

    Parameters
    ----------
    path : str or path-like
        The ARFF file.
    target : str or None, default=None
        Name of the target attribute (None: ``class`` if present, else the last
        attribute if it is nominal, else no target).

    Returns
    -------
    table : Table
    """
    text, source = _read_text(path)
    names: list[str] = []
    types: list[str] = []
    nominal_values: list[list[str] | None] = []
    in_data = False
    seen_relation = False
    rows: list[list[str]] = []
    for line_no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("%"):
            continue
        if not in_data:
            low = line.lower()
            if low.startswith("@relation"):
                seen_relation = True
            elif low.startswith("@attribute"):
                m = _ATTR_RE.match(line)
                if not m:
                    raise FeatselInputError(f"{source}: unparsable ARFF @attribute at line {line_no}")
                name = next(g for g in m.groups()[:3] if g is not None)
                kind = m.group(4).strip()
                if kind.startswith("{"):
                    if not kind.endswith("}"):
                        raise FeatselInputError(f"{source}: unparsable nominal attribute at line {line_no}")
                    values = _split_arff_values(kind[1:-1], source, line_no)
                    types.append("nominal")
                    nominal_values.append(values)
                else:
                    word = kind.split()[0].lower()
                    if word in ("numeric", "real", "integer"):
                        types.append("numeric")
                    elif word in ("string", "date"):
                        types.append(word)
                    else:
                        raise FeatselInputError(
                            f"{source}: unsupported ARFF attribute type {kind.split()[0]!r} at line {line_no}"
                        )
                    nominal_values.append(None)
                names.append(name)
            elif low.startswith("@data"):
                if not names:
                    raise FeatselInputError(f"{source}: unparsable ARFF, @data before any @attribute")
                in_data = True
            else:
                raise FeatselInputError(f"{source}: unparsable ARFF header at line {line_no}: {line[:40]!r}")
        else:
            if line.startswith("{"):
                raise FeatselInputError(f"{source}: sparse ARFF rows are not supported (line {line_no})")
            fields = _split_arff_values(line, source, line_no)
            if len(fields) != len(names):
                raise FeatselInputError(
                    f"{source}: unparsable ARFF, line {line_no} has {len(fields)} values, "
                    f"expected {len(names)}"
                )
            rows.append(fields)
    if not seen_relation or not in_data:
        missing = "@relation" if not seen_relation else "@data"
        raise FeatselInputError(f"{source}: unparsable ARFF (no {missing} section)")
    target_idx = _choose_target(names, target, source, nominal_last=(types and types[-1] == "nominal"))
    for k, (name, kind) in enumerate(zip(names, types, strict=True)):
        if k == target_idx:
            continue
        if kind != "numeric":
            raise FeatselInputError(f"{source}: attribute {name!r} is {kind}, features must be numeric")
    if target_idx is not None and nominal_values[target_idx] is not None:
        allowed = set(nominal_values[target_idx])
        for r, row in enumerate(rows):
            if row[target_idx] not in allowed and row[target_idx] not in _MISSING:
                raise FeatselInputError(
                    f"{source}: value {row[target_idx]!r} of {names[target_idx]!r} (data row {r + 1}) "
                    "is not one of its declared nominal values"
                )
    return _build_table(rows, names, target_idx, source)


# --------------------------------------------------------------------------- dispatch / writing


def _looks_like_arff(path: Path) -> bool:
    if path.suffix.lower() == ".arff":
        return True
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            for _ in range(50):
                line = fh.readline()
                if not line:
                    return False
                s = line.strip()
                if not s or s.startswith("%"):
                    continue
                return s.lower().startswith("@relation")
    except OSError:
        return False
    return False


def read_table(path: str | os.PathLike, target: str | None = None) -> Table:
    """Read a CSV or ARFF file (ARFF: ``.arff`` suffix or a first line ``@relation``).

    Parameters
    ----------
    path : str or path-like
        The data file.
    target : str or None, default=None
        Target column name; see the module docstring for the default rule.

    Returns
    -------
    table : Table

    Example
    -------
    >>> from featsel.io import read_table, default_data_dir
    >>> t = read_table(default_data_dir() / "ecoli.csv")      # doctest: +SKIP
    >>> t.X.shape, t.target_name                              # doctest: +SKIP
    ((336, 7), 'class')
    """
    p = Path(path)
    if p.is_file() and _looks_like_arff(p):
        return read_arff(p, target=target)
    return read_csv(path, target=target)


def write_table(table: Table, feature_indices, path: str | os.PathLike | None = None,
                include_target: bool = True) -> str:
    """Write the chosen feature columns (plus the target) as CSV.

    Cells are the original strings of the input file, unchanged.

    Parameters
    ----------
    table : Table
        As returned by :func:`read_table`.
    feature_indices : sequence of int
        Indices into ``table.feature_names`` (in the order to write).
    path : str, path-like or None
        Output file, written atomically (a complete temporary file in the same directory, then a
        rename; nothing is left on error); None returns the CSV text only.
    include_target : bool, default=True
        Append the target column (if the table has one).

    Returns
    -------
    text : str
        The CSV text that was written.
    """
    col_of = {name: k for k, name in enumerate(table.column_names)}
    cols = [col_of[table.feature_names[i]] for i in feature_indices]
    if include_target and table.target_name is not None:
        cols.append(col_of[table.target_name])
    buf = _io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow([table.column_names[k] for k in cols])
    for row in table.raw_rows:
        writer.writerow([row[k] for k in cols])
    text = buf.getvalue()
    if path is not None:
        from featsel.outputs import OutputSet

        with OutputSet() as out:  # all or nothing: a temporary file, then a rename
            out.write_text(path, text)
    return text


# --------------------------------------------------------------------------- shared data sets


def default_data_dir() -> Path:
    """Directory holding the shared data sets (never copied into the repository).

    Order: the environment variable ``FEATSEL_DATA_DIR`` (if set and non-empty),
    then ``<cwd>/../shared/datasets``, then ``<repo root>/../shared/datasets``
    (the repository root being the parent of the ``featsel`` package).  The
    first candidate that is an existing directory wins; if none exists, the
    last candidate is returned (so error messages show where it was looked for).

    Returns
    -------
    path : pathlib.Path
    """
    env = os.environ.get("FEATSEL_DATA_DIR", "").strip()
    if env:
        return Path(env)
    candidates = [
        Path.cwd().parent / "shared" / "datasets",
        Path(__file__).resolve().parent.parent.parent / "shared" / "datasets",
    ]
    for cand in candidates:
        if cand.is_dir():
            return cand
    return candidates[-1]


def load_dataset(name: str, data_dir: str | os.PathLike | None = None):
    """Load one shared data set by name.

    Parameters
    ----------
    name : str
        ``"sonar"``, ``"ionosphere"`` or ``"ecoli"`` (any ``<name>.csv`` or
        ``<name>.arff`` in the directory works).
    data_dir : str, path-like or None, default=None
        Directory with the files; None uses :func:`default_data_dir`.

    Returns
    -------
    X : ndarray of shape (n_rows, n_features), float64
    y : ndarray of shape (n_rows,) of str
        The ``class`` column.
    feature_names : list of str

    Example
    -------
    >>> from featsel.io import load_dataset
    >>> X, y, names = load_dataset("ionosphere")      # doctest: +SKIP
    >>> X.shape                                       # doctest: +SKIP
    (351, 34)
    """
    directory = Path(data_dir) if data_dir is not None else default_data_dir()
    if not directory.is_dir():
        raise FeatselInputError(f"data directory {str(directory)!r} does not exist (set --data-dir or FEATSEL_DATA_DIR)")
    for suffix in (".csv", ".arff"):
        path = directory / f"{name}{suffix}"
        if path.is_file():
            table = read_table(path)
            if table.y is None:
                raise FeatselInputError(f"{path}: no class column")
            return table.X, table.y, list(table.feature_names)
    raise FeatselInputError(
        f"unknown data set {name!r}: no {name}.csv or {name}.arff in {str(directory)!r}"
    )
