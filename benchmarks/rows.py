"""The benchmarks' one way to write their rows: a CSV file, one flat dict per row."""

from __future__ import annotations

import csv
from pathlib import Path

from tentacle.core.files import atomic_open


def write_csv(path, rows: list[dict], columns=None) -> Path:
    """Write ``rows`` to ``path`` (its folder made if missing, the file replaced whole), with
    ``columns`` as the header (default: the first row's keys). Returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(path) as fh:
        w = csv.DictWriter(fh, fieldnames=list(columns if columns is not None else rows[0]))
        w.writeheader()
        w.writerows(rows)
    return path
