"""Reading result files (docs/CONTRACT.md "Result files") and selecting runs by parameters.

A results directory ``results/<name>/`` holds ``runs.csv`` (one row per run, parameters as
dotted columns such as ``model.damping``), ``curves.csv`` (long format: run_id, model, time,
force, displacement, SI), ``metadata.json`` and ``fields/<run_id>.npz``. This module only
reads them; it never imports a solver.

A figure asks for what it needs through a :class:`Needs` collector, which records every
missing file or run instead of stopping at the first, and raises one :class:`MissingResults`
naming them all. Reading one result set is :class:`paper_figures.resultset.ResultSet`
(re-exported here with :func:`locate`, :func:`result_dirs` and :class:`UnreadableResult`); a
result file that exists but does not read is recorded by :class:`Needs` as a missing item
like an absent file, so one bad file stops only the figures that need it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from paper_figures.resultset import (
    SCENES_DIR,
    ResultSet,
    UnreadableResult,
    locate,
    result_dirs,
)

__all__ = [
    "MissingResults",
    "UnreadableResult",
    "SCENES_DIR",
    "locate",
    "result_dirs",
    "ResultSet",
    "Needs",
    "find_column",
    "select_runs",
    "scene_value",
    "describe_criteria",
]

#: (force exponent, length exponent) of the quantities the figures label in scene units:
#: physics (damping is force/velocity), not a unit table; the units' sizes come from runs.csv
_DIMENSIONS = {"damping": (1, -1), "conductivity": (0, 2), "length": (0, 1),
               "force": (1, 0), "stiffness": (1, -1), "modulus": (1, -2)}


class MissingResults(Exception):
    """Result files (or runs inside them) that figures need and cannot find.

    Attributes
    ----------
    missing : dict
        ``{figure name: [one line per missing item, each naming the file]}``.
    """

    def __init__(self, missing: Mapping[str, Iterable[str]]):
        self.missing = {k: list(dict.fromkeys(v)) for k, v in missing.items() if v}
        super().__init__(self._text())

    def _text(self) -> str:
        n = sum(len(v) for v in self.missing.values())
        lines = [f"missing results ({n} item(s) for {len(self.missing)} figure(s)):"]
        for fig, items in self.missing.items():
            for it in items:
                lines.append(f"  {fig}: {it}")
        return "\n".join(lines)


def find_column(runs: pd.DataFrame, key: str) -> str:
    """The column of ``runs`` meant by ``key``: exact, else the one ending with ``.key``.

    >>> df = pd.DataFrame(columns=["run_id", "model.damping", "model.conductivity"])
    >>> find_column(df, "damping")
    'model.damping'
    """
    if key in runs.columns:
        return key
    hits = [c for c in runs.columns if c.endswith("." + key)]
    if len(hits) == 1:
        return hits[0]
    if not hits:
        raise KeyError(f"no column {key!r} (nor one ending with '.{key}') in runs.csv; "
                       f"columns: {', '.join(map(str, runs.columns))}")
    raise KeyError(f"column {key!r} is ambiguous in runs.csv: {', '.join(hits)}")


def _matches(col: pd.Series, value) -> np.ndarray:
    if isinstance(value, bool) or isinstance(col.dtype, pd.BooleanDtype) or col.dtype == bool:
        return col.astype(str).str.lower().eq(str(value).lower()).to_numpy()
    if isinstance(value, (int, float, np.number)):
        num = pd.to_numeric(col, errors="coerce").to_numpy(dtype=float)
        return np.isclose(num, float(value), rtol=1e-9, atol=0.0)
    if isinstance(value, (list, tuple, set, frozenset)):
        return np.logical_or.reduce([_matches(col, v) for v in value]) if value else (
            np.zeros(len(col), bool))
    if callable(value):
        return np.asarray(value(col), dtype=bool)
    return col.astype(str).eq(str(value)).to_numpy()


def select_runs(runs: pd.DataFrame, status="ok", **criteria) -> pd.DataFrame:
    """Rows of ``runs`` whose parameters match ``criteria``.

    Keys are matched with :func:`find_column` (``damping`` finds ``model.damping``; use
    ``model__damping`` for a dotted name). Values: numbers (compared with a relative
    tolerance of 1e-9), strings, booleans, a collection (any of), or a callable taking the
    column. A key whose column does not exist matches nothing. ``status=None`` keeps all.
    """
    mask = np.ones(len(runs), dtype=bool)
    if status is not None and "status" in runs.columns:
        mask &= _matches(runs["status"], status)
    for key, value in criteria.items():
        key = key.replace("__", ".")
        try:
            col = find_column(runs, key)
        except KeyError:
            return runs.iloc[0:0]
        mask &= _matches(runs[col], value)
    return runs[mask]


def describe_criteria(status="ok", **criteria) -> str:
    """``status = ok, damping = 4`` for messages."""
    parts = [f"status = {status}"] if status is not None else []
    for k, v in criteria.items():
        v = getattr(v, "__name__", v) if callable(v) else v
        parts.append(f"{k.replace('__', '.')} = {v!r}")
    return ", ".join(parts)


def scene_value(row: Mapping, key: str, dim: str) -> float:
    """A parameter of a runs.csv row converted back to the scene's own units.

    runs.csv stores SI values; a scene in seed units (cm, kgf) gives e.g. damping in
    kgf s/cm. The columns ``units.length_in_m`` and ``units.force_in_N`` (written by the
    runner) give the size of the scene's units; without them the row is taken as SI.
    """
    keys = list(row.keys())
    col = key if key in keys else next((c for c in keys if str(c).endswith("." + key)), key)
    v = float(row[col])
    length = float(row.get("units.length_in_m", 1.0))
    force = float(row.get("units.force_in_N", 1.0))
    p, q = _DIMENSIONS[dim]
    return v / (force ** p * length ** q)


class Needs:
    """Collects what one figure needs; records every missing item; raises at :meth:`check`.

    Each accessor returns None (or an empty frame) when its item is missing, so a figure
    can ask for everything first and learn all that is missing in one go.
    """

    def __init__(self, figure: str, results_dir: str | Path):
        self.figure = figure
        self.results_dir = Path(results_dir)
        self.missing: list[str] = []
        self.used_files: list[str] = []
        self.run_ids: list[str] = []
        self.scenes: list[str] = []

    # -- bookkeeping ----------------------------------------------------------------------
    def _use(self, path: Path) -> None:
        s = str(path)
        if s not in self.used_files:
            self.used_files.append(s)

    def _use_run(self, rs: ResultSet, row) -> None:
        rid = str(row["run_id"])
        if rid not in self.run_ids:
            self.run_ids.append(rid)
        scene = str(row.get("name", rs.name))
        if scene not in self.scenes:
            self.scenes.append(scene)

    def provenance(self, **extra) -> dict:
        return {"scenes": list(self.scenes), "run_ids": list(self.run_ids),
                "files": list(self.used_files), "results_dir": str(self.results_dir),
                **extra}

    def check(self) -> None:
        """Raise :class:`MissingResults` naming every missing item, if any."""
        if self.missing:
            raise MissingResults({self.figure: self.missing})

    # -- accessors ------------------------------------------------------------------------
    def locate(self, name: str) -> Path:
        """The folder of the result set ``name`` (:func:`locate`)."""
        return locate(self.results_dir, name)

    def result_set(self, name, curves: bool = True) -> ResultSet | None:
        """The result set ``name`` (a name, found by :func:`locate`, or a folder) with its
        runs.csv (and curves.csv), or None when missing or unreadable (recorded)."""
        rs = ResultSet(name if isinstance(name, Path) else self.locate(name))
        ok = True
        for p in [rs.runs_path] + ([rs.curves_path] if curves else []):
            if not p.is_file():
                self.missing.append(f"{p} (no such file)")
                ok = False
        if not ok:
            return None
        try:
            _ = rs.runs, (rs.curves if curves else None)  # read now: a bad file is missing
        except UnreadableResult as exc:
            self.missing.append(str(exc))
            return None
        self._use(rs.runs_path)
        if curves:
            self._use(rs.curves_path)
        if rs.metadata_path.is_file():
            self._use(rs.metadata_path)
        return rs

    def find_set(self, candidates: Iterable[str], what: str = "", curves: bool = True,
                 status="ok", prefix: str | None = None, **criteria) -> ResultSet | None:
        """The first of ``results/<candidate>/`` holding a run matching ``criteria``.

        When no candidate holds one, every other ``results/*/runs.csv`` (except golden) is
        scanned, so a figure still finds its runs under another sweep name; with ``prefix``
        a scanned set counts only if its directory name or the matching runs' scene
        ``name`` starts with ``prefix`` (so a validation scene is never taken for a paper
        figure). When nothing matches, the missing item names the first candidate's files.
        """
        candidates = list(candidates)
        seen = set()
        order = [self.locate(c) for c in candidates] + result_dirs(self.results_dir)
        for d in order:
            if d in seen:
                continue
            seen.add(d)
            rs = ResultSet(d)
            if not rs.exists or (curves and not rs.curves_path.is_file()):
                continue
            try:
                sel = select_runs(rs.runs, status=status, **criteria)
            except UnreadableResult:
                continue
            if prefix and not d.name.startswith(prefix) and "name" in sel.columns:
                sel = sel[sel["name"].astype(str).str.startswith(prefix)]
            elif prefix and not d.name.startswith(prefix):
                sel = sel.iloc[0:0]
            if len(sel):
                found = self.result_set(d, curves=curves)
                if found is not None:
                    return found
        existing = [c for c in candidates if (self.locate(c) / "runs.csv").is_file()]
        if existing:
            self.runs(self.result_set(existing[0], curves=curves), what, status=status,
                      **criteria)  # records the missing run
        else:
            tried = ", ".join(str(self.results_dir / c / "runs.csv") for c in candidates[1:])
            scope = f" of a scene named '{prefix}*'" if prefix else ""
            self.missing.append(
                f"{self.results_dir / candidates[0] / 'runs.csv'} (no such file"
                + (f"; nor {tried}" if tried else "")
                + f"; no other {self.results_dir}/*/runs.csv has a run{scope} with "
                f"{describe_criteria(status, **criteria)}){f' ({what})' if what else ''}")
        return None

    def runs(self, rs: ResultSet | None, what: str = "", required: bool = True,
             status="ok", **criteria) -> pd.DataFrame:
        """The runs of ``rs`` matching ``criteria``; records a missing item when none."""
        if rs is None:
            return pd.DataFrame()
        try:
            sel = select_runs(rs.runs, status=status, **criteria)
        except UnreadableResult as exc:
            self.missing.append(str(exc))
            return pd.DataFrame()
        if not len(sel) and required:
            label = f" ({what})" if what else ""
            crit = describe_criteria(status, **criteria)
            self.missing.append(f"{rs.runs_path}: no run with {crit}{label}")
        for _, row in sel.iterrows():
            self._use_run(rs, row)
        return sel

    def run(self, rs: ResultSet | None, what: str = "", **criteria):
        """One run (the first matching, by run_id order) as a Series, or None."""
        sel = self.runs(rs, what, **criteria)
        if not len(sel):
            return None
        return sel.sort_values("run_id").iloc[0]

    def fields(self, rs: ResultSet | None, row, keys: Iterable[str] = ("points", "faces"),
               ) -> dict | None:
        """``fields/<run_id>.npz`` of ``row`` with at least ``keys``, or None."""
        if rs is None or row is None:
            return None
        path = rs.field_path(str(row["run_id"]))
        if not path.is_file():
            self.missing.append(f"{path} (no such file)")
            return None
        try:
            d = rs.fields(str(row["run_id"]))
        except UnreadableResult as exc:
            self.missing.append(str(exc))
            return None
        absent = [k for k in keys if k not in d]
        if absent:
            self.missing.append(f"{path}: no array {', '.join(absent)}")
            return None
        if "faces" in keys and len(np.asarray(d["faces"]).reshape(-1, 3)) == 0:
            self.missing.append(f"{path}: faces is empty (grid nets must be triangulated)")
            return None
        self._use(path)
        return d

    def curve(self, rs: ResultSet | None, row, model: str, required: bool = True
              ) -> pd.DataFrame | None:
        """The ``model`` curve of ``row`` from curves.csv, or None."""
        if rs is None or row is None:
            return None
        try:
            c = rs.curve(str(row["run_id"]), model)
        except UnreadableResult as exc:
            self.missing.append(str(exc))
            return None
        if not len(c):
            if required:
                self.missing.append(f"{rs.curves_path}: no rows with run_id = {row['run_id']}"
                                    f" and model = {model}")
            return None
        return c
