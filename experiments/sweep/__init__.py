"""Sweeps: a base scene and a parameter grid, run through executors into the results store."""
