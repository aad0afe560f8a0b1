"""The results store: atomic writes, one record per finished run, consolidated tables.

Layout under ``results/<name>/`` (docs/CONTRACT.md)::

    runs/<run_id>.json     one record per finished run (row + curves); written last, atomically
    fields/<run_id>.npz    surface fields for drawing
    runs.csv, curves.csv   consolidated from runs/ (sorted by run_id), atomically
    metadata.json          provenance

Every file is written to a temporary file in the same directory and moved into place with
:func:`os.replace`, so a kill leaves either the old file or the new one, never half a file.
A run counts as stored once its record exists; the fields file is written before the record.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = [
    "atomic_write_bytes",
    "atomic_write_text",
    "atomic_write_json",
    "atomic_write_csv",
    "atomic_save_npz",
    "ResultStore",
    "CURVE_COLUMNS",
    "order_columns",
]

CURVE_COLUMNS = ["run_id", "model", "time", "force", "displacement"]


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file in the same directory + os.replace."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def atomic_write_json(path, obj) -> None:
    atomic_write_text(path, json.dumps(obj, indent=1, sort_keys=True, default=_json_default))


def atomic_write_csv(path, df: pd.DataFrame) -> None:
    buf = io.StringIO()
    df.to_csv(buf, index=False, float_format="%.17g")
    atomic_write_text(path, buf.getvalue())


def atomic_save_npz(path, **arrays) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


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
        text = json.dumps(rec, sort_keys=True, default=_json_default)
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
