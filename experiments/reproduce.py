"""``heatsim reproduce``: run every shipped sweep and scene, draw the figures, write REPORT.md.

Every shipped sweep (experiments/sweeps) runs through the sweep driver into ``<out>/<name>/``
and every shipped scene without a sweep of its name (experiments/scenes) into
``<out>/scenes/<name>/`` (experiments.paths: a scene and a sweep never share a folder), the
studies among them included (the speed-against-error study and its calibration). Sweeps whose
runs write calibration records (a study's ``provides``) run first, so that the sweeps naming those
records with ``model.calibration`` find them; everything is validated before anything runs.
All runs share the run context of ``<out>``: calibration records in ``<out>/calibration``,
FEM solves cached in ``<out>/fem_cache``.
"""

from __future__ import annotations

from pathlib import Path

from experiments.catalogue import shipped_scenes, shipped_sweeps
from experiments.paths import results_dir_of
from experiments.report import draw_figures, write_report
from experiments.run.context import RunContext, active
from experiments.scene.scene import load_scene
from experiments.sweep.driver import pending_records, preflight_sweep, run_sweep, summary_table
from experiments.sweep.sweep import Sweep, load_sweep

__all__ = ["shipped_studies", "reproduce"]


def shipped_studies(quick: bool = False) -> list[Sweep]:
    """The shipped sweeps and single scenes in the order reproduce runs them: the sweeps that
    write calibration records first, then the others by name, then the single scenes."""
    sweeps = [load_sweep(p, quick=quick) for p in shipped_sweeps()]
    names = {s.name for s in sweeps}
    singles = [Sweep.from_scene(sc) for sc in (load_scene(p, quick=quick)
                                               for p in shipped_scenes())
               if sc.name not in names]  # a sweep of that name wins
    writes = [bool(pending_records([s])) for s in sweeps]
    return ([s for s, w in zip(sweeps, writes, strict=True) if w]
            + [s for s, w in zip(sweeps, writes, strict=True) if not w] + singles)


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
    for sw in studies:
        runs = run_sweep(sw, results_dir_of(out, sw.name, sw.kind), workers=workers,
                         dask=dask, progress=progress, context=context)
        print(f"== {sw.name}\n{summary_table(runs, sw.axes)}")
    note = draw_figures(out, None if str(out) == "results" else out / "figures")
    report = write_report(out, figures_note=note)
    print(f"report: {report}")
    return 0
