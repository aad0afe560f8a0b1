"""The ``heatsim`` command: run, sweep, check, figures, bench, calibrate, reproduce.

Exit status: 0 success, 1 a failed check (or a failed single run), 2 bad input (one line on
stderr, nothing written), 130 interrupted (finished runs are kept; rerun to resume).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.catalogue import FIGURES_DIR, REPO_ROOT, SHIPPED_SCENES, SHIPPED_SWEEPS
from experiments.errors import RunFailed
from experiments.run.context import RunContext
from experiments.scene.scene import load_scene, tomllib
from experiments.sweep.sweep import Sweep, load_sweep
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
        try:
            out[k.strip()] = tomllib.loads(f"x = {v.strip()}")["x"]
        except tomllib.TOMLDecodeError:
            out[k.strip()] = v.strip()
    return out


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
                       help="per-run time limit; a run still going is stored as failed")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="heatsim", description="Heat-conduction-analogy "
                                 "deformation model (Zhong et al., ICRA 2005) against FEM.")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    p = sub.add_parser("run", help="run one scene", description="Run one scene file; writes "
                       "runs.csv, curves.csv, metadata.json and fields/ under --out.")
    p.add_argument("scene", help="scene file (TOML)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="override a scene key (TOML value), repeatable")
    _add_common(p, workers=False)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p = sub.add_parser("sweep", help="run a sweep", description="Expand a sweep file, run "
                       "every scene not yet stored, and print a summary table.")
    p.add_argument("sweep", help="sweep file (TOML)")
    _add_common(p, workers=True)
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
                   "(default: paper_figures/out)")
    p = sub.add_parser("bench", help="speed benchmarks", description="Time the model's "
                       "stepping (heat solves x closures x mesh sizes, the paper's dense "
                       "Gaussian elimination), the fused kernel's scaling to 1e6 nodes, the "
                       "haptic loop, the active region, model.simulate against the fused kernel "
                       "(simulate) and the FEM solves; one CSV per suite "
                       "under results/bench/.")
    _add_common(p)
    p.add_argument("--suite", action="append", choices=BENCH_SUITES,
                   help="run only this suite (repeatable; default: all)")
    p = sub.add_parser("calibrate", help="fit closure parameters to an SVK reference",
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


def _out_dir(args, name: str) -> Path:
    return Path(args.out) if getattr(args, "out", None) else Path("results") / name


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
    out = _out_dir(args, scene.name)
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

    if args.workers < 1:
        raise _BadInput(f"--workers must be >= 1, got {args.workers}")
    sweep = load_sweep(args.sweep, quick=args.quick)
    preflight_sweep(sweep)
    out = _out_dir(args, sweep.name)
    if args.time_limit is not None and not args.time_limit > 0:
        raise _BadInput(f"--time-limit must be > 0, got {args.time_limit}")
    runs = run_sweep(sweep, out, workers=args.workers, dask=args.dask,
                     progress=not args.no_progress, retry_failed=args.retry_failed,
                     time_limit=args.time_limit, context=_context(args))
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
    if missing is not None:
        print(f"heatsim: some figures are missing results:\n{missing}", file=sys.stderr)
        return 1
    return 0


BENCH_SUITES = ("model", "fem", "scaling", "dense_gauss", "haptic", "active_region",
                "simulate")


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
    out = _out_dir(args, "bench")
    out.mkdir(parents=True, exist_ok=True)
    frames = []
    for suite in suites:
        if suite == "model":  # prints its own table, writes heatsim.csv
            df = run_bench(args.quick, out)
        elif suite == "fem":
            df = run_fem_bench(args.quick)
            atomic_write_csv(out / "fem.csv", df)
        else:
            df = realtime[suite](args.quick, out)
        if suite != "model":
            with pd.option_context("display.width", 200, "display.max_columns", 30):
                print(f"-- {suite}")
                print(df.to_string(index=False))
        frames.append(df.assign(suite=suite))
    atomic_write_csv(out / "bench.csv", pd.concat(frames, ignore_index=True))
    atomic_write_json(out / "metadata.json",
                      collect_metadata(extra={"suites": suites, "quick": args.quick}))
    print(f"results in {out} (one CSV per suite; bench.csv: every suite, one row per case)")
    return 0


def _cmd_calibrate(args) -> int:
    from experiments.calibration.command import calibrate_command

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

    return reproduce(quick=args.quick, workers=args.workers, dask=args.dask,
                     out=args.out or "results", progress=not args.no_progress)


_COMMANDS = {"run": _cmd_run, "sweep": _cmd_sweep, "check": _cmd_check,
             "figures": _cmd_figures, "bench": _cmd_bench, "calibrate": _cmd_calibrate,
             "reproduce": _cmd_reproduce}


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``heatsim`` console script; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return _COMMANDS[args.command](args)
    except KeyboardInterrupt:
        print("heatsim: interrupted; finished runs are stored, rerun to resume",
              file=sys.stderr)
        return 130
    except (HeatsimError, FileNotFoundError, tomllib.TOMLDecodeError, _BadInput) as exc:
        msg = " ".join(str(exc).split())
        print(f"heatsim: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
