"""The results store: atomic writes, one record per finished run, consolidated tables.

Layout under ``results/<name>/`` (docs/CONTRACT.md)::

    runs/<run_id>.json     one record per finished run (row + curves); written last, atomically
    fields/<run_id>.npz    surface fields for drawing
    runs.csv, curves.csv   consolidated from runs/ (sorted by run_id), atomically
    metadata.json          provenance

Every file is written by the one atomic writer (:mod:`experiments.atomic`: a temporary file in
the same directory moved into place), so a kill leaves either the old file or the new one.
A run counts as stored once its record exists; the fields file is written before the record.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.atomic import (
    atomic_save_npz,
    atomic_write_csv,
    atomic_write_json,
    atomic_write_text,
    json_default,
)
from experiments.run.result import CURVE_COLUMNS

__all__ = [
    "ResultStore",
    "CURVE_COLUMNS",
    "order_columns",
    "finite_or_none",
]


def order_columns(columns) -> list[str]:
    """run_id, name, parameters (dotted), status, message, metrics (metric.*), timings (time.*)."""
    cols = list(columns)
    head = [c for c in ("run_id", "name") if c in cols]
    status = ([c for c in ("status",) if c in cols]
              + sorted(c for c in cols if c.startswith("status."))
              + [c for c in ("message",) if c in cols]
              + sorted(c for c in cols if c.startswith("message.")))
    metrics = sorted(c for c in cols if c.startswith("metric."))
    timings = sorted(c for c in cols if c.startswith("time."))
    rest = sorted(c for c in cols if c not in head + status + metrics + timings)
    return head + rest + status + metrics + timings


def _cell(v):
    """Scene values that are lists/dicts go into one CSV cell as JSON."""
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v, sort_keys=True, separators=(",", ":"))
    return v


class ResultStore:
    """One results directory (``results/<name>/`` or ``--out DIR``)."""

    def __init__(self, root: str | os.PathLike):
        self.root = Path(root)
        self.runs_dir = self.root / "runs"
        self.fields_dir = self.root / "fields"

    def create(self) -> None:
        """Make the directories and remove partial files of a killed write (one sweep owns a
        results directory at a time)."""
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        self.fields_dir.mkdir(parents=True, exist_ok=True)
        for d in (self.root, self.runs_dir, self.fields_dir):
            for tmp in d.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)

    def stored_ids(self) -> set[str]:
        if not self.runs_dir.exists():
            return set()
        return {p.stem for p in self.runs_dir.glob("*.json")}

    def load_record(self, run_id: str) -> dict:
        with open(self.runs_dir / f"{run_id}.json", encoding="utf-8") as fh:
            return json.load(fh)

    def load_fields(self, run_id: str) -> dict:
        """The arrays of ``fields/<run_id>.npz`` (empty when the run stored none)."""
        path = self.fields_dir / f"{run_id}.npz"
        if not path.exists():
            return {}
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    def write_record(self, run_id: str, row: dict, curves: pd.DataFrame | None,
                     fields: dict | None = None) -> None:
        """Store one finished run: fields first, then the record that marks it done."""
        if fields:
            atomic_save_npz(self.fields_dir / f"{run_id}.npz", **fields)
        cdict = {c: [] for c in CURVE_COLUMNS[1:]}
        if curves is not None and len(curves):
            for c in CURVE_COLUMNS[1:]:
                cdict[c] = curves[c].tolist()
        rec = {"row": {k: _cell(v) for k, v in row.items()}, "curves": cdict}
        text = json.dumps(rec, sort_keys=True, default=json_default)
        atomic_write_text(self.runs_dir / f"{run_id}.json", text)

    def consolidate(self, run_ids=None) -> tuple[pd.DataFrame, pd.DataFrame]:
        """Rebuild runs.csv and curves.csv from the records (all, or those in ``run_ids``)."""
        ids = sorted(self.stored_ids() if run_ids is None else set(run_ids) & self.stored_ids())
        rows, curves = [], []
        for rid in ids:
            rec = self.load_record(rid)
            rows.append(rec["row"])
            c = pd.DataFrame(rec["curves"], columns=CURVE_COLUMNS[1:])
            if len(c):
                c.insert(0, "run_id", rid)
                curves.append(c)
        runs = pd.DataFrame(rows)
        if len(runs):
            runs = runs[order_columns(runs.columns)]
        cdf = (pd.concat(curves, ignore_index=True) if curves
               else pd.DataFrame(columns=CURVE_COLUMNS))
        cdf = cdf.astype({"time": float, "force": float, "displacement": float})
        self.root.mkdir(parents=True, exist_ok=True)
        atomic_write_csv(self.root / "runs.csv", runs)
        atomic_write_csv(self.root / "curves.csv", cdf)
        return runs, cdf

    def write_metadata(self, meta: dict) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.root / "metadata.json", meta)


def finite_or_none(x):
    """NaN/inf -> None, for JSON consumers that do not accept NaN."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
