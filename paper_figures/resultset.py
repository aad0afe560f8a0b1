"""One result set on disk: ``runs.csv``, ``curves.csv``, ``metadata.json``, ``fields/``.

A results directory ``results/<name>/`` holds ``runs.csv`` (one row per run, parameters as
dotted columns such as ``model.damping``), ``curves.csv`` (long format: run_id, model, time,
force, displacement, SI), ``metadata.json`` and ``fields/<run_id>.npz``. :class:`ResultSet`
reads them lazily; a file that exists but does not read as what it should be (empty,
truncated, garbage, a table without its columns, a fields file that is not an npz of arrays)
raises :class:`UnreadableResult` naming the file, never a parser's traceback.

Where result sets live (docs/CONTRACT.md "Result files"): a sweep's in ``<results>/<sweep>/``,
a single scene's in ``<results>/scenes/<scene>/`` (:data:`SCENES_DIR`). :func:`locate` finds a
set by name in either, :func:`result_dirs` lists every set. This module never imports a solver.
"""

from __future__ import annotations

import json
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

__all__ = ["UnreadableResult", "SCENES_DIR", "locate", "result_dirs", "ResultSet"]


class UnreadableResult(Exception):
    """A result file that exists but cannot be read as what it should be; names the file."""

    def __init__(self, path, reason: str):
        self.path = Path(path)
        self.reason = " ".join(str(reason).split())[:300]
        super().__init__(f"{self.path}: unreadable ({self.reason})")


#: the folder of single-scene result sets under a results folder (experiments writes them
#: there so that a scene and a sweep of the same name never share a folder)
SCENES_DIR = "scenes"
#: folders of a results folder that hold no result set of their own
_NOT_SETS = {"golden", SCENES_DIR, "fem_cache", "calibration", "bench", "figures"}
#: the columns a curves.csv must have
_CURVE_COLUMNS = ("run_id", "model", "time", "force", "displacement")


def locate(results_dir, name: str) -> Path:
    """The folder of the result set ``name``: ``<results>/<name>`` (a sweep) when it has a
    runs.csv, else ``<results>/scenes/<name>`` (a single scene) when that has one, else
    ``<results>/<name>`` (for messages)."""
    root = Path(results_dir)
    for d in (root / name, root / SCENES_DIR / name):
        if (d / "runs.csv").is_file():
            return d
    return root / name


def result_dirs(results_dir) -> list[Path]:
    """Every result-set folder: the sweeps' (sorted), then the single scenes' (sorted)."""
    root = Path(results_dir)
    if not root.is_dir():
        return []
    sweeps = sorted(p for p in root.iterdir() if p.is_dir() and p.name not in _NOT_SETS)
    scenes = root / SCENES_DIR
    singles = sorted(p for p in scenes.iterdir() if p.is_dir()) if scenes.is_dir() else []
    return sweeps + singles


def _read_csv(path: Path, required, **kw) -> pd.DataFrame:
    try:
        df = pd.read_csv(path, **kw)
    except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise UnreadableResult(path, f"{type(exc).__name__}: {exc}") from exc
    absent = [c for c in required if c not in df.columns]
    if absent:
        raise UnreadableResult(path, f"no column {', '.join(absent)}")
    return df


class ResultSet:
    """One results directory ``<results_dir>/<name>/``, read lazily."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.name = self.root.name

    def __repr__(self) -> str:
        return f"ResultSet({str(self.root)!r})"

    @property
    def runs_path(self) -> Path:
        return self.root / "runs.csv"

    @property
    def curves_path(self) -> Path:
        return self.root / "curves.csv"

    @property
    def metadata_path(self) -> Path:
        return self.root / "metadata.json"

    def field_path(self, run_id: str) -> Path:
        return self.root / "fields" / f"{run_id}.npz"

    @property
    def exists(self) -> bool:
        return self.runs_path.is_file()

    @cached_property
    def runs(self) -> pd.DataFrame:
        """runs.csv (UnreadableResult when it does not read or has no run_id column)."""
        df = _read_csv(self.runs_path, ("run_id",), dtype={"run_id": str})
        if "status" not in df.columns:
            df["status"] = "ok"
        return df

    @cached_property
    def curves(self) -> pd.DataFrame:
        """curves.csv (UnreadableResult when it does not read or lacks a column)."""
        df = _read_csv(self.curves_path, _CURVE_COLUMNS, dtype={"run_id": str, "model": str})
        for c in ("time", "force", "displacement"):
            if not pd.api.types.is_numeric_dtype(df[c]):
                raise UnreadableResult(self.curves_path, f"column {c} is not numeric")
        return df

    @cached_property
    def metadata(self) -> dict:
        if not self.metadata_path.is_file():
            return {}
        try:
            meta = json.loads(self.metadata_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return {}
        return meta if isinstance(meta, dict) else {}

    def curve(self, run_id: str, model: str) -> pd.DataFrame:
        """The rows of curves.csv of one run and model, sorted by time."""
        c = self.curves
        out = c[(c["run_id"] == run_id) & (c["model"] == model)]
        return out.sort_values("time", kind="stable")

    def fields(self, run_id: str) -> dict:
        """The arrays of ``fields/<run_id>.npz`` as a dict (contact as an int);
        UnreadableResult when the file does not read as an npz of arrays."""
        path = self.field_path(run_id)
        try:
            with np.load(path, allow_pickle=False) as z:
                d = {k: z[k] for k in z.files}
            if "contact" in d:
                d["contact"] = int(np.asarray(d["contact"]).reshape(-1)[0])
            if "supports" in d:
                d["supports"] = np.atleast_1d(d["supports"]).astype(np.int64)
        except FileNotFoundError:
            raise
        except Exception as exc:  # noqa: BLE001 - BadZipFile, EOFError, ValueError, ...
            raise UnreadableResult(path, f"{type(exc).__name__}: {exc}") from exc
        return d

    def field_keys(self, run_id: str) -> set:
        """The array names in ``fields/<run_id>.npz`` (empty when missing or unreadable)."""
        try:
            with np.load(self.field_path(run_id), allow_pickle=False) as z:
                return set(z.files)
        except Exception:  # noqa: BLE001 - a missing or bad file holds no usable array
            return set()
