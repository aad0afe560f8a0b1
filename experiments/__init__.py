"""Experiments: scenes, sweeps, studies, runner, metrics, results store, regression checks and
the `heatsim` command (experiments.cli:main).

    from experiments import load_scene, run_scene, load_sweep, run_sweep
    scene = load_scene("experiments/scenes/validation_superquadric.toml", quick=True)
    result = run_scene(scene)          # RunResult(row, curves, fields)
    runs = run_sweep(load_sweep("experiments/sweeps/fig5.toml"), "results/fig5", workers=2)

The names are loaded on first use (PEP 562), so importing one module of the package (say
``experiments.errors``) does not load the others, and this file imports none of them.
"""

from __future__ import annotations

import importlib

#: public name -> module that defines it
_EXPORTS = {
    "Scene": "experiments.scene.scene",
    "load_scene": "experiments.scene.scene",
    "SCHEMA": "experiments.scene.schema",
    "Field": "experiments.scene.schema",
    "Sweep": "experiments.sweep.sweep",
    "load_sweep": "experiments.sweep.sweep",
    "RunResult": "experiments.run.result",
    "RunContext": "experiments.run.context",
    "run_scene": "experiments.run.runner",
    "execute_run": "experiments.run.runner",
    "run_sweep": "experiments.sweep.driver",
    "summary_table": "experiments.sweep.driver",
    "collect_metadata": "experiments.provenance",
    "ResultStore": "experiments.sweep.store",
    "field_errors": "experiments.run.metrics",
    "curve_l2_error": "experiments.run.metrics",
    "stiffness_ratio": "experiments.run.metrics",
    "nonlinearity_index": "experiments.run.metrics",
    "check_golden": "experiments.studies.golden",
    "update_golden": "experiments.studies.golden",
    "write_report": "experiments.report",
    "reproduce": "experiments.reproduce",
}

__all__ = list(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'experiments' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))
