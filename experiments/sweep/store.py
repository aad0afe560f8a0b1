"""The results store: atomic writes, one record per finished run, consolidated tables.

Layout under ``results/<name>/`` (docs/CONTRACT.md)::

    runs/<run_id>.json     one record per finished run (row + curves + the sha256 of its
                           fields file); written last, atomically
    fields/<run_id>.npz    surface fields for drawing
    runs.csv, curves.csv   consolidated from runs/ (sorted by run_id), atomically
    metadata.json          provenance
    .lock                  the lock of the process writing here (its PID)
    corrupt/               records and fields files that failed to read or verify, moved
                           aside with a UTC time stamp (the run is computed again)

Every file is written by the one atomic writer (:mod:`experiments.atomic`: a temporary file in
the same directory moved into place), so a kill leaves either the old file or the new one.
A run counts as stored once its record exists and verifies (:meth:`ResultStore.verify`); the
fields file is written before the record. One process writes a results folder at a time
(:meth:`ResultStore.locked`, ``fcntl.flock`` on ``.lock``); a second one is refused with the
holder's PID. Every path is built with experiments.paths.inside (never outside the folder).
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import fcntl
import hashlib
import json
import math
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.atomic import (
    atomic_write_bytes,
    atomic_write_csv,
    atomic_write_json,
    atomic_write_text,
    json_default,
    npz_bytes,
)
from experiments.errors import StorageError
from experiments.paths import check_name, inside
from experiments.run.result import CURVE_COLUMNS

__all__ = [
    "ResultStore",
    "CURVE_COLUMNS",
    "LOCK_FILE",
    "CORRUPT_DIR",
    "order_columns",
    "finite_or_none",
]

#: the lock file of a results folder (holds the writer's PID)
LOCK_FILE = ".lock"
#: where records and fields files that fail to verify are moved
CORRUPT_DIR = "corrupt"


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

    # -- paths -----------------------------------------------------------------------------
    def record_path(self, run_id: str) -> Path:
        return inside(self.root, "runs", f"{check_name(run_id, 'run id')}.json")

    def fields_path(self, run_id: str) -> Path:
        return inside(self.root, "fields", f"{check_name(run_id, 'run id')}.npz")

    # -- the writer's lock -------------------------------------------------------------------
    @contextlib.contextmanager
    def locked(self) -> Iterator[ResultStore]:
        """Hold the folder's lock (``fcntl.flock`` on ``.lock``, which holds this PID) inside
        the ``with`` block; StorageError naming the holder's PID when another process has it.
        The lock goes with the process: a killed writer leaves a stale PID, not a lock."""
        self.root.mkdir(parents=True, exist_ok=True)
        path = inside(self.root, LOCK_FILE)
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
                raise StorageError(f"{self.root} is being written by process {holder} (lock "
                                   f"file {path}); wait for it to finish, or write elsewhere "
                                   "with --out") from None
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            try:
                yield self
            finally:
                with contextlib.suppress(OSError):
                    os.ftruncate(fd, 0)
                fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)

    def create(self) -> None:
        """Make the directories and remove partial files of a killed write (call it holding
        :meth:`locked`: the temporary files of a live writer are not partial)."""
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        self.fields_dir.mkdir(parents=True, exist_ok=True)
        for d in (self.root, self.runs_dir, self.fields_dir):
            for tmp in d.glob(".*.tmp"):
                tmp.unlink(missing_ok=True)

    # -- reading -----------------------------------------------------------------------------
    def stored_ids(self) -> set[str]:
        if not self.runs_dir.exists():
            return set()
        return {p.stem for p in self.runs_dir.glob("*.json")}

    def load_record(self, run_id: str) -> dict:
        with open(self.record_path(run_id), encoding="utf-8") as fh:
            return json.load(fh)

    def load_fields(self, run_id: str) -> dict:
        """The arrays of ``fields/<run_id>.npz`` (empty when the run stored none)."""
        path = self.fields_path(run_id)
        if not path.exists():
            return {}
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}

    def problem(self, run_id: str) -> str | None:
        """Why the stored run ``run_id`` cannot be used, or None when its record reads as a
        record of that run and its fields file matches the record's checksum (records
        written before checksums: the fields file, if any, must load)."""
        try:
            rec = self.load_record(run_id)
        except (OSError, ValueError) as exc:  # JSONDecodeError and UnicodeDecodeError
            return f"record unreadable ({type(exc).__name__}: {exc})"
        if not isinstance(rec, dict) or not isinstance(rec.get("row"), dict) or not \
                isinstance(rec.get("curves"), dict):
            return "record is not a run record (no row and curves tables)"
        if str(rec["row"].get("run_id", run_id)) != run_id:
            return f"record holds run {rec['row'].get('run_id')!r}"
        lengths = {len(rec["curves"].get(c, ())) if isinstance(rec["curves"].get(c), list)
                   else -1 for c in CURVE_COLUMNS[1:]}
        if len(lengths) != 1 or -1 in lengths:
            return "record's curves are not columns of equal length"
        fpath = self.fields_path(run_id)
        digest = rec.get("fields_sha256", "legacy")
        if digest is None:
            return None
        if digest == "legacy":
            if not fpath.exists():
                return None
            try:
                with np.load(fpath, allow_pickle=False) as z:
                    for k in z.files:
                        z[k]
            except Exception as exc:  # noqa: BLE001 - any failure to read is corruption
                return f"fields file {fpath.name} unreadable ({type(exc).__name__}: {exc})"
            return None
        if not fpath.exists():
            return f"fields file {fpath.name} is missing"
        try:
            actual = hashlib.sha256(fpath.read_bytes()).hexdigest()
        except OSError as exc:
            return f"fields file {fpath.name} unreadable ({exc})"
        if actual != digest:
            return f"fields file {fpath.name} does not match the record's checksum"
        return None

    def set_aside(self, run_id: str) -> list[Path]:
        """Move the record and fields file of ``run_id`` into ``corrupt/``, each name
        prefixed with a UTC time stamp; returns the new paths."""
        stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S.%fZ")
        dest_dir = inside(self.root, CORRUPT_DIR)
        dest_dir.mkdir(parents=True, exist_ok=True)
        moved = []
        for src in (self.record_path(run_id), self.fields_path(run_id)):
            if src.exists():
                dest = inside(dest_dir, f"{stamp}-{src.name}")
                os.replace(src, dest)
                moved.append(dest)
        return moved

    def verify(self, run_ids) -> dict[str, str]:
        """Check the stored runs among ``run_ids``; move each bad one aside (its record no
        longer counts as stored). Returns {run_id: "problem; moved to ..."}."""
        bad = {}
        for rid in sorted(set(run_ids) & self.stored_ids()):
            why = self.problem(rid)
            if why is not None:
                moved = self.set_aside(rid)
                bad[rid] = f"{why}; moved to {', '.join(str(m) for m in moved)}"
        return bad

    # -- writing -----------------------------------------------------------------------------
    def write_record(self, run_id: str, row: dict, curves: pd.DataFrame | None,
                     fields: dict | None = None) -> None:
        """Store one finished run: fields first, then the record that marks it done (with the
        sha256 of the fields file's bytes, or None when the run stored none)."""
        digest = None
        if fields:
            data = npz_bytes(**fields)
            atomic_write_bytes(self.fields_path(run_id), data)
            digest = hashlib.sha256(data).hexdigest()
        cdict = {c: [] for c in CURVE_COLUMNS[1:]}
        if curves is not None and len(curves):
            for c in CURVE_COLUMNS[1:]:
                cdict[c] = curves[c].tolist()
        rec = {"row": {k: _cell(v) for k, v in row.items()}, "curves": cdict,
               "fields_sha256": digest}
        text = json.dumps(rec, sort_keys=True, default=json_default)
        atomic_write_text(self.record_path(run_id), text)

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
        atomic_write_csv(inside(self.root, "runs.csv"), runs)
        atomic_write_csv(inside(self.root, "curves.csv"), cdf)
        return runs, cdf

    def read_metadata(self) -> dict | None:
        """metadata.json as a dict, or None when missing or unreadable."""
        try:
            meta = json.loads((self.root / "metadata.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return meta if isinstance(meta, dict) else None

    def write_metadata(self, meta: dict) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        atomic_write_json(inside(self.root, "metadata.json"), meta)


def finite_or_none(x):
    """NaN/inf -> None, for JSON consumers that do not accept NaN."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
