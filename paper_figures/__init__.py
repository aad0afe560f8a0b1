"""Paper figures redrawn from ``results/`` only (STYLE.md points 10, 11).

Each figure module (``fig3``, ``fig4``, ``fig5``, ``profiles``, ``error_maps``,
``heatmap``, ``pareto``, ``large_deformation``) has ``FIGURES`` (name -> caption) and
``draw(results_dir, out_dir) -> list[Path]``, which raises :class:`MissingResults` naming
every result file it needs and cannot find. Each is also a script:
``python -m paper_figures.fig5 --results results --out paper_figures/out``.

:func:`draw_all` draws every figure it can and collects what is missing for the others (an
unreadable result file counts as missing: it names the file); a figure that fails in any
other way is recorded with its error and the remaining figures are drawn all the same.
:func:`figure_index` lists the drawn figures with captions for results/REPORT.md.

A figure whose result files are missing is reported as missing (that is data); a figure
module that cannot be imported (say, matplotlib is not installed) raises an ImportError
naming the module: it is never taken for missing results.

This package reads result files and never imports a solver (heatsim, reference_fem,
experiments); ``tests/test_architecture.py`` checks its imports and
``tests/paper_figures/test_figures.py`` what it loads.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

from paper_figures.io import (
    MissingResults,
    ResultSet,
    UnreadableResult,
    find_column,
    select_runs,
)

__all__ = [
    "CORE_MODULES",
    "MODULES",
    "MissingResults",
    "DrawnFigures",
    "FiguresFailed",
    "ResultSet",
    "draw_all",
    "figure_index",
    "find_column",
    "select_runs",
    "main",
]

#: the figures drawn from the sweeps' result sets, in drawing (and report) order
CORE_MODULES = ("fig3", "fig4", "fig5", "profiles", "error_maps", "heatmap")
#: every figure module of this package, in drawing (and report) order: the core figures, the
#: speed-against-error figure (from ``results/pareto/summary.csv``), the invalidation figure
#: (``results/pareto_invalidation/invalidation_summary.csv``) and the large-deformation figure
#: (``results/large_deformation/``). A module listed here that cannot be imported is an error
#: naming it, never a missing figure.
MODULES = CORE_MODULES + ("pareto", "invalidation", "large_deformation")

#: the default figure folder: relative to the current directory, as the default results folder
#: is (a figure is never written into the installed package's folder)
DEFAULT_OUT = Path("paper_figures") / "out"


class DrawnFigures(dict):
    """``{figure name: [written files]}``; ``.missing`` is a MissingResults or None;
    ``.failed`` is ``{figure module: "ErrorType: message"}`` of the figures that failed."""

    missing: MissingResults | None = None
    failed: dict

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.failed = {}


class FiguresFailed(Exception):
    """Figures that could not be drawn for a reason other than missing results (strict
    mode); ``.failed`` maps each to its error, ``.written`` holds what was drawn."""

    def __init__(self, failed: dict, written: dict):
        self.failed, self.written = dict(failed), dict(written)
        super().__init__("figures not drawn: " + "; ".join(f"{k}: {v}" for k, v in
                                                           self.failed.items()))


def _module(name: str):
    """The figure module ``paper_figures.<name>``; an ImportError names it."""
    try:
        return importlib.import_module(f"paper_figures.{name}")
    except ImportError as exc:
        raise type(exc)(f"figure module paper_figures.{name} cannot be imported: {exc}",
                        name=exc.name, path=exc.path) from exc


def draw_all(results_dir="results", out_dir=DEFAULT_OUT, strict: bool = True,
             only=None) -> DrawnFigures:
    """Draw every figure from ``results_dir`` into ``out_dir``.

    Every figure that has its results is drawn, whatever is missing for the others. The
    returned dict maps each drawn figure module to the files it wrote. If anything is
    missing, ``strict=True`` then raises one :class:`MissingResults` listing, per figure,
    every missing file (its ``.written`` holds the dict of what was drawn); with
    ``strict=False`` the dict is returned with ``.missing`` set. A figure that raises
    anything else (a result file that reads but is not what the figure expects) is recorded in
    ``.failed`` and the others are drawn; ``strict=True`` then raises :class:`FiguresFailed`
    (after MissingResults, if anything is missing too).
    """
    drawn = DrawnFigures()
    missing: dict[str, list[str]] = {}
    for name in only or MODULES:
        module = _module(name)  # a module that cannot be imported is an error, at once
        try:
            drawn[name] = module.draw(results_dir, out_dir)
        except MissingResults as exc:
            for fig, items in exc.missing.items():
                missing.setdefault(fig, []).extend(items)
        except UnreadableResult as exc:
            missing.setdefault(name, []).append(str(exc))
        except Exception as exc:  # noqa: BLE001 - one figure's failure stops only that one
            drawn.failed[name] = f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
    if missing:
        drawn.missing = MissingResults(missing)
        if strict:
            drawn.missing.written = dict(drawn)
            raise drawn.missing
    if drawn.failed and strict:
        raise FiguresFailed(drawn.failed, dict(drawn))
    return drawn


def figure_index(out_dir=DEFAULT_OUT) -> list[tuple[str, Path, str]]:
    """``[(figure name, PNG path, caption)]`` of the figures drawn in ``out_dir``, in order.

    Read from the ``<name>.json`` sidecars; figures not drawn are left out.
    """
    out = Path(out_dir)
    order = []
    for mod in MODULES:
        order += list(_module(mod).FIGURES)
    items = []
    for name in order:
        side = out / f"{name}.json"
        png = out / f"{name}.png"
        if side.is_file() and png.is_file():
            try:
                rec = json.loads(side.read_text(encoding="utf-8"))
            except (OSError, ValueError):  # a sidecar that does not read: not drawn
                continue
            items.append((name, png, rec.get("caption", "") if isinstance(rec, dict) else ""))
    return items


def main(argv=None, only=None) -> int:
    """Command line of ``python -m paper_figures.<figure>`` (and of draw_all)."""
    ap = argparse.ArgumentParser(description="Draw paper figures from result files only.")
    ap.add_argument("--results", default="results", help="results directory")
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="figure directory")
    args = ap.parse_args(argv)
    try:
        drawn = draw_all(args.results, args.out, strict=True, only=only)
    except (MissingResults, FiguresFailed) as exc:
        for files in getattr(exc, "written", {}).values():
            for f in files:
                print(f"wrote {f}")
        print(str(exc), file=sys.stderr)
        return 2
    for files in drawn.values():
        for f in files:
            print(f"wrote {f}")
    return 0
