"""The simulate loop: a load protocol from rest to a Trajectory (docs/MODEL.md §4, §5, §9).

Per step: the protocol's force (or contact displacement, with the reaction recorded), one step
through the model's stepper (``HeatAnalogyModel.advance``), the runtime guards (§5, §6), the
curve samples, the output snapshots and, every ``recheck_every`` steps of an automatic run,
the time step re-evaluated on the current state. Hold phases end early at equilibrium (§4
tolerances); closure drift over hold phases is detected (§3 F3, §4 L) and reported as
``drifting`` with a DriftWarning.

Batched path. When the model's stepper is the fused kernel (``FusedStepper.drive``), the loop
runs the kernel for a batch of steps between the points where it must look: a time-step
recheck (every ``recheck_every`` steps), an output time, the end of a segment (its last,
shorter step is a batch of its own) and ``max_steps``. Inside a batch the kernel takes each
step's force (or contact target) from arrays built here with the operations of the
step-by-step loop, runs the speed guard, the state guards (every ``guard_every`` steps; on a
failed check it stops and ``StabilityGuard.check_state`` decides) and the equilibrium test
(every ``equilibrium_every`` steps of a hold) itself, and logs per step the contact force, the
contact position and the sum of the speeds, from which the curve samples and the drift
samples are taken afterwards. The trajectory is the one of the step-by-step loop: same
states, curves and stopping step (tests/heatsim/model/test_simulate_batched.py).
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from heatsim.dynamics.guards import DriftDetector
from heatsim.dynamics.integrate import check_time_step, equilibrium_reached, stable_time_step
from heatsim.errors import DriftWarning, ParameterError, StabilityError
from heatsim.model.protocols import Segment
from heatsim.model.trajectory import Trajectory

__all__ = ["simulate", "MAX_BATCH"]

#: most steps of one kernel batch (the size of its per-step log)
MAX_BATCH = 4096


class _MaxSteps(Exception):
    pass


def _initial_time_step(model, F_peak, d_hat):
    """(dt0, auto): the §5 step for the peak load (or the requested dt, checked)."""
    o = model.options
    K_peak = model.stiffness_bound(F_peak, d_hat)
    model.closure.check_load(F_peak, d_hat, stacklevel=5)
    dt0, node0, _ = stable_time_step(model.masses, model.damping, K_peak, model.mech_free,
                                     o.integrator, o.safety)
    gamma_c = model.damping[model.contact]
    if F_peak > 0 and gamma_c > 0:
        # |V| dt <= 0.1 L_min with the terminal speed |F|/gamma_c (§5); without damping
        # there is no terminal speed and the in-loop speed recheck applies
        dt0 = min(dt0, o.speed_fraction * model.L_min * gamma_c / F_peak)
    if o.dt is not None:
        if o.enforce_dt:
            check_time_step(o.dt, model.masses, model.damping, K_peak, model.mech_free,
                            o.integrator, o.safety)
        dt0 = o.dt
    if not dt0 > 0:
        raise ParameterError(f"dt: the automatic step is {dt0!r} (node {node0}); allowed "
                             f"range (0, inf) (docs/MODEL.md §5)")
    return dt0, o.dt is None


def _values(seg, taus: np.ndarray) -> np.ndarray:
    """``seg.value(tau)`` for every tau (the same operations as `Segment.value`)."""
    if type(seg).value is not Segment.value:
        return np.array([seg.value(float(x)) for x in taus])
    if seg.duration == 0:
        return np.full(taus.shape, float(seg.end))
    s = np.minimum(np.maximum(taus / seg.duration, 0.0), 1.0)
    return seg.start + s * (seg.end - seg.start)


def simulate(model, protocol, output_times=None, record_every: int = 1,
             on_instability: str = "raise", batched: bool = True) -> Trajectory:
    """Run `protocol` on `model` from rest and return its Trajectory (see
    ``HeatAnalogyModel.simulate`` for the arguments). batched: run the fused kernel in batches
    when the model's stepper offers it (False: the step-by-step loop, the reference of the
    batched path; the trajectories are the same)."""
    if on_instability not in ("raise", "return"):
        raise ParameterError(f"on_instability: allowed values ['raise', 'return']; "
                             f"got {on_instability!r}")
    if not (isinstance(record_every, (int, np.integer)) and record_every >= 1):
        raise ParameterError(f"record_every: allowed range integer >= 1; got {record_every!r}")
    return _Run(model, protocol, output_times, int(record_every), batched).run(on_instability)


class _Run:
    """One simulate call: the loop state (time, samples, drift, snapshots)."""

    def __init__(self, model, protocol, output_times, record_every, batched):
        o = model.options
        model.reset()
        self.model, self.protocol, self.record_every = model, protocol, record_every
        self.o = o
        self.st = model.state
        self.disp = protocol.kind == "displacement"
        self.d_hat = np.asarray(protocol.direction, float)
        peak = protocol.max_magnitude
        self.F_peak = model.K_H * peak if self.disp else peak
        self.dt0, self.auto = _initial_time_step(model, self.F_peak, self.d_hat)
        self.dt = self.dt0
        self.outs = np.sort(np.asarray([] if output_times is None else output_times, float))
        self.k_out = 0
        self.positions, self.temps = {}, {}
        self.c = model.contact
        self.Xc = model.X[self.c]
        self.Xc_d = float(self.Xc @ self.d_hat)
        self.times, self.force, self.displ = [0.0], [0.0], [0.0]
        self.drift = DriftDetector(o.drift_windows, o.drift_ratio, 0.0)
        self.n_free = int(model.free.sum())
        self.mf = model.mech_free
        self.F_buf = np.zeros(3)
        self.sp_buf = np.zeros(model.n)
        self.t = 0.0
        # the fused stepper runs batches of steps; any other stepper one step at a time
        self.drive = getattr(model.stepper, "drive", None) if batched else None

    # ------------------------------------------------------------------------ bookkeeping
    def snapshots(self, slack: float = 0.0):
        """Store the output times reached by t (within `slack` s: at the end of a hold, whose
        state is its equilibrium or its last step, an output time up to half a step later is
        this state; t is a sum of up to millions of steps, which can fall short of a level end
        time computed from the protocol by more than 1e-12 relative, and the next step may
        be a fast ramp to the next level)."""
        outs, st, t = self.outs, self.st, self.t + slack
        while self.k_out < len(outs) and t >= outs[self.k_out] - 1e-12 * max(t, 1.0):
            self.positions[float(outs[self.k_out])] = st.P.copy()
            self.temps[float(outs[self.k_out])] = st.T.copy()
            self.k_out += 1

    def recheck(self):
        """The §5 step on the current state (every recheck_every steps of an automatic run)."""
        m, st, o = self.model, self.st, self.o
        K = m.closure.stiffness(st.P, st.T)
        dt_now, _, _ = stable_time_step(m.masses, m.damping, K, self.mf, o.integrator, o.safety,
                                        V=st.V, L_min=m.L_min, speed_fraction=o.speed_fraction)
        self.dt = min(self.dt0, dt_now)

    # ------------------------------------------------------------------------ stepping
    def step_once(self, seg, tau, hold) -> tuple[float, bool]:
        """One step through ``model.advance``; returns (tau, equilibrium reached)."""
        m, st, o = self.model, self.st, self.o
        h = min(self.dt, seg.duration - tau)
        val = seg.value(tau)
        d_hat = self.d_hat
        if self.disp:
            u_next = seg.value(tau + h)
            m.advance(m.K_H * val * d_hat, h, target=self.Xc + u_next * d_hat,
                      target_velocity=seg.rate * d_hat)
        else:
            np.multiply(d_hat, val, out=self.F_buf)
            m.advance(self.F_buf, h, F_mag=abs(val))
        tau += h
        self.t += h
        step = st.n_steps
        v2 = m.guard.check_motion(step, st.V, h, st.v2, st.imax)
        if step % o.guard_every == 0:
            m.guard.check_state(step, st.P, v2, h)
        if hold:
            sp_buf = self.sp_buf
            np.sqrt(v2, out=sp_buf)  # pinned nodes have v2 = 0
            sp_sum = float(sp_buf.sum())
            if not self.mf[self.c]:
                sp_sum -= float(sp_buf[self.c])
            self.drift.add(sp_sum / max(self.n_free, 1))
        if step % self.record_every == 0:
            self.times.append(self.t)
            self.force.append(float(st.reaction @ d_hat) if self.disp else val)
            self.displ.append(float(st.P[self.c] @ d_hat) - self.Xc_d)
        if self.k_out < len(self.outs):
            self.snapshots()
        if self.auto and step % o.recheck_every == 0:
            self.recheck()
        if hold and step % o.equilibrium_every == 0:
            F_mag = abs(val) * (m.K_H if self.disp else 1.0)
            if equilibrium_reached(st.R, st.V, h, self.mf, F_mag, m.L_bar,
                                   o.equilibrium_force_tol, o.equilibrium_motion_tol):
                return tau, True
        return tau, False

    def _plan(self, seg, tau) -> tuple[float, np.ndarray, np.ndarray]:
        """(h, tau_s, t_s): the steps of the next batch, tau_s and t_s (k + 1,) the segment and
        run times before each step and after the last (sums in step order, as the loop's)."""
        o, n, dt = self.o, self.st.n_steps, self.dt
        if not dt <= seg.duration - tau:  # the segment's last, shorter step
            h = seg.duration - tau
            return h, np.array([tau, tau + h]), np.array([self.t, self.t + h])
        k_max = min(MAX_BATCH, o.max_steps - n)
        if self.auto:
            k_max = min(k_max, o.recheck_every - n % o.recheck_every)
        steps = np.full(k_max + 1, dt)
        steps[0] = tau
        taus = np.cumsum(steps)
        eps = 1e-12 * max(seg.duration, 1e-300)
        ok = (taus[:-1] < seg.duration - eps) & (dt <= seg.duration - taus[:-1])
        k = int(np.argmin(ok)) if not ok.all() else k_max
        steps[0] = self.t
        ts = np.cumsum(steps[:k + 1])
        if self.k_out < len(self.outs):  # stop at the step that reaches the next output time
            out = self.outs[self.k_out]
            hit = ts[1:] >= out - 1e-12 * np.maximum(ts[1:], 1.0)
            if hit.any():
                k = int(np.argmax(hit)) + 1
        return dt, taus[:k + 1], ts[:k + 1]

    def batch(self, seg, tau, hold) -> tuple[float, bool]:
        """A batch of steps through the fused kernel; returns (tau, equilibrium reached)."""
        m, st, o = self.model, self.st, self.o
        h, taus, ts = self._plan(seg, tau)
        k = len(taus) - 1
        vals = _values(seg, taus[:k])
        d_hat = self.d_hat
        eq = None
        if self.disp:
            forces = (m.K_H * vals)[:, None] * d_hat
            targets = self.Xc + _values(seg, taus[1:])[:, None] * d_hat
            vel = np.broadcast_to(seg.rate * d_hat, (k, 3))
        else:
            forces = vals[:, None] * d_hat
            targets = vel = None
        if hold and k > 1 and not np.all(vals == vals[0]):  # a hold with a varying load
            return self.step_once(seg, tau, hold)
        if hold:
            F_mag = abs(float(vals[0])) * (m.K_H if self.disp else 1.0)
            eq = (o.equilibrium_every, o.equilibrium_force_tol * F_mag,
                  o.equilibrium_motion_tol * m.L_bar)
        n0 = st.n_steps
        try:
            done = self.drive(h, forces, targets, vel, speed=hold, equilibrium=eq,
                              guard_every=o.guard_every)
        except StabilityError:  # the steps before the trip count, as in the step-by-step loop
            before = st.n_steps - n0 - 1
            self._samples(n0, before, vals, ts, hold)
            self.t = float(ts[before])
            raise
        fs = m.stepper
        self._samples(n0, done - 1, vals, ts, hold)
        # the batch's last step in the order of the step-by-step loop
        self.t = float(ts[done])
        step = st.n_steps
        if fs.guard_failed:  # the kernel's state check failed: the guard decides (raises)
            m.guard.check_state(step, st.P, st.v2, h)
        if hold:
            self.drift.add(float(fs.log_speed[done - 1]) / max(self.n_free, 1))
        if step % self.record_every == 0:
            self._record(self.t, float(vals[done - 1]), fs.log_force[done - 1],
                         fs.log_contact[done - 1])
        if self.k_out < len(self.outs):
            self.snapshots()
        if self.auto and step % o.recheck_every == 0:
            self.recheck()
        return float(taus[done]), bool(fs.reached)

    def _record(self, t, val, reaction, contact):
        self.times.append(t)
        self.force.append(float(reaction @ self.d_hat) if self.disp else val)
        self.displ.append(float(contact @ self.d_hat) - self.Xc_d)

    def _samples(self, n0, rows, vals, ts, hold):
        """Curve and drift samples of the first `rows` steps of a batch from the kernel's log."""
        if rows <= 0:
            return
        fs = self.model.stepper
        if hold:
            for x in (fs.log_speed[:rows] / max(self.n_free, 1)).tolist():
                self.drift.add(x)
        r = np.flatnonzero((n0 + 1 + np.arange(rows)) % self.record_every == 0)
        if r.size:
            self.times.extend(ts[r + 1].tolist())
            if self.disp:
                self.force.extend(np.vecdot(fs.log_force[r], self.d_hat).tolist())
            else:
                self.force.extend(vals[r].tolist())
            self.displ.extend((np.vecdot(fs.log_contact[r], self.d_hat) - self.Xc_d).tolist())

    # ------------------------------------------------------------------------ the run
    def run(self, on_instability) -> Trajectory:
        m, st, o = self.model, self.st, self.o
        protocol = self.protocol
        drifting = equilibrium = False
        status, message = "ok", ""
        t_wall = time.perf_counter()
        try:
            for seg in protocol.segments:
                hold = seg.kind == "hold"
                equilibrium = False
                if hold:
                    self.drift.reset()
                tau = 0.0
                eps = 1e-12 * max(seg.duration, 1e-300)
                while tau < seg.duration - eps:
                    if st.n_steps >= o.max_steps:
                        raise _MaxSteps()
                    if self.drive is not None:
                        tau, equilibrium = self.batch(seg, tau, hold)
                    else:
                        tau, equilibrium = self.step_once(seg, tau, hold)
                    if equilibrium:
                        self.t += seg.duration - tau  # the rest of the hold is skipped
                        break
                if hold:
                    drifting = _hold_drifts(m, self.drift, seg, self.dt, self.F_peak,
                                            equilibrium)
                    self.snapshots(slack=0.5 * self.dt)
            if self.times[-1] != self.t:
                self.times.append(self.t)
                self.force.append(float(st.reaction @ self.d_hat))
                self.displ.append(float((st.P[self.c] - self.Xc) @ self.d_hat))
        except StabilityError as err:
            if on_instability == "raise":
                raise
            status, message = "unstable", str(err)
        except _MaxSteps:
            status = "truncated"
            message = (f"stopped at max_steps={o.max_steps} at t={self.t:.6g} s of "
                       f"{protocol.duration:.6g} s")
        wall = time.perf_counter() - t_wall
        if drifting:
            message = (message + "; " if message else "") + (
                f"closure {o.closure} drifting: mean speed does not decay over the hold "
                f"(docs/MODEL.md §3 F3, §4 L)")
            warnings.warn(message, DriftWarning, stacklevel=4)
        t = float(self.t)
        self.positions[t] = st.P.copy()
        self.temps[t] = st.T.copy()
        return Trajectory(
            times=np.asarray(self.times), force=np.asarray(self.force),
            displacement=np.asarray(self.displ), positions=self.positions,
            temperature=st.T.copy(), n_steps=st.n_steps, dt=float(self.dt0),
            wall_time_per_step=wall / max(st.n_steps, 1), equilibrium=bool(equilibrium),
            drifting=bool(drifting), status=status, message=message,
            rest_points=m.X.copy(), faces=m.faces, temperatures=self.temps,
            contact=self.c, supports=m.supports.copy(), bookkeeping=m.bookkeeping(),
            heat_stats=dict(getattr(m.heat, "stats", {}) or {}),
        )


def _hold_drifts(model, drift, seg, dt, F_peak, equilibrium) -> bool:
    """Drift over the hold `seg` (§3 F3, §4 L): the mean speed does not decay while above the
    rest speed (the equilibrium motion tolerance or 1e-8 of the terminal speed |F|/gamma, the
    round-off floor); a restoring closure is judged only over holds long against its slowest
    relaxation time gamma_i / K_i (else it is a transient, not drift)."""
    o = model.options
    g_min = float(model.damping.min())
    drift.rest_speed = max(o.equilibrium_motion_tol * model.L_bar / dt,
                           1e-8 * F_peak / g_min if g_min > 0 else 0.0)
    drifting = (not equilibrium) and drift.drifting
    if drifting and model.closure.restoring:
        mf = model.mech_free
        K = model.closure.stiffness(model.state.P, model.state.T)[mf]
        tau = float(np.max(model.damping[mf] / np.maximum(K, 1e-300)))
        drifting = seg.duration >= 50.0 * tau
    return drifting
