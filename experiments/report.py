"""results/REPORT.md and the figures of ``heatsim reproduce`` (experiments.reproduce).

:func:`write_report` builds results/REPORT.md from the results tables only: one section per
results directory of plain scene runs (sweeps ``results/<sweep>/``, then single scenes
``results/scenes/<scene>/``, headed ``scenes/<scene>``; status counts and the main metrics; a
runs.csv that does not read is named, not a crash), then each study's own section (the
speed-against-error study's budgets and summary, the calibrations), written by the study from
its tables (experiments.studies.kinds). :func:`draw_figures` draws what
paper_figures can draw from the results and lists the figures.
"""

from __future__ import annotations

import datetime as _dt
import os
import sys
from pathlib import Path

import pandas as pd

from experiments.atomic import atomic_write_text
from experiments.catalogue import FIGURES_DIR
from experiments.paths import SCENES_DIR, inside
from experiments.studies.kinds import study_kind

__all__ = ["write_report", "draw_figures", "REPORT_METRICS"]

#: metrics shown in the report tables, when present
REPORT_METRICS = ("metric.hca.contact_displacement", "metric.hca.peak_force",
                  "metric.hca.nonlinearity", "metric.fem_linear.disp_rms",
                  "metric.fem_linear.curve_l2", "metric.fem_linear.stiffness_ratio",
                  "metric.fem_svk.disp_rms", "metric.fem_svk.curve_l2",
                  "metric.fem_svk.stiffness_ratio", "time.per_step")


def _markdown_table(df: pd.DataFrame) -> str:
    cols = list(df.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            cells.append(f"{v:.4g}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


_NOT_PARAMETERS = ("metric.", "time.", "status", "message", "given.", "run_id", "name",
                   "description")


def _varying_parameters(runs: pd.DataFrame) -> list[str]:
    """The scene columns that differ between the runs of a sweep (its axes, as stored)."""
    cols = [c for c in runs.columns if "." in c and not c.startswith(_NOT_PARAMETERS)]
    return [c for c in cols if runs[c].astype(str).nunique() > 1]


def write_report(results_dir: str | os.PathLike = "results", path=None,
                 figures_note: str = "") -> Path:
    """Write ``results_dir/REPORT.md`` (or ``path``) from every ``*/runs.csv`` found."""
    root = Path(results_dir)
    path = Path(path) if path else inside(root, "REPORT.md")
    parts = ["# Results report", "",
             f"Generated {_dt.datetime.now(_dt.timezone.utc).isoformat(timespec='seconds')} "
             f"from `{root}` by `experiments.report.write_report`.", ""]
    if figures_note:
        parts += [figures_note, ""]
    studies = []
    tables = sorted(root.glob("*/runs.csv")) + sorted(root.glob(f"{SCENES_DIR}/*/runs.csv"))
    for runs_csv in tables:
        name = str(runs_csv.parent.relative_to(root).as_posix())
        if name == "golden":
            continue
        try:
            runs = pd.read_csv(runs_csv)
        except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            parts += [f"## {name}", "", f"({runs_csv} cannot be read: "
                      f"{type(exc).__name__}: {' '.join(str(exc).split())[:200]})", ""]
            continue
        if "status" not in runs.columns:
            parts += [f"## {name}", "", f"({runs_csv} has no status column)", ""]
            continue
        kinds = sorted(set(runs["study.kind"])) if "study.kind" in runs else ["scene"]
        reports = [study_kind(k).report for k in kinds if study_kind(k).report is not None]
        if reports:
            studies += [rep(runs_csv.parent) for rep in reports]
            continue
        parts += [f"## {name}", ""]
        if not len(runs):
            parts += ["(no runs)", ""]
            continue
        counts = runs["status"].value_counts().to_dict()
        parts.append(", ".join(f"{k}: {v}" for k, v in sorted(counts.items())) + "")
        parts.append("")
        show = ["run_id", "status"] + _varying_parameters(runs) + [m for m in REPORT_METRICS
                                                                 if m in runs]
        tab = runs[show].copy()
        tab.columns = [c.replace("metric.", "") for c in tab.columns]
        parts += [_markdown_table(tab), ""]
        failed = runs[runs["status"] != "ok"]
        for _, r in failed.iterrows():
            parts.append(f"- {r['run_id']} {r['status']}: {str(r['message'])[:300]}")
        if len(failed):
            parts.append("")
    parts += [sec + "\n" for sec in studies if sec]
    root.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, "\n".join(parts) + "\n")
    return path


def draw_figures(results_dir, fig_dir=None) -> str:
    """Draw what paper_figures can draw; return a Markdown note (figures, captions, misses)."""
    from paper_figures import draw_all, figure_index

    fig_dir = Path(fig_dir) if fig_dir else FIGURES_DIR
    drawn = draw_all(str(results_dir), str(fig_dir), strict=False)
    lines = [f"Figures drawn into `{fig_dir}`:", ""]
    for _name, png, caption in figure_index(fig_dir):
        lines.append(f"- `{png.name}`: {caption}")
    missing = getattr(drawn, "missing", None)
    if missing is not None:
        lines += ["", "Not drawn (missing results):", ""]
        for fig, items in missing.missing.items():
            lines += [f"- {fig}: {item}" for item in items]
        print(f"heatsim: some figures are missing:\n{missing}", file=sys.stderr)
    return "\n".join(lines)
