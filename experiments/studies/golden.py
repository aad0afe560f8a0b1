"""Numerical regression checks against committed reference tables (results/golden/).

``results/golden/cases.toml`` lists the cases: a scene file (relative to that directory), a
table of overrides, always run with ``quick=True`` (coarse meshes, short protocols)::

    [[case]]
    name = "A_steady_triangle_fem"
    scene = "../../experiments/scenes/validation_superquadric.toml"
    set = {"model.heat" = "steady"}

Each case has ``results/golden/<name>.csv`` with columns ``quantity, value, atol, rtol``:
every deterministic number of the run (``status``, the ``metric.*`` columns, and the contact
curves of every model sampled at fixed fractions of their time span,
``curve.<model>.<force|displacement>@<fraction>``). A quantity passes when
``|new - ref| <= atol + rtol * |ref|`` (NaN matches NaN; strings must be equal). The check
fails when cases.toml lists no case, when a case's file is missing, when the file lacks one of
the four columns, when a reference quantity is not produced any more, when the run produces a
quantity the file does not have, or when the folder holds a ``<name>.csv`` of no listed case
(an orphan: a case removed from cases.toml would otherwise go unchecked). Before any case
runs, every reference file is read and checked: a file that is not UTF-8 CSV text, a quantity
listed twice, or a tolerance that is not a finite number >= 0 (a NaN, infinite or negative
tolerance would let any change pass) is a SceneError naming the file, the quantity and the
value (exit status 2). Case names are plain file names
(experiments.paths.check_name). ``update_golden`` rewrites the files and keeps the tolerances
already there.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from experiments.atomic import atomic_write_csv
from experiments.catalogue import GOLDEN_DIR as _GOLDEN_DIR
from experiments.errors import SceneError
from experiments.inputs import read_text
from experiments.paths import check_name, inside
from experiments.scene.scene import load_scene, read_toml

__all__ = ["GOLDEN_DIR", "GoldenCase", "CheckReport", "load_cases", "quantities",
           "default_tolerance", "check_golden", "update_golden", "CURVE_FRACTIONS"]

GOLDEN_DIR = _GOLDEN_DIR
CURVE_FRACTIONS = (0.25, 0.5, 0.75, 1.0)
_COLUMNS = ["quantity", "value", "atol", "rtol"]


@dataclass(frozen=True)
class GoldenCase:
    name: str
    scene: Path
    overrides: dict = field(default_factory=dict)


def load_cases(gdir: str | os.PathLike = GOLDEN_DIR) -> list[GoldenCase]:
    """The cases of ``gdir/cases.toml``."""
    gdir = Path(gdir)
    path = gdir / "cases.toml"
    if not path.exists():
        raise FileNotFoundError(f"golden case list not found: {path}")
    data = read_toml(path, "golden case list")
    unknown = sorted(set(data) - {"case"})
    if unknown:
        raise SceneError(f"{path}: unknown key '{unknown[0]}' (cases are [[case]] tables)")
    if not isinstance(data.get("case", []), list):
        raise SceneError(f"{path}: case must be a list of [[case]] tables")
    out, names = [], set()
    for i, c in enumerate(data.get("case", [])):
        if not isinstance(c, dict) or "name" not in c or "scene" not in c:
            raise SceneError(f"{path}: case[{i}] needs name and scene")
        extra = set(c) - {"name", "scene", "set"}
        if extra:
            raise SceneError(f"{path}: case[{i}]: unknown key '{sorted(extra)[0]}' "
                             "(allowed: name, scene, set)")
        name = check_name(c["name"], f"{path}: case[{i}].name")
        if name in names:
            raise SceneError(f"{path}: case[{i}].name {name!r} is used twice")
        names.add(name)
        if not isinstance(c["scene"], str) or not isinstance(c.get("set", {}), dict):
            raise SceneError(f"{path}: case[{i}]: scene must be a path (a string) and set a "
                             "table of scene keys")
        out.append(GoldenCase(name, (gdir / c["scene"]).resolve(), dict(c.get("set", {}))))
    return out


def quantities(row: dict, curves: pd.DataFrame) -> dict:
    """The compared numbers of one run: status, metric.* and sampled curves."""
    q: dict = {"status": row.get("status", "ok")}
    for k in sorted(row):
        if k.startswith("status."):
            q[k] = str(row[k])
        if k.startswith("metric."):
            v = row[k]
            q[k] = float(v) if v is not None else float("nan")
    if curves is not None and len(curves):
        for model in sorted(set(curves["model"])):
            c = curves[curves["model"] == model]
            t = np.asarray(c["time"], float)
            span = t[-1] - t[0]
            for frac in CURVE_FRACTIONS:
                tq = t[0] + frac * span
                for col in ("force", "displacement"):
                    q[f"curve.{model}.{col}@{frac:g}"] = float(
                        np.interp(tq, t, np.asarray(c[col], float)))
    return q


def default_tolerance(quantity: str) -> tuple[float, float]:
    """(atol, rtol) for a new quantity: exact for counts and flags, else rtol 1e-6."""
    if quantity.endswith("newton_iterations"):
        return 0.0, 1.0  # a solver cost, not a result: up to a factor 2 passes
    exact = ("n_steps", "equilibrium", "drifting", "n_nodes")
    if quantity.endswith(exact) or quantity.startswith("status"):
        return 0.0, 0.0
    if "displacement" in quantity:
        return 1e-12, 1e-6  # m
    if "force" in quantity:
        return 1e-9, 1e-6  # N
    return 1e-9, 1e-6


@dataclass
class Deviation:
    case: str
    quantity: str
    ref: object
    new: object
    atol: float
    rtol: float

    @property
    def ratio(self) -> float:
        """|new - ref| / (atol + rtol |ref|); > 1 fails, inf for a mismatch of kind."""
        if isinstance(self.ref, str) or isinstance(self.new, str):
            return 0.0 if str(self.ref) == str(self.new) else math.inf
        a, b = float(self.ref), float(self.new)
        if math.isnan(a) and math.isnan(b):
            return 0.0
        if math.isnan(a) or math.isnan(b):
            return math.inf
        tol = self.atol + self.rtol * abs(a)
        d = abs(a - b)
        if tol == 0:
            return 0.0 if d == 0 else math.inf
        return d / tol


@dataclass
class CheckReport:
    problems: list = field(default_factory=list)     # missing files / columns / quantities
    deviations: list = field(default_factory=list)   # every compared quantity
    n_cases: int = 0

    @property
    def failures(self) -> list:
        return [d for d in self.deviations if d.ratio > 1.0]

    @property
    def passed(self) -> bool:
        return not self.problems and not self.failures

    def text(self, n_worst: int = 10) -> str:
        lines = []
        worst = sorted(self.deviations, key=lambda d: -d.ratio)[:n_worst]
        if worst:
            lines.append("worst deviations (|new - ref| / (atol + rtol |ref|); > 1 fails):")
            for d in worst:
                lines.append(f"  {d.ratio:10.3g}  {d.case}: {d.quantity}  ref={d.ref!r} "
                             f"new={d.new!r} (atol={d.atol:g}, rtol={d.rtol:g})")
        for p in self.problems:
            lines.append(f"  PROBLEM  {p}")
        n_fail = len(self.failures) + len(self.problems)
        verdict = "PASSED" if self.passed else f"FAILED ({n_fail} problem(s))"
        lines.append(f"heatsim check: {self.n_cases} case(s), {len(self.deviations)} "
                     f"quantities: {verdict}")
        return "\n".join(lines)


def _run_case(case: GoldenCase, run_fn=None, out=None):
    from experiments.run.runner import execute_run, run_scene

    scene = load_scene(case.scene, quick=True, overrides=case.overrides, name=case.name)
    res = execute_run((run_fn or run_scene, scene.to_dict()))
    curves = pd.DataFrame(res["curves"])
    if out is not None:
        from experiments.sweep.store import ResultStore

        store = ResultStore(Path(out))
        with store.locked():
            store.create()
            store.write_record(res["run_id"], res["row"], curves, res["fields"])
            store.consolidate()
    return res["row"], curves


def _select(cases, names):
    if not names:
        return cases
    known = {c.name for c in cases}
    bad = [n for n in names if n not in known]
    if bad:
        raise SceneError(f"unknown golden case {bad[0]!r}; known: {', '.join(sorted(known))}")
    return [c for c in cases if c.name in names]


def _read_reference(path: Path) -> pd.DataFrame:
    """A reference file as text columns; SceneError when it is not CSV text, or when a value
    or a tolerance does not parse or a tolerance is not a finite number >= 0."""
    import io

    text = read_text(path, "golden reference file")
    try:
        ref = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, ValueError) as exc:
        raise SceneError(f"{path}: not a golden reference table (CSV with columns "
                         f"{', '.join(_COLUMNS)}): {' '.join(str(exc).split())}") from exc
    for col in ("atol", "rtol"):
        if col not in ref.columns:
            continue
        for qn, v in zip(ref.get("quantity", ref.index.astype(str)), ref[col], strict=True):
            try:
                x = float(v)
            except ValueError:
                x = None
            if x is None or not math.isfinite(x) or x < 0:
                raise SceneError(f"{path}: {col} of {qn} must be a finite number >= 0 (a NaN, "
                                 f"infinite or negative tolerance passes any change), got {v!r}")
    if "quantity" in ref.columns:
        dup = ref["quantity"][ref["quantity"].duplicated()]
        if len(dup):
            raise SceneError(f"{path}: quantity {dup.iloc[0]} is listed twice")
    return ref


def _parse(v: str):
    try:
        return float(v)
    except ValueError:
        return v


def orphan_files(gdir, cases) -> list[Path]:
    """The ``<name>.csv`` files of ``gdir`` that belong to no case."""
    names = {c.name for c in cases}
    return sorted(p for p in Path(gdir).glob("*.csv") if p.stem not in names)


def check_golden(gdir=GOLDEN_DIR, cases=None, run_fn=None, out=None) -> CheckReport:
    """Rerun every case and compare it with its reference file (every reference file is read
    and checked first, so a bad one stops the check before anything runs)."""
    gdir = Path(gdir)
    report = CheckReport()
    all_cases = load_cases(gdir)
    selected = _select(all_cases, cases)
    if not all_cases:
        report.problems.append(f"{gdir / 'cases.toml'} lists no case: nothing is checked")
    for orphan in orphan_files(gdir, all_cases):
        report.problems.append(f"{orphan} belongs to no case of {gdir / 'cases.toml'} (an "
                               "orphan reference: restore its case or delete the file)")
    refs = {}
    for case in selected:
        path = inside(gdir, f"{case.name}.csv")
        if path.exists():
            refs[case.name] = _read_reference(path)
    for case in selected:
        report.n_cases += 1
        path = gdir / f"{case.name}.csv"
        if case.name not in refs:
            report.problems.append(f"{case.name}: reference file {path} is missing")
            continue
        ref = refs[case.name]
        missing_cols = [c for c in _COLUMNS if c not in ref.columns]
        if missing_cols:
            report.problems.append(f"{case.name}: {path.name} lacks column(s) "
                                   f"{', '.join(missing_cols)}")
            continue
        row, curves = _run_case(case, run_fn, out)
        new = quantities(row, curves)
        for _, r in ref.iterrows():
            qn = r["quantity"]
            if qn not in new:
                report.problems.append(f"{case.name}: quantity {qn} is no longer produced")
                continue
            report.deviations.append(Deviation(case.name, qn, _parse(r["value"]), new[qn],
                                               float(r["atol"]), float(r["rtol"])))
        extra = sorted(set(new) - set(ref["quantity"]))
        for qn in extra:
            report.problems.append(f"{case.name}: quantity {qn} is not in {path.name} "
                                   "(run heatsim check --update)")
    return report


def update_golden(gdir=GOLDEN_DIR, cases=None, run_fn=None, out=None) -> list[Path]:
    """Rerun the cases and rewrite their reference files, keeping existing tolerances."""
    gdir = Path(gdir)
    written = []
    tols = {}
    selected = _select(load_cases(gdir), cases)
    for case in selected:  # every kept tolerance is read and checked before anything runs
        path = inside(gdir, f"{case.name}.csv")
        tols[case.name] = {}
        if path.exists():
            old = _read_reference(path)
            if set(_COLUMNS) <= set(old.columns):
                tols[case.name] = {q: (float(a), float(r)) for q, a, r in
                                   zip(old["quantity"], old["atol"], old["rtol"], strict=False)}
    for case in selected:
        path = inside(gdir, f"{case.name}.csv")
        tol = tols[case.name]
        row, curves = _run_case(case, run_fn, out)
        new = quantities(row, curves)
        recs = []
        for qn, v in new.items():
            a, r = tol.get(qn, default_tolerance(qn))
            recs.append({"quantity": qn, "value": v if isinstance(v, str) else repr(float(v)),
                         "atol": a, "rtol": r})
        atomic_write_csv(path, pd.DataFrame(recs, columns=_COLUMNS))
        written.append(path)
    return written
