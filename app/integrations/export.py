"""Recorded runs exported in one schema, as Parquet (extra ``parquet``) or CSV (standard library).

The schema is the product's channel list (:func:`export_channels`): every export has the same columns in
the same order and of the same types, whatever the run recorded. A channel the run did not record (a
live run has no ``guard_ok``) is a column of nulls; a non-finite sample (a dropped-out dynamometer) is a
null as well, since CSV cannot tell NaN from a missing value. Types: ``float64`` for measured and
computed values (units in the names), ``bool`` for flags, ``int64`` for indices (``active``: −1 without
an estimator).

``pandas.read_parquet(path)`` and ``pandas.read_csv(path, dtype=pandas_dtypes())`` give the same frame
(floats are written in their shortest exact form, so the CSV round-trips bit for bit).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..recorder import BOOL_FIELDS, RecordedRun, jsonable
from .extras import require

FORMATS = ("parquet", "csv")


@dataclass(frozen=True)
class Channel:
    """One exported column: ``name`` (unit in the name) and ``kind``: 'float', 'bool' or 'int'."""

    name: str
    kind: str


def export_channels() -> tuple[Channel, ...]:
    """The channels of every export, in order: ``controller.FIELDS`` with the recorder's types."""
    from controller import FIELDS

    def kind(name: str) -> str:
        if name in BOOL_FIELDS:
            return "bool"
        return "int" if name == "active" else "float"

    return tuple(Channel(n, kind(n)) for n in FIELDS)


_PANDAS = {"float": "float64", "bool": "boolean", "int": "Int64"}  # nullable where a null can occur


def pandas_dtypes() -> dict[str, str]:
    """Column name -> pandas dtype of the schema (pass to ``pandas.read_csv(dtype=...)``)."""
    return {c.name: _PANDAS[c.kind] for c in export_channels()}


def export_columns(run: RecordedRun) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Column name -> (values, valid mask) of ``run`` in the schema's order and types."""
    n = len(run)
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for c in export_channels():
        raw = run.data.get(c.name)
        if raw is None:
            dtype = {"float": float, "bool": bool, "int": np.int64}[c.kind]
            out[c.name] = (np.zeros(n, dtype=dtype), np.zeros(n, dtype=bool))
            continue
        arr = np.asarray(raw)
        if c.kind == "float":
            vals = arr.astype(float)
            out[c.name] = (vals, np.isfinite(vals))
        else:
            vals = arr.astype(bool if c.kind == "bool" else np.int64)
            out[c.name] = (vals, np.ones(n, dtype=bool))
    return out


def _metadata(run: RecordedRun) -> dict[str, str]:
    return {"millforce.run_id": run.info.id, "millforce.config": json.dumps(jsonable(run.config))}


def write_parquet(run: RecordedRun, path: str | Path) -> Path:
    """``run`` as a Parquet file (pandas metadata included, so pandas restores the nullable types)."""
    pa, pd = require("parquet", "--format parquet")
    dtypes = pandas_dtypes()
    cols = export_columns(run)
    frame = pd.DataFrame({n: pd.Series(v).astype(dtypes[n]).where(ok) for n, (v, ok) in cols.items()})
    table = pa.Table.from_pandas(frame, preserve_index=False)
    meta = {**(table.schema.metadata or {}), **{k.encode(): v.encode() for k, v in _metadata(run).items()}}
    table = table.replace_schema_metadata(meta)
    import pyarrow.parquet as pq

    p = Path(path)
    pq.write_table(table, p)
    return p


def _cell(kind: str, v: Any, ok: bool) -> str:
    if not ok:
        return ""
    if kind == "float":
        return repr(float(v)) if math.isfinite(v) else ""
    if kind == "bool":
        return "True" if v else "False"
    return str(int(v))


def write_csv(run: RecordedRun, path: str | Path) -> Path:
    """``run`` as CSV: a header of the channel names, one row per sample, nulls as empty cells."""
    cols = export_columns(run)
    kinds = [c.kind for c in export_channels()]
    p = Path(path)
    with open(p, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(list(cols))
        lists = [(vals.tolist(), ok.tolist()) for vals, ok in cols.values()]
        for i in range(len(run)):
            w.writerow([_cell(k, v[i], ok[i]) for k, (v, ok) in zip(kinds, lists, strict=True)])
    return p


def export_run(run: RecordedRun, fmt: str, out: str | Path | None = None) -> Path:
    """Write ``run`` in ``fmt`` ('parquet' or 'csv') to ``out`` (default: ``<run id>.<fmt>`` here)."""
    if fmt not in FORMATS:
        raise ValueError(f"--format must be one of {', '.join(FORMATS)}, got {fmt!r}")
    path = Path(out) if out is not None else Path(f"{run.info.id}.{fmt}")
    return write_parquet(run, path) if fmt == "parquet" else write_csv(run, path)

