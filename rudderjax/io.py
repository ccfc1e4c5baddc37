"""Small readers for the package's input files, with errors that name the file, row and column."""

from __future__ import annotations

import codecs
import csv
import io
import math
import re
from pathlib import Path

import numpy as np

__all__ = [
    "InputError",
    "read_text",
    "read_csv_rows",
    "parse_number",
    "finite_cell",
    "read_numeric_csv",
    "resolve_path",
    "read_mmg_csv",
    "BUILTIN_PREFIX",
]

BUILTIN_PREFIX = "builtin:"


def resolve_path(value: str, base_dir) -> Path:
    """A path from a user file: ``builtin:NAME`` is a file of the package data (``rudderjax/data/NAME``),
    a relative path is relative to ``base_dir`` (the folder of the file that names it)."""
    if value.startswith(BUILTIN_PREFIX):
        from importlib import resources

        return Path(str(resources.files("rudderjax") / "data" / value[len(BUILTIN_PREFIX) :]))
    p = Path(value)
    return p if p.is_absolute() or base_dir is None else Path(base_dir) / p


class InputError(ValueError):
    """Bad input: the message names the file and, where there is one, the row, column or key."""


def read_text(path) -> str:
    """The text of a file: UTF-8 (a byte-order mark, as Excel's "CSV UTF-8" writes, is dropped) or UTF-16
    with a byte-order mark (Excel's "Unicode text").

    Raises:
        InputError: the file is missing or a folder, or is not UTF-8 (naming the line of the first bad
            byte, e.g. a latin-1 file), or holds NUL bytes (UTF-16 without a byte-order mark).
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, not a file") from None
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror or e})") from None
    if data.startswith((codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE)):
        try:
            return data.decode("utf-16")
        except UnicodeDecodeError as e:
            raise InputError(f"{path}: not valid UTF-16 text ({e.reason}); save the file as UTF-8") from None
    if data.startswith(codecs.BOM_UTF8):
        data = data[len(codecs.BOM_UTF8) :]
    if b"\x00" in data:
        line = data[: data.index(b"\x00")].count(b"\n") + 1
        raise InputError(f"{path}, line {line}: NUL bytes in the text (UTF-16 without a byte-order mark?); save it as UTF-8")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise InputError(
            f"{path}, line {line}: not UTF-8 text (byte 0x{data[e.start]:02x}: latin-1 or another encoding?); save it as UTF-8"
        ) from None
    return text


_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")
_NON_FINITE = re.compile(r"^[+-]?(nan|inf|infinity)$", re.IGNORECASE)


def parse_number(cell: str) -> float:
    """A decimal number written the plain way (``-1.5``, ``2e3``); ``nan``, ``inf`` give the non-finite float.

    Raises:
        ValueError: anything else, including what Python's ``float`` would also accept: ``1_0`` (read as
            10), non-ASCII digits, surrounding text.
    """
    s = cell.strip()
    if _NUMBER.match(s) or _NON_FINITE.match(s):
        return float(s)
    raise ValueError(f"not a number: {cell!r}")


def finite_cell(path, line: int, column: str, cell: str, *, hint: str = "") -> float:
    """The finite number in a cell of a table file; an :class:`InputError` naming the file, line and
    column for text or a non-finite number (``hint``: what to do instead, appended to that message)."""
    try:
        value = parse_number(cell)
    except ValueError:
        raise InputError(f"{path}, line {line}, column {column!r}: not a number: {cell!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{path}, line {line}, column {column!r}: {cell!r} is not a finite number{hint}")
    return value


def _delimiter(header_line: str) -> str:
    """The delimiter of a CSV from its header line: a comma, else a tab, else a semicolon (Excel's
    export in locales with a decimal comma)."""
    for d in (",", "\t", ";"):
        if d in header_line:
            return d
    return ","


def read_csv_rows(path, *, comments: bool = False) -> tuple[list[str], list[tuple[int, list[str]]], str]:
    """The header and the rows of a CSV file, each row with the line number where it starts.

    The text is read by :func:`read_text`; the delimiter is read from the header line (comma, tab or
    semicolon); a quoted cell may hold a line break (the next row's line number counts it); wholly
    blank lines carry no row.

    Args:
        path: the file.
        comments: lines starting with ``#`` are comments (skipped).

    Returns:
        (header with stripped names, [(line, cells)], the delimiter).
    """
    path = Path(path)
    text = read_text(path)
    consumed: list[int] = []

    def lines():
        for number, line in enumerate(io.StringIO(text, newline=""), start=1):
            if comments and line.lstrip().startswith("#"):
                continue
            consumed.append(number)
            yield line

    source = lines()
    first = next((line for line in source if line.strip()), None)
    if first is None:
        raise InputError(f"{path}: empty file (no header row)")
    delimiter = _delimiter(first)
    header_line = consumed[-1]
    reader = csv.reader(_chain(first, source), delimiter=delimiter)
    try:
        header = [h.strip() for h in next(reader)]
        rows = []
        while True:
            start = len(consumed)
            try:
                row = next(reader)
            except StopIteration:
                break
            if row and any(c.strip() for c in row):
                rows.append((consumed[start] if start < len(consumed) else consumed[-1], row))
    except csv.Error as e:
        raise InputError(f"{path}, line {consumed[-1] if consumed else header_line}: not readable as CSV ({e})") from None
    return header, rows, delimiter


def _chain(first, rest):
    yield first
    yield from rest


def read_numeric_csv(path, *, required=None) -> dict[str, np.ndarray]:
    """Read a CSV of numbers with a header row into ``{column: array}``.

    Lines starting with ``#`` are comments. Every cell of every column must be a finite number:
    an empty cell, text or NaN is an error naming the file, the 1-based line number and the
    column. Nothing is dropped or clipped (a wholly blank line carries no sample and is skipped).

    Args:
        path: the CSV file.
        required: column names that must be present (``None``: any).
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    header, rows, delimiter = read_csv_rows(path, comments=True)
    if len(set(header)) != len(header):
        raise InputError(f"{path}: duplicated column names in header {header}")
    missing = [c for c in (required or []) if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {missing}; header is {header}")
    cols: dict[str, list[float]] = {h: [] for h in header}
    for line_no, row in rows:
        if len(row) != len(header):
            raise InputError(f"{path}, line {line_no}: {len(row)} cells but the header has {len(header)}")
        for name, cell in zip(header, row):
            try:
                value = parse_number(cell)
            except ValueError:
                hint = " (a decimal comma? write a decimal point)" if delimiter == ";" and "," in cell else ""
                raise InputError(f"{path}, line {line_no}, column {name!r}: not a number: {cell!r}{hint}") from None
            if not math.isfinite(value):
                raise InputError(f"{path}, line {line_no}, column {name!r}: not a finite number: {cell!r}")
            cols[name].append(value)
    if not any(cols.values()):
        raise InputError(f"{path}: no data rows")
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}


def read_mmg_csv(path, wanted: dict | None = None) -> dict[str, dict[str, float]]:
    """A transcribed MMG parameter table (columns ``group, symbol, value, ...``) as ``{group: {symbol: value}}``.

    The format of ``rudderjax/data/kcs-kp505-mmg/kcs_mmg_parameters_as_transcribed.csv``. Only the rows of
    ``wanted`` (``{group: symbols}``; None: every row) are read; a value of those that is not a finite
    number is an error naming the file, the line and the column.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: file not found")
    header, rows, _ = read_csv_rows(path)
    missing = [c for c in ("group", "symbol", "value") if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {missing}; header is {header}")
    g, k, v = (header.index(c) for c in ("group", "symbol", "value"))
    out: dict[str, dict[str, float]] = {}
    for line_no, row in rows:
        if wanted is None or row[k] in wanted.get(row[g], ()):
            out.setdefault(row[g], {})[row[k]] = finite_cell(path, line_no, "value", row[v])
    return out
