"""The quasi-static staircases: load curves of a surface model at equilibrium.

:class:`Staircase` holds each force level until the docs/MODEL.md §4 equilibrium (or ``hold``
seconds), continuing from the previous level; :func:`quasi_static_response` runs it and reads
the contact displacement at each level and the final surface field. Calibration fits these
curves to FEM and the speed-against-error study measures them.
:class:`DisplacementStaircase` does the same with the contact displacement prescribed
(ramped into each level, docs/MODEL.md §8.17), and :func:`level_states` runs either kind and
reads every level: contact displacement, contact force (applied, or the reaction) and the
surface field, NaN from the first level not reached (a run that went unstable). The
large-deformation study drives every model through the states of the FEM path with them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from heatsim.errors import ParameterError
from heatsim.model.protocols import Protocol, Segment

__all__ = ["Staircase", "DisplacementStaircase", "kinematic_ramp", "displacement_ramp",
           "quasi_static_response", "level_states", "LevelStates", "unit_direction"]


def unit_direction(direction) -> np.ndarray:
    """``direction`` as a unit 3-vector; ParameterError for anything else."""
    d = np.asarray(direction, dtype=float).reshape(-1)
    n = float(np.linalg.norm(d)) if d.shape == (3,) else 0.0
    if d.shape != (3,) or not math.isfinite(n) or n == 0:
        raise ParameterError(f"direction: must be a non-zero 3-vector; got {direction!r}")
    return d / n


def level_segments(levels, ramp: float, hold: float) -> tuple:
    """Segments of a staircase: a ramp of ``ramp`` s into each level (none when 0), then a hold
    of ``hold`` s at it (levels in the protocol's unit: N or m)."""
    segs, prev = [], 0.0
    for x in levels:
        if ramp > 0:
            segs.append(Segment("ramp", float(ramp), prev, x))
        segs.append(Segment("hold", float(hold), x, x))
        prev = x
    return tuple(segs)


def level_end_times(n_levels: int, ramp: float, hold: float) -> np.ndarray:
    """End time of each of ``n_levels`` levels (s)."""
    return (hold + ramp) * np.arange(1, n_levels + 1)


@dataclass(frozen=True)
class Staircase(Protocol):
    """Force levels ``forces`` (N, increasing magnitudes), each applied and held for ``hold`` s;
    a hold ends early at the §4 equilibrium, so the curve is quasi-static. ``ramp`` (s) ramps
    into each level (kinematic contacts, :func:`kinematic_ramp`)."""

    forces: tuple
    hold: float
    direction: np.ndarray = field(default=(0.0, 0.0, -1.0))
    ramp: float = 0.0
    kind = "force"

    def __post_init__(self):
        f = tuple(float(x) for x in self.forces)
        if not f or any(not (math.isfinite(x) and x > 0) for x in f):
            raise ParameterError(f"forces: expected positive finite levels; got {self.forces!r}")
        if not (math.isfinite(self.hold) and self.hold > 0):
            raise ParameterError(f"hold: allowed range (0, inf); got {self.hold!r}")
        object.__setattr__(self, "forces", f)
        object.__setattr__(self, "direction", unit_direction(self.direction))
        if not (math.isfinite(self.ramp) and self.ramp >= 0):
            raise ParameterError(f"ramp: allowed range [0, inf); got {self.ramp!r}")
        object.__setattr__(self, "segments", level_segments(f, self.ramp, self.hold))

    @property
    def level_ends(self) -> np.ndarray:
        """End time of each level (s)."""
        return level_end_times(len(self.forces), self.ramp, self.hold)


def kinematic_ramp(model, forces, fraction: float = 0.5) -> float:
    """Ramp time (s) into each level for a kinematic contact (closure T), so that the contact
    moves at most ``fraction`` of the shortest edge per step (the §5 motion guard rejects a
    jump of more than one edge length); 0 for force-driven contacts."""
    if not model.closure.kinematic_contact:
        return 0.0
    f = np.abs(np.diff(np.r_[0.0, np.asarray(forces, float)]))
    jump = float(f.max()) / model.K_H
    dt = model.time_step_bound(float(np.max(np.abs(forces))))[0]
    if model.options.dt is not None:
        dt = model.options.dt
    n = math.ceil(jump / (fraction * model.L_min))
    return 0.0 if n <= 1 else n * dt


def quasi_static_response(model, forces, direction, hold: float = 5.0):
    """Run a :class:`Staircase` through ``model``: (contact displacement (k,), final surface
    displacement (n, 3), trajectory). Levels that did not reach equilibrium are flagged in
    ``trajectory.equilibrium`` (last level) and ``status``."""
    prot = Staircase(tuple(forces), hold, direction, kinematic_ramp(model, forces))
    ends = prot.level_ends
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = model.simulate(prot, output_times=list(ends), record_every=10 ** 9,
                              on_instability="return")
    keys = np.asarray(sorted(traj.positions))
    c = model.contact
    d_hat = prot.direction
    d = np.empty(len(ends))
    for k, t in enumerate(ends):
        key = float(keys[np.argmin(np.abs(keys - t))])
        d[k] = float((traj.positions[key][c] - model.X[c]) @ d_hat)
    U = np.asarray(traj.final_positions) - model.X
    return d, U, traj


@dataclass(frozen=True)
class DisplacementStaircase(Protocol):
    """Contact displacement levels ``displacements`` (m, increasing magnitudes along
    ``direction``), each reached by a ramp of ``ramp`` s (> 0: the contact is kinematic, a
    jump would trip the §5 motion guard) and held for ``hold`` s; a hold ends early at the §4
    equilibrium. The model reports the reaction F_c = m a + gamma V + g_c."""

    displacements: tuple
    hold: float
    direction: np.ndarray = field(default=(0.0, 0.0, -1.0))
    ramp: float = 1e-3
    kind = "displacement"

    def __post_init__(self):
        u = tuple(float(x) for x in self.displacements)
        if not u or any(not (math.isfinite(x) and x > 0) for x in u) or any(
                b <= a for a, b in zip(u, u[1:], strict=False)):
            raise ParameterError(f"displacements: expected increasing positive finite levels; "
                                 f"got {self.displacements!r}")
        if not (math.isfinite(self.hold) and self.hold > 0):
            raise ParameterError(f"hold: allowed range (0, inf); got {self.hold!r}")
        if not (math.isfinite(self.ramp) and self.ramp > 0):
            raise ParameterError(f"ramp: allowed range (0, inf); got {self.ramp!r}")
        object.__setattr__(self, "displacements", u)
        object.__setattr__(self, "direction", unit_direction(self.direction))
        object.__setattr__(self, "segments", level_segments(u, self.ramp, self.hold))

    @property
    def level_ends(self) -> np.ndarray:
        """End time of each level (s)."""
        return level_end_times(len(self.displacements), self.ramp, self.hold)


def displacement_ramp(model, displacements, fraction: float = 0.5) -> float:
    """Ramp time (s) into each displacement level, so that the contact moves at most
    ``fraction`` of the shortest edge per (automatic) time step."""
    u = np.asarray(displacements, float)
    jump = float(np.max(np.abs(np.diff(np.r_[0.0, u]))))
    dt = model.time_step_bound(float(model.K_H * np.max(np.abs(u))))[0]
    if model.options.dt is not None:
        dt = model.options.dt
    return max(math.ceil(jump / (fraction * model.L_min)), 1) * dt


@dataclass(frozen=True)
class LevelStates:
    """The states of a staircase at the end of each level (NaN from the first level not
    reached): displacement (k,) and force (k,) of the contact along the load direction
    (m, N; force control: the applied force, displacement control: the reaction), field
    (k, n, 3) surface displacement (m); reached (k,) bool; trajectory: the run."""

    displacement: np.ndarray
    force: np.ndarray
    field: np.ndarray
    reached: np.ndarray
    trajectory: object


def level_states(model, levels, control: str, direction, hold: float = 5.0) -> LevelStates:
    """Drive ``model`` through ``levels`` (forces in N, or contact displacements in m, by
    ``control`` = "force" | "displacement") quasi-statically and read every level
    (:class:`LevelStates`). Force levels are ramped into for kinematic contacts
    (:func:`kinematic_ramp`), displacement levels always (:func:`displacement_ramp`)."""
    levels = tuple(float(x) for x in levels)
    if control == "force":
        prot = Staircase(levels, hold, direction, kinematic_ramp(model, levels))
    elif control == "displacement":
        prot = DisplacementStaircase(levels, hold, direction, displacement_ramp(model, levels))
    else:
        raise ParameterError(f"control: allowed values ['force', 'displacement']; got "
                             f"{control!r}")
    ends = prot.level_ends
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = model.simulate(prot, output_times=list(ends), record_every=1,
                              on_instability="return")
    c, d_hat = model.contact, prot.direction
    n = len(ends)
    d = np.full(n, np.nan)
    f = np.full(n, np.nan)
    U = np.full((n, model.X.shape[0], 3), np.nan)
    reached = np.zeros(n, dtype=bool)
    times, force = np.asarray(traj.times), np.asarray(traj.force)
    for k, t in enumerate(ends):
        P = traj.positions.get(float(t))  # stored only when the run got there
        if P is None or not np.all(np.isfinite(P)):
            break
        reached[k] = True
        U[k] = np.asarray(P) - model.X
        d[k] = float(U[k][c] @ d_hat)
        if control == "force":
            f[k] = levels[k]
        else:  # the reaction at the last sample of the level (its equilibrium)
            j = int(np.searchsorted(times, t * (1.0 + 1e-12), side="right")) - 1
            f[k] = float(force[j])
    return LevelStates(d, f, U, reached, traj)
