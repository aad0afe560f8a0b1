"""Haptic interface: probe position in, reaction force out, once per device frame (§8.17).

A haptic loop runs at 1 kHz: each millisecond the device reports the probe (tool tip)
position and needs the force to render. `HapticSession.update` drives the contact node
displacement-controlled to the probe (the model's ``step(probe=...)`` semantics: P_c = probe,
V_c = (probe - P_c)/dt, reaction F_c = m_c a_c + gamma_c V_c + g_c, Eq. 20) and advances the
model by as many sub-steps as the stability bound (§5) and the speed limit
|V| dt <= 0.1 L_min ask for, the probe interpolated linearly across the sub-steps.

The source follows the probe depth: F = K_H (probe - X_c) (the model's displacement-control
convention), so q_c = F S_H / A_c (Eq. 4, §4 A).

Speed: when the model is covered (closures L, A with relaxation / explicit / steady heat) the
sub-steps of one frame are one call of `heatsim.realtime.fused.FusedStepper.drive`, the probe
interpolated across them (one target per sub-step, built here with the operations of the
sub-step loop, so the frame gives the same state as sub-steps one by one); else they go
through ``model.step``. ``threads`` runs the kernel's parallel phases (same results). The time
step is computed once at construction for the deepest expected probe (`max_depth`), so an
update never pays a stiffness-bound solve. Every update's wall and CPU time is recorded
(`update_times`, `cpu_times`).

Sign: the returned vector is the contact force F_c the probe applies to the tissue (the
toolkit's "reaction" of displacement control); a device renders ``-F_c`` to the hand.
"""

from __future__ import annotations

import math
import time

import numpy as np

from heatsim._compiled.guards import inverted_face
from heatsim.errors import ParameterError, StabilityError
from heatsim.realtime.fused import FusedStepper

__all__ = ["HapticSession", "HapticInterface"]


