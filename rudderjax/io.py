"""Small readers for the package's input files, with errors that name the file, row and column."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

__all__ = ["InputError", "read_numeric_csv", "resolve_path", "BUILTIN_PREFIX"]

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
    with path.open(newline="") as fh:
        numbered = [(i, line) for i, line in enumerate(fh, start=1) if not line.lstrip().startswith("#")]
    rows = zip((i for i, _ in numbered), csv.reader(line for _, line in numbered))
    try:
        _, header = next(rows)
    except StopIteration:
        raise InputError(f"{path}: empty file (no header row)") from None
    header = [h.strip() for h in header]
    if len(set(header)) != len(header):
        raise InputError(f"{path}: duplicated column names in header {header}")
    missing = [c for c in (required or []) if c not in header]
    if missing:
        raise InputError(f"{path}: missing column(s) {missing}; header is {header}")
    cols: dict[str, list[float]] = {h: [] for h in header}
    for line_no, row in rows:
        if not row or all(not c.strip() for c in row):
            continue
        if len(row) != len(header):
            raise InputError(f"{path}, line {line_no}: {len(row)} cells but the header has {len(header)}")
        for name, cell in zip(header, row):
            try:
                value = float(cell.strip())
            except ValueError:
                raise InputError(f"{path}, line {line_no}, column {name!r}: not a number: {cell!r}") from None
            if not math.isfinite(value):
                raise InputError(f"{path}, line {line_no}, column {name!r}: not a finite number: {cell!r}")
            cols[name].append(value)
    if not any(cols.values()):
        raise InputError(f"{path}: no data rows")
    return {k: np.asarray(v, dtype=float) for k, v in cols.items()}
