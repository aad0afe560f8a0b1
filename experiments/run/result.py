"""What a run function returns (:class:`RunResult`) and the curve table's columns and models."""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

__all__ = ["RunResult", "CURVE_COLUMNS", "CURVE_MODELS", "empty_curves"]

#: columns of curves.csv (a run's curves without the run_id)
CURVE_COLUMNS = ["run_id", "model", "time", "force", "displacement"]
#: allowed values of curves.csv's model column
CURVE_MODELS = ("hca", "mass_spring", "fem_linear", "fem_svk", "fem_neo_hookean",
                "condensed_linear", "fem_corotational")


@dataclass(frozen=True)
class RunResult:
    """What a run function returns.

    row : dict
        ``status`` (ok | failed | unstable; a study may add its own, docs/CONTRACT.md),
        ``message``, ``metric.*`` (deterministic numbers) and ``time.*`` (wall-clock seconds,
        excluded from comparisons).
    curves : DataFrame
        Columns model, time, force, displacement (SI, contact, along the load direction).
    fields : dict
        Arrays of ``fields/<run_id>.npz`` (docs/CONTRACT.md), may be empty.
    """

    row: dict
    curves: pd.DataFrame
    fields: dict = field(default_factory=dict)


def empty_curves() -> pd.DataFrame:
    """A curve table without rows (model, time, force, displacement)."""
    return pd.DataFrame(columns=CURVE_COLUMNS[1:])