class HapticSession:
    """Displacement-controlled contact for haptic-rate force updates.

    Parameters
    ----------
    model : HeatAnalogyModel (reset to rest by the session)
    max_depth : deepest probe displacement |probe - X_c| (m) the time step must stay stable
        for; None = one minimum edge length (snap-through of closure A starts near 3/4 of an
        edge, docs/MODEL.md §4 A)
    dt : sub-step (s); None = the §5 bound of the model for the force K_H * max_depth
    backend : "numba" | "numpy" for the fused kernel; ``fused=False`` uses ``model.step``
    inversion_every : updates between inverted-face checks (§6; one compiled pass), 0 = never
    threads : threads of the fused kernel (``FusedStepper``; the results do not depend on it)
    """

    def __init__(self, model, max_depth: float | None = None, dt: float | None = None,
                 backend: str = "numba", fused: bool = True, inversion_every: int = 50,
                 threads: int = 1):
        self.model = model
        model.reset()
        c = model.contact
        self.X_c = model.X[c].copy()
        self.max_depth = float(model.L_min if max_depth is None else max_depth)
        if not self.max_depth > 0:
            raise ParameterError(f"max_depth: allowed range (0, inf); got {max_depth!r}")
        if dt is None:
            n_c = model.rest_normals[c]
            dt = model.time_step_bound(model.K_H * self.max_depth, -n_c)[0]
        dt = float(dt)
        if not (dt > 0 and math.isfinite(dt)):
            raise ParameterError(f"dt: allowed range (0, inf); got {dt!r}")
        self.dt = dt
        self.stepper = None
        if fused and not FusedStepper.unsupported(model):
            self.stepper = FusedStepper(model, backend=backend, threads=threads)
        self.inversion_every = int(inversion_every)
        g = model.guard
        self._faces = None if g.faces is None else np.ascontiguousarray(g.faces, np.int64)
        self._n0 = None if g.faces is None else np.ascontiguousarray(g.n0)
        self._backend = backend
        self.probe = self.X_c.copy()
        self._times = []
        self._cpu = []
        self._substeps = []
        self.n_updates = 0

    # ------------------------------------------------------------------------------ update
    def substeps_for(self, probe, dt_frame: float) -> int:
        """Sub-steps for one frame: the §5 step bound and |V_c| dt <= 0.1 L_min for the probe."""
        jump = float(np.linalg.norm(np.asarray(probe, float) - self.probe))
        speed_limit = self.model.options.speed_fraction * self.model.L_min
        return max(1, math.ceil(dt_frame / self.dt - 1e-9), math.ceil(jump / speed_limit - 1e-9))

    def update(self, probe_position, dt_frame: float = 1e-3) -> np.ndarray:
        """Advance by one device frame of dt_frame (s) with the contact at `probe_position`
        (m, (3,)) at its end; returns the contact force F_c (N, (3,)) (render -F_c)."""
        t0 = time.perf_counter()
        c0 = time.thread_time()
        m = self.model
        c = m.contact
        p_new = np.asarray(probe_position, dtype=float).reshape(3)
        if not np.all(np.isfinite(p_new)):
            raise ParameterError(f"probe_position: must be finite; got {p_new.tolist()}")
        if not (dt_frame > 0 and math.isfinite(dt_frame)):
            raise ParameterError(f"dt_frame: allowed range (0, inf); got {dt_frame!r}")
        n_sub = self.substeps_for(p_new, dt_frame)
        h = dt_frame / n_sub
        p_old = self.probe
        if self.stepper is not None:  # the frame's sub-steps in one kernel call
            targets = p_old + (np.arange(1, n_sub + 1) / n_sub)[:, None] * (p_new - p_old)
            prev = np.concatenate([m.state.P[c][None], targets[:-1]])
            self.stepper.drive(h, m.K_H * (targets - self.X_c), targets, (targets - prev) / h)
            reaction = m.state.reaction.copy()
        else:
            reaction = None
            for k in range(n_sub):
                reaction = m.step(probe=p_old + ((k + 1) / n_sub) * (p_new - p_old), dt=h)
        self.probe = p_new
        self.n_updates += 1
        if (self.inversion_every and self._faces is not None
                and self.n_updates % self.inversion_every == 0):
            f = inverted_face(m.state.P, self._faces, self._n0, self._backend)
            if f >= 0:
                raise StabilityError(
                    f"face {f} (nodes {self._faces[f].tolist()}) inverted at update "
                    f"{self.n_updates} (n_t . n_t0 < 0, docs/MODEL.md §6)", step=m.n_steps,
                    node=int(self._faces[f, 0]))
        self._cpu.append(time.thread_time() - c0)
        self._times.append(time.perf_counter() - t0)
        self._substeps.append(n_sub)
        return reaction

    # ------------------------------------------------------------------------------ report
    @property
    def update_times(self) -> np.ndarray:
        """Wall time of every update so far (s)."""
        return np.asarray(self._times)

    @property
    def cpu_times(self) -> np.ndarray:
        """Thread CPU time of every update so far (s): the cost without scheduler waits."""
        return np.asarray(self._cpu)

    @property
    def substeps(self) -> np.ndarray:
        """Sub-steps of every update so far."""
        return np.asarray(self._substeps, dtype=np.int64)

    def summary(self, dt_frame: float = 1e-3, skip: int = 0) -> dict:
        """Timing of the updates after the first `skip`: median, 99th percentile and worst
        update (s), the compute-limited rate 1/mean (Hz) and the frames over the deadline, in
        wall time and (``cpu_*``) in thread CPU time."""
        t = self.update_times[skip:]
        if t.size == 0:
            raise ParameterError("summary: no updates recorded (after skip)")
        cpu = self.cpu_times[skip:]
        return dict(n_updates=int(t.size), median_s=float(np.median(t)),
                    p99_s=float(np.percentile(t, 99)), worst_s=float(t.max()),
                    rate_hz=float(1.0 / t.mean()), deadline_misses=int((t > dt_frame).sum()),
                    cpu_median_s=float(np.median(cpu)), cpu_p99_s=float(np.percentile(cpu, 99)),
                    cpu_worst_s=float(cpu.max()), cpu_rate_hz=float(1.0 / cpu.mean()),
                    cpu_deadline_misses=int((cpu > dt_frame).sum()),
                    substeps_mean=float(self.substeps[skip:].mean()), dt=self.dt)


#: alias (the issue's name for the same thing)
HapticInterface = HapticSession
