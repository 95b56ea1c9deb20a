"""Numeric columns of a CSV file with a header row (correspondence files such as ``x_c,y_c,d_c,x_p,y_p``)."""

import csv
import io

import numpy as np

from ._errors import FileFormatError
from ._textfile import read_text


def read_csv_columns(path, columns: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """The named columns of ``path`` as float64, in the order of ``columns``, and each row's line number.

    The header may hold the columns in any order (case-insensitive) and extra ones; blank lines are
    skipped. Values such as ``nan`` or ``inf`` are returned as they are, for the caller to judge.

    **Returns:** ``(values (n, len(columns)), line_numbers (n,))``.

    **Raises:** :class:`FileFormatError` naming the file and line for a missing header or column, a short
    row or a value that is not a number.
    """
    reader = csv.reader(io.StringIO(read_text(path)))
    header = next(reader, None)
    if header is None:
        raise FileFormatError(path, "", f"empty file, expected a header row {','.join(columns)}")
    names = [name.strip().lower() for name in header]
    missing = [c for c in columns if c not in names]
    if missing:
        raise FileFormatError(
            path, "line 1", f"header lacks column(s) {', '.join(missing)}; got {','.join(names)}"
        )
    index = [names.index(c) for c in columns]
    rows, lines = [], []
    for line_number, row in enumerate(reader, start=2):
        if not row or all(not cell.strip() for cell in row):
            continue
        if len(row) < len(names):
            raise FileFormatError(
                path, f"line {line_number}", f"expected {len(names)} values, got {len(row)}"
            )
        try:
            rows.append([float(row[i]) for i in index])
        except ValueError:
            raise FileFormatError(
                path, f"line {line_number}", f"expected numbers in {','.join(columns)}"
            ) from None
        lines.append(line_number)
    return np.asarray(rows, dtype=np.float64).reshape(-1, len(columns)), np.asarray(lines, dtype=np.int64)
