"""The results table: rows of dicts -> one Parquet file (pyarrow), a type per column."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


def column(values: list):
    """A column of one Arrow type: numbers stay numbers (None -> null), else strings."""
    if all(v is None or (isinstance(v, bool)) for v in values):
        return pa.array(values, pa.bool_())
    if all(v is None or (isinstance(v, int) and not isinstance(v, bool)) for v in values):
        return pa.array(values, pa.int64())
    if all(v is None or (isinstance(v, int | float) and not isinstance(v, bool))
           for v in values):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    return pa.array([None if v is None else (v if isinstance(v, str) else json.dumps(v))
                     for v in values], pa.string())


def write_table(rows: list[dict], path: Path) -> Path:
    cols = list(dict.fromkeys(k for r in rows for k in r))
    table = pa.table({c: column([r.get(c) for r in rows]) for c in cols})
    pq.write_table(table, path)
    return path


