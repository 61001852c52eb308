"""Numeric CSV files: validated reading and atomic writing (thrust logs, state logs,
identification logs). One place for the cell and time checks, so every CSV input gives
the same errors naming the file, row and column."""

from __future__ import annotations

import csv
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from testbed.errors import read_text


def read_rows(path: Path, expected: str, error: type[Exception]) -> tuple[list[str], list[list[str]]]:
    """(stripped header, data rows) of a CSV; blank lines are skipped. ``expected``: the
    header named in the error for an empty file."""
    text = read_text(path, error, f"a CSV with header {expected}")
    try:
        rows = [r for r in csv.reader(io.StringIO(text)) if any(c.strip() for c in r)]
    except csv.Error as exc:
        raise error(f"{path}: not a readable CSV: {exc}") from None
    if not rows:
        raise error(f"{path}: empty file; expected header {expected}")
    return [c.strip() for c in rows[0]], rows[1:]


def parse_numbers(path: Path, header: list[str], rows: list[list[str]], cols,
                  error: type[Exception]) -> np.ndarray:
    """(len(rows), len(cols)) floats of the named columns; every cell must be a finite
    number and every row as wide as the header (file rows numbered from 1 = header)."""
    idx = [header.index(c) for c in cols]
    data = np.empty((len(rows), len(cols)))
    for i, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise error(f"{path}: row {i}: {len(row)} fields, header has {len(header)}")
        for j, (c, k) in enumerate(zip(cols, idx)):
            cell = row[k].strip()
            try:
                val = float(cell)
            except ValueError:
                raise error(f"{path}: row {i}, column {c}: '{cell}' is not a number") from None
            if not math.isfinite(val):
                raise error(f"{path}: row {i}, column {c}: {cell} is not a finite number")
            data[i - 2, j] = val
    return data


def check_increasing(path: Path, t: np.ndarray, error: type[Exception]) -> None:
    """Column t must increase strictly from row to row."""
    if len(t) < 2:
        return
    bad = np.diff(t) <= 0
    if bad.any():
        k = int(np.argmax(bad))
        raise error(f"{path}: row {k + 3}, column t: {float(t[k + 1])!r} is not greater than the "
                    f"previous row's {float(t[k])!r} (t must increase)")


def write_csv_atomic(path: str | Path, header, rows) -> None:
    """Write a CSV atomically: a temporary file renamed into place, so no half-written
    output. ``rows``: an iterable of lists of already formatted cells."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(header))
            for r in rows:
                w.writerow(r)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
