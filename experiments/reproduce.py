"""``heatsim reproduce``: run every shipped sweep and scene, draw the figures, write REPORT.md.

Every shipped sweep (experiments/sweeps) runs through the sweep driver into ``<out>/<name>/``
and every shipped scene without a sweep of its name (experiments/scenes) into
``<out>/scenes/<name>/`` (experiments.paths: a scene and a sweep never share a folder), the
studies among them included (the speed-against-error study and its calibration). Everything
is validated before anything runs. All runs share the run context of ``<out>``: calibration
records in ``<out>/calibration``, FEM solves cached in ``<out>/fem_cache`` (one solve per
problem, also when two workers pose it at once: experiments.run.fem_cache).

Order (experiments.sweep.plan): a sweep whose scenes name calibration records with
``model.calibration`` starts only after the sweeps that write them (a study's ``provides``)
have finished, their finishing step (which writes the records) included. The sweeps of such a
chain are submitted first, and within each group the longest critical path first (the sweeps'
``cost`` estimates). With ``workers`` > 1 (or Dask) all sweeps and scenes run at once on ONE
shared pool of ``workers`` processes (experiments.sweep.many, experiments.sweep.shared), made
once and closed once: a run waits for a free worker behind the runs of higher priority, so no
core idles while a sweep's last run ends and the workers start once. With ``workers = 1`` they
run one after the other in that order. The results do not depend on the order.
"""

from __future__ import annotations

from pathlib import Path

from experiments.catalogue import shipped_scenes, shipped_sweeps
from experiments.report import draw_figures, write_report
from experiments.run.context import RunContext, active
from experiments.scene.scene import load_scene
from experiments.sweep.driver import pending_records, preflight_sweep
from experiments.sweep.many import run_sweeps
from experiments.sweep.plan import plan_sweeps
from experiments.sweep.sweep import Sweep, load_sweep

__all__ = ["shipped_studies", "reproduce"]


def shipped_studies(quick: bool = False) -> list[Sweep]:
    """The shipped sweeps and single scenes in the order reproduce submits them
    (experiments.sweep.plan: the calibration chains first, then by critical path; a single
    scene has no cost estimate, so the single scenes come last)."""
    sweeps = [load_sweep(p, quick=quick) for p in shipped_sweeps()]
    names = {s.name for s in sweeps}
    singles = [Sweep.from_scene(sc) for sc in (load_scene(p, quick=quick)
                                               for p in shipped_scenes())
               if sc.name not in names]  # a sweep of that name wins
    return list(plan_sweeps(sweeps + singles).sweeps)


def reproduce(quick: bool = False, workers: int = 1, dask=None, out="results",
              progress: bool = True) -> int:
    """Run every shipped sweep and scene (:func:`shipped_studies`), draw, report; 0."""
    out = Path(out)
    context = RunContext.for_results(out)
    studies = shipped_studies(quick)
    pending = pending_records(studies)
    with active(context):  # validate everything before running anything
        for sw in studies:
            preflight_sweep(sw, pending)
    run_sweeps(plan_sweeps(studies), out, workers=workers, dask=dask, progress=progress,
               context=context)
    note = draw_figures(out, None if str(out) == "results" else out / "figures")
    report = write_report(out, figures_note=note)
    print(f"report: {report}")
    return 0
