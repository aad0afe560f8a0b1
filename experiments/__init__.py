"""Experiments: scenes, sweeps, runner, metrics, results store, regression checks and the
`heatsim` command (experiments.cli:main).

    from experiments import load_scene, run_scene, load_sweep, run_sweep
    scene = load_scene("experiments/scenes/validation_superquadric.toml", quick=True)
    result = run_scene(scene)          # RunResult(row, curves, fields)
    runs = run_sweep(load_sweep("experiments/sweeps/fig5.toml"), "results/fig5", workers=2)
"""

from experiments.report import reproduce, write_report
from experiments.run.metrics import (
    curve_l2_error,
    field_errors,
    nonlinearity_index,
    stiffness_ratio,
)
from experiments.run.runner import RunResult, execute_run, run_scene
from experiments.scene.scene import Scene, load_scene
from experiments.scene.schema import SCHEMA, Field
from experiments.studies.golden import check_golden, update_golden
from experiments.sweep.driver import collect_metadata, run_sweep, summary_table
from experiments.sweep.store import ResultStore
from experiments.sweep.sweep import Sweep, load_sweep

__all__ = [
    "Scene",
    "load_scene",
    "SCHEMA",
    "Field",
    "Sweep",
    "load_sweep",
    "RunResult",
    "run_scene",
    "execute_run",
    "run_sweep",
    "summary_table",
    "collect_metadata",
    "ResultStore",
    "field_errors",
    "curve_l2_error",
    "stiffness_ratio",
    "nonlinearity_index",
    "check_golden",
    "update_golden",
    "write_report",
    "reproduce",
]
