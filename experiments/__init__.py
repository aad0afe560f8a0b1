"""Experiments: scenes, sweeps, runner, metrics, calibration and the `heatsim` command."""
