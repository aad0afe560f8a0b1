"""The ``heatsim`` command: run, sweep, check, figures, bench, calibrate, reproduce.

Exit status: 0 success, 1 a failed check (or a failed single run), 2 bad input (one line on
stderr, nothing written: a bad scene, sweep or flag, a folder that cannot be written, a
results folder in use by another process), 130 interrupted by Ctrl-C and 143 by SIGTERM
(finished runs are kept; rerun to resume). Every flag is checked before anything is computed
or written. A sweep writes ``results/<sweep>/``, a single scene ``results/scenes/<scene>/``
(experiments.paths).
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

from experiments.catalogue import FIGURES_DIR, REPO_ROOT, SHIPPED_SCENES, SHIPPED_SWEEPS
from experiments.errors import RunFailed, SceneWarning
from experiments.interrupt import Terminated, terminate_as_interrupt
from experiments.paths import check_out_dir, inside, results_dir_of
from experiments.run.context import RunContext
from experiments.scene.scene import load_scene, tomllib
from experiments.sweep.sweep import MAX_GRID_POINTS, Sweep, load_sweep
from heatsim.errors import HeatsimError

__all__ = ["main", "build_parser", "REPO_ROOT", "SHIPPED_SWEEPS", "SHIPPED_SCENES"]

REPORT_FIG_DIR = FIGURES_DIR


class _BadInput(Exception):
    """A usage error found after parsing (exit 2)."""


def _parse_set(items: list[str]) -> dict:
    """``--set model.damping=4`` -> {"model.damping": 4} (the value is a TOML literal)."""
    out = {}
    for it in items or []:
        if "=" not in it:
            raise _BadInput(f"--set needs KEY=VALUE, got {it!r}")
        k, v = it.split("=", 1)
        k = k.strip()
        if k in out:
            raise _BadInput(f"--set {k} is given twice; give it once")
        try:
            out[k] = tomllib.loads(f"x = {v.strip()}")["x"]
        except tomllib.TOMLDecodeError:
            out[k] = v.strip()
    return out


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("heatsim")
    except metadata.PackageNotFoundError:  # pragma: no cover - a source tree not installed
        return "unknown"


def _add_common(p: argparse.ArgumentParser, quick=True, workers=False, out=True):
    if out:
        p.add_argument("--out", metavar="DIR", help="output directory (default: "
                       "results/<name>)")
    if quick:
        p.add_argument("--quick", action="store_true", help="coarse meshes and short "
                       "protocols (smoke test, under a minute)")
    if workers:
        p.add_argument("--workers", type=int, default=1, metavar="N",
                       help="local processes (1 = serial, default)")
        p.add_argument("--dask", metavar="ADDR", help="Dask scheduler, e.g. tcp://host:8786")
        p.add_argument("--retry-failed", action="store_true",
                       help="rerun runs stored as failed")
        p.add_argument("--no-progress", action="store_true", help="no progress bar")
        p.add_argument("--time-limit", type=float, default=None, metavar="SECONDS",
                       help="per-run time limit, at most 30 days; a run still going is "
                       "stored as failed")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="heatsim", description="Heat-conduction-analogy "
                                 "deformation model (Zhong et al., ICRA 2005) against FEM.")
    ap.add_argument("--version", action="version", version=f"heatsim {_version()}")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    p = sub.add_parser("run", help="run one scene", description="Run one scene file; writes "
                       "runs.csv, curves.csv, metadata.json and fields/ under --out "
                       "(default results/scenes/<scene>).")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scene key (TOML value), repeatable")
    _add_common(p, workers=False)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p = sub.add_parser("sweep", help="run a sweep", description="Expand a sweep file, run "
                       "every scene not yet stored, and print a summary table.")
    p.add_argument("sweep", help="sweep file (TOML)")
    _add_common(p, workers=True)
    p.add_argument("--max-points", type=int, default=MAX_GRID_POINTS, metavar="N",
                   help=f"refuse a grid of more than N points (default {MAX_GRID_POINTS})")
    p = sub.add_parser("check", help="numerical regression checks",
                       description="Rerun the golden quick scenes and compare with "
                       "results/golden/ under the tolerances stored there.")
    p.add_argument("--update", action="store_true", help="rewrite the reference files")
    p.add_argument("--golden", metavar="DIR", help="golden directory (default: "
                   "results/golden of the repository)")
    p.add_argument("--case", action="append", metavar="NAME", help="only these cases")
    p.add_argument("--out", metavar="DIR", help="also write the rerun tables here")
    p = sub.add_parser("figures", help="draw the paper figures from results/",
                       description="Redraw the figures from results/ only (paper_figures).")
    p.add_argument("--results", metavar="DIR", default="results", help="results directory")
    p.add_argument("--out", metavar="DIR", default=None, help="figure directory "
                   "(default: paper_figures/out under the current directory)")
    p = sub.add_parser("bench", help="speed benchmarks", description="Time the model's "
                       "stepping (heat solves x closures x mesh sizes, the paper's dense "
                       "Gaussian elimination), the fused kernel's scaling to 1e6 nodes, the "
                       "haptic loop, the active region, model.simulate against the fused kernel "
                       "(simulate) and the FEM solves; one CSV per suite under results/bench/.")
    _add_common(p)
    p.add_argument("--suite", action="append", choices=BENCH_SUITES,
                   help="run only this suite (repeatable; default: all)")
    p = sub.add_parser("calibrate", help="fit closure parameters to the scene's FEM reference",
                       description="Calibrate the free parameters of each closure against "
                       "the St Venant-Kirchhoff reference of a scene or sweep, as a sweep of "
                       "calibration runs (experiments.calibration); writes "
                       "results/calibration/*.json.")
    p.add_argument("scene", help="scene or sweep file (TOML)")
    p.add_argument("--closure", action="append", metavar="C",
                   help="closure to calibrate (repeatable; default: the scene's)")
    p.add_argument("--reference-level", type=int, metavar="N",
                   help="FEM surface refinement level of the reference")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    _add_common(p)
    p = sub.add_parser("reproduce", help="compute every result and draw every figure",
                       description="Run every shipped sweep and scene, draw the figures, "
                       "write results/REPORT.md.")
    _add_common(p, workers=True)
    return ap


def _out_dir(args, name: str, kind: str = "sweep") -> Path:
    """``--out`` (checked), else ``results/<name>`` (a sweep) or ``results/scenes/<name>``
    (a single scene)."""
    if getattr(args, "out", None):
        return check_out_dir(args.out)
    return results_dir_of(Path("results"), name, kind)


def _check_flags(args) -> None:
    """Every flag that can be checked alone, before anything is read, computed or written."""
    from experiments.run.runner import check_time_limit

    for flag in ("out", "golden", "results"):
        if getattr(args, flag, None):
            check_out_dir(getattr(args, flag), f"--{flag}")
    if getattr(args, "workers", 1) < 1:
        raise _BadInput(f"--workers must be >= 1, got {args.workers}")
    if getattr(args, "time_limit", None) is not None:
        check_time_limit(args.time_limit)
    if getattr(args, "max_points", 1) < 1:
        raise _BadInput(f"--max-points must be >= 1, got {args.max_points}")
    if getattr(args, "dask", None):
        from experiments.sweep.executors import parse_dask_address

        parse_dask_address(args.dask)


def _dask_client(args):
    """The Dask client of ``--dask`` (connected now, with a timeout), or None."""
    if not getattr(args, "dask", None):
        return None
    from experiments.sweep.executors import connect_dask

    return connect_dask(args.dask)


def _context(args) -> RunContext:
    """Calibration records from results/calibration; FEM solves cached in --out/fem_cache, or
    the shared results/fem_cache."""
    from experiments.calibration.records import CALIBRATION_DIR

    root = Path(args.out) if getattr(args, "out", None) else Path("results")
    return RunContext(CALIBRATION_DIR, root / "fem_cache")


def _cmd_run(args) -> int:
    from experiments.sweep.driver import preflight_sweep, run_sweep, summary_table

    scene = load_scene(args.scene, quick=args.quick, overrides=_parse_set(args.set))
    sweep = Sweep.from_scene(scene)
    preflight_sweep(sweep)
    out = _out_dir(args, scene.name, "scene")
    runs = run_sweep(sweep, out, progress=not args.no_progress, context=_context(args))
    print(summary_table(runs))
    print(f"results in {out}")
    row = runs[runs["run_id"] == scene.run_id]
    if len(row) and row["status"].iloc[0] == "failed":
        print(f"heatsim: run failed: {row['message'].iloc[0]}", file=sys.stderr)
        return 1
    return 0


def _cmd_sweep(args) -> int:
    from experiments.sweep.driver import preflight_sweep, run_sweep, summary_table

    sweep = load_sweep(args.sweep, quick=args.quick, max_points=args.max_points)
    preflight_sweep(sweep)
    out = _out_dir(args, sweep.name)
    client = _dask_client(args)
    try:
        runs = run_sweep(sweep, out, workers=args.workers, dask=client,
                         progress=not args.no_progress, retry_failed=args.retry_failed,
                         time_limit=args.time_limit, context=_context(args))
    finally:
        if client is not None:
            client.close()
    print(summary_table(runs, sweep.axes))
    print(f"results in {out}")
    n_failed = int((runs["status"] == "failed").sum()) if len(runs) else 0
    n_missing = len(sweep.scenes) - len(runs)
    if n_failed or n_missing:
        print(f"heatsim: {n_failed} run(s) failed, {n_missing} not finished, of "
              f"{len(sweep.scenes)} (see the message column of {out / 'runs.csv'}; rerun to "
              f"resume, --retry-failed to rerun failed ones)", file=sys.stderr)
        return 1
    return 0


def _cmd_check(args) -> int:
    from experiments.studies.golden import GOLDEN_DIR, check_golden, update_golden

    gdir = Path(args.golden) if args.golden else GOLDEN_DIR
    if args.update:
        written = update_golden(gdir, cases=args.case, out=args.out)
        print(f"updated {len(written)} golden file(s) in {gdir}")
        return 0
    report = check_golden(gdir, cases=args.case, out=args.out)
    print(report.text())
    return 0 if report.passed else 1


def _cmd_figures(args) -> int:
    from paper_figures import draw_all

    out = args.out or str(REPORT_FIG_DIR)
    drawn = draw_all(args.results, out, strict=False)
    for files in drawn.values():
        for f in files:
            print(f"wrote {f}")
    missing = getattr(drawn, "missing", None)
    failed = getattr(drawn, "failed", None) or {}
    if missing is not None:
        print(f"heatsim: some figures are missing results:\n{missing}", file=sys.stderr)
    for name, why in failed.items():
        print(f"heatsim: figure {name} not drawn: {why}", file=sys.stderr)
    return 1 if missing is not None or failed else 0


BENCH_SUITES = ("model", "fem", "scaling", "dense_gauss", "haptic", "active_region", "simulate")


def _cmd_bench(args) -> int:
    """Run the benchmark suites; each writes its own CSV under the output folder."""
    import pandas as pd

    from experiments.atomic import atomic_write_csv, atomic_write_json
    from experiments.provenance import collect_metadata
    from experiments.studies.bench import run_bench
    from experiments.studies.bench_haptic import run_active_region_bench, run_haptic_bench
    from experiments.studies.bench_scaling import run_dense_gauss_bench, run_scaling_bench
    from experiments.studies.bench_simulate import run_simulate_bench
    from reference_fem.bench import run_fem_bench

    realtime = {"scaling": run_scaling_bench, "dense_gauss": run_dense_gauss_bench,
                "haptic": run_haptic_bench, "active_region": run_active_region_bench,
                "simulate": run_simulate_bench}

    suites = args.suite or list(BENCH_SUITES)
    out = check_out_dir(args.out) if args.out else Path("results") / "bench"
    out.mkdir(parents=True, exist_ok=True)
    frames = []
    for suite in suites:
        if suite == "model":  # prints its own table, writes heatsim.csv
            df = run_bench(args.quick, out)
        elif suite == "fem":
            df = run_fem_bench(args.quick)
            atomic_write_csv(inside(out, "fem.csv"), df)
        else:
            df = realtime[suite](args.quick, out)
        if suite != "model":
            with pd.option_context("display.width", 200, "display.max_columns", 30):
                print(f"-- {suite}")
                print(df.to_string(index=False))
        frames.append(df.assign(suite=suite))
    atomic_write_csv(inside(out, "bench.csv"), pd.concat(frames, ignore_index=True))
    atomic_write_json(inside(out, "metadata.json"),
                      collect_metadata(extra={"suites": suites, "quick": args.quick}))
    print(f"results in {out} (one CSV per suite; bench.csv: every suite, one row per case)")
    return 0


def _cmd_calibrate(args) -> int:
    from experiments.calibration.command import calibrate_command
    from experiments.calibration.fit import FREE_PARAMETERS

    for cl in args.closure or []:
        if cl not in FREE_PARAMETERS:
            raise _BadInput(f"--closure must be one of {', '.join(sorted(FREE_PARAMETERS))} "
                            f"(the closures with free parameters to fit), got {cl!r}")
    if not Path(args.scene).exists():
        raise FileNotFoundError(f"scene or sweep file not found: {args.scene}")
    try:
        records = calibrate_command(args.scene, quick=args.quick, out=args.out,
                                    closures=args.closure, progress=not args.no_progress,
                                    reference_level=args.reference_level)
    except RunFailed as exc:
        print(f"heatsim: {exc}", file=sys.stderr)
        return 1
    first = ("name", "closure", "log_space", "bounds_factor", "cost", "evaluations", "status",
             "message", "wall_time", "scene")
    for rec in records:
        keys = [k for k in first if k in rec] + [k for k in rec if k not in first]
        scalars = {k: rec[k] for k in keys if isinstance(rec[k], (int, float, str))}
        print(", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                        for k, v in scalars.items()))
    return 0


def _cmd_reproduce(args) -> int:
    from experiments.reproduce import reproduce

    client = _dask_client(args)
    try:
        return reproduce(quick=args.quick, workers=args.workers, dask=client,
                         out=args.out or "results", progress=not args.no_progress)
    finally:
        if client is not None:
            client.close()


_COMMANDS = {"run": _cmd_run, "sweep": _cmd_sweep, "check": _cmd_check,
             "figures": _cmd_figures, "bench": _cmd_bench, "calibrate": _cmd_calibrate,
             "reproduce": _cmd_reproduce}


#: what an interruption leaves behind, per command
_INTERRUPTED = {
    "run": "finished runs are stored, rerun to resume",
    "sweep": "finished runs are stored, rerun to resume",
    "calibrate": "finished runs are stored, rerun to resume",
    "reproduce": "finished runs are stored, rerun to resume",
    "figures": "each figure is written whole or not at all; the ones written are complete",
    "check": "nothing was written",
    "bench": "the suites finished so far are written",
}

#: warnings the command prints as one line ("heatsim: warning: ...")
_ONE_LINE_WARNINGS = (SceneWarning,)


def _show_warning(message, category, filename, lineno, file=None, line=None,
                  _default=warnings.showwarning):
    if issubclass(category, _ONE_LINE_WARNINGS):
        print(f"heatsim: warning: {' '.join(str(message).split())}", file=sys.stderr)
    else:
        _default(message, category, filename, lineno, file, line)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``heatsim`` console script; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help and --version (0) or a usage error (2)
        return int(exc.code or 0)
    old_show = warnings.showwarning
    warnings.showwarning = _show_warning
    try:
        with terminate_as_interrupt():
            _check_flags(args)
            return _COMMANDS[args.command](args)
    except KeyboardInterrupt as exc:
        status = exc.exit_status if isinstance(exc, Terminated) else 130
        how = "terminated (SIGTERM)" if isinstance(exc, Terminated) else "interrupted"
        print(f"heatsim: {how}; {_INTERRUPTED.get(args.command, '')}", file=sys.stderr)
        return status
    except (HeatsimError, FileNotFoundError, tomllib.TOMLDecodeError, _BadInput) as exc:
        msg = " ".join(str(exc).split())
        print(f"heatsim: error: {msg}", file=sys.stderr)
        return 2
    except OSError as exc:  # a folder or file that cannot be written: name it
        what = f"{exc.strerror or exc}" + (f": {exc.filename}" if exc.filename else "")
        print(f"heatsim: error: cannot write: {' '.join(what.split())}", file=sys.stderr)
        return 2
    finally:
        warnings.showwarning = old_show


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
