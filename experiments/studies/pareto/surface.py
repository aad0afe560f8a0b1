"""A surface model (heat analogy or mass-spring) measured in the speed-against-error study.

The model of the run's scene (calibrated by ``model.calibration`` when set) is run

- through the quasi-static staircase of the reference's load levels (each level held until
  the docs/MODEL.md §4 equilibrium, continuing from the previous level): forces under force
  control (experiments.calibration.staircase), contact displacements under displacement
  control (:class:`DisplacementStaircase`, the contact node prescribed, ramped so that it
  moves at most half the shortest edge per step);
- ``study.repeats`` times from rest to the equilibrium at the final load: the timed
  *update*.

Cost columns: ``time_precompute`` is the median wall time of building the model (its heat
operators, factorisations and closure; the mesh is built once and not counted),
``memory_bytes`` the bytes numpy allocates while building it (tracemalloc; a sparse factor of
the heat solve is allocated by SuperLU, not traced: a few hundred kB at 402 nodes).
"""

from __future__ import annotations

import math
import time
import tracemalloc
import warnings
from dataclasses import dataclass

import numpy as np

from experiments.calibration.case_model import CaseModel
from experiments.calibration.staircase import Staircase, kinematic_ramp, quasi_static_response

__all__ = ["DisplacementStaircase", "displacement_ramp", "surface_run"]


@dataclass(frozen=True)
class DisplacementStaircase(Staircase):
    """:class:`Staircase` of contact displacements (m): each level ramped into over ``ramp``
    s and held until the §4 equilibrium (or ``hold`` s); the model reports the reaction."""

    kind = "displacement"


def displacement_ramp(model, levels, fraction: float = 0.5) -> float:
    """Ramp time (s) into each displacement level (m) so that the contact moves at most
    ``fraction`` of the shortest edge per step of the §5 step for the peak load K_H d."""
    lv = np.abs(np.asarray(levels, float))
    jump = float(np.max(np.diff(np.r_[0.0, lv])))
    dt = model.time_step_bound(float(model.K_H * lv.max()))[0]
    if model.options.dt is not None:
        dt = model.options.dt
    return max(1, math.ceil(jump / (fraction * model.L_min))) * dt


def _protocol(model, levels, direction, hold, control):
    if control == "displacement":
        return DisplacementStaircase(tuple(levels), hold, direction,
                                     displacement_ramp(model, levels))
    return Staircase(tuple(levels), hold, direction, kinematic_ramp(model, levels))


def _staircase(model, levels, direction, hold, control):
    """(response at each level (k,), final field (n, 3), trajectory): the contact
    displacement (force control) or the contact force (displacement control)."""
    if control == "force":
        return quasi_static_response(model, levels, direction, hold)
    prot = _protocol(model, levels, direction, hold, control)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = model.simulate(prot, record_every=1, on_instability="return")
    t_ends = np.cumsum([s.duration for s in prot.segments])[1::2]
    times = np.asarray(traj.times)
    last = np.searchsorted(times, t_ends * (1 + 1e-12), side="right") - 1  # end of each hold
    f = np.asarray(traj.force)[last]
    return f, np.asarray(traj.final_positions) - model.X, traj


def _build(cm, repeats):
    """(models, build times): ``repeats`` fresh models, each construction timed."""
    models, walls = [], []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(repeats):
            t0 = time.perf_counter()
            models.append(cm.model())
            walls.append(time.perf_counter() - t0)
    return models, walls


def _memory(cm) -> int:
    """Bytes numpy allocates while building one model (tracemalloc, net of frees)."""
    tracemalloc.start()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a0 = tracemalloc.get_traced_memory()[0]
            m = cm.model()
            a1 = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    del m
    return int(a1 - a0)


def surface_run(scene, levels, direction, control: str, at_eval) -> dict:
    """Measure the surface model of ``scene`` at the reference's ``levels`` (N or m, along the
    unit ``direction``): the staircase, ``study.repeats`` timed updates, the build cost.

    ``at_eval(mesh, U)`` reads a field on the model's nodes at the evaluation points. Returns
    the response at the levels ``response`` (m or N), the final field ``U``, the status, the
    steps and the times (s) and memory (bytes).
    """
    hold, repeats = scene["study.hold"], scene["study.repeats"]
    cm = CaseModel(scene)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = cm.model()
    t0 = time.perf_counter()
    resp, _, traj_c = _staircase(model, levels, direction, hold, control)
    t_curve = time.perf_counter() - t0
    models, t_build = _build(cm, repeats)
    walls, steps, traj = [], [], None
    peak = float(levels[-1])
    for m in models:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prot = _protocol(m, (peak,), direction, hold, control)
            t0 = time.perf_counter()
            traj = m.simulate(prot, record_every=10 ** 9, on_instability="return")
            walls.append(time.perf_counter() - t0)
        steps.append(traj.wall_time_per_step)
        model = m
    U = at_eval(cm.mesh, np.asarray(traj.final_positions) - model.X)
    ok = traj.status == "ok" and traj_c.status == "ok" and np.all(np.isfinite(U))
    status = "ok" if ok else (traj.status if traj.status != "ok" else traj_c.status)
    if ok and not (traj.equilibrium and traj_c.equilibrium):
        status = "no_equilibrium"
    c = model.contact
    if control == "force":
        final = float((traj.final_positions[c] - model.X[c]) @ direction)
    else:
        final = float(traj.force[-1])
    return {"status": status, "message": traj.message[:200],
            "equilibrium": bool(traj.equilibrium), "n_steps": int(traj.n_steps),
            "dt": float(traj.dt), "n_nodes": int(cm.mesh.n_nodes),
            "response": np.r_[np.asarray(resp)[:-1], final], "U": U,
            "time_update": float(np.median(walls)), "time_step": float(np.median(steps)),
            "time_curve": t_curve, "time_precompute": float(np.median(t_build)),
            "memory_bytes": _memory(cm)}
