"""The large-deformation study as data: its Study (``study.kind = "large_deformation"``).

Runs: experiments.studies.large_deformation.run; finishing step and REPORT.md section:
experiments.studies.large_deformation.tables.
"""

from __future__ import annotations

from experiments.studies.large_deformation.run import preflight, run_large_deformation
from experiments.studies.large_deformation.tables import finish, report_section
from experiments.studies.study import Study

__all__ = ["LARGE_DEFORMATION"]

LARGE_DEFORMATION = Study(
    "large_deformation", run_large_deformation, finish=finish, report=report_section,
    preflight=preflight,
    doc="a model driven through the states of one FEM load path to 30 % compression and "
        "compared at each (experiments.studies.large_deformation)")
