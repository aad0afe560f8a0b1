"""The simulate loop: a load protocol from rest to a Trajectory (docs/MODEL.md §4, §5, §9).

Per step: the protocol's force (or contact displacement, with the reaction recorded), one step
through the model's stepper (``HeatAnalogyModel.advance``), the runtime guards (§5, §6), the
curve samples, the output snapshots and, every ``recheck_every`` steps of an automatic run,
the time step re-evaluated on the current state. Hold phases end early at equilibrium (§4
tolerances); closure drift over hold phases is detected (§3 F3, §4 L) and reported as
``drifting`` with a DriftWarning.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from heatsim.dynamics.guards import DriftDetector
from heatsim.dynamics.integrate import check_time_step, equilibrium_reached, stable_time_step
from heatsim.errors import DriftWarning, ParameterError, StabilityError
from heatsim.model.trajectory import Trajectory

__all__ = ["simulate"]


class _MaxSteps(Exception):
    pass


def _initial_time_step(model, F_peak, d_hat):
    """(dt0, auto): the §5 step for the peak load (or the requested dt, checked)."""
    o = model.options
    K_peak = model.stiffness_bound(F_peak, d_hat)
    model.closure.check_load(F_peak, d_hat, stacklevel=4)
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


def simulate(model, protocol, output_times=None, record_every: int = 1,
             on_instability: str = "raise") -> Trajectory:
    """Run `protocol` on `model` from rest and return its Trajectory (see
    ``HeatAnalogyModel.simulate`` for the arguments)."""
    if on_instability not in ("raise", "return"):
        raise ParameterError(f"on_instability: allowed values ['raise', 'return']; "
                             f"got {on_instability!r}")
    if not (isinstance(record_every, (int, np.integer)) and record_every >= 1):
        raise ParameterError(f"record_every: allowed range integer >= 1; got {record_every!r}")
    o = model.options
    model.reset()
    st = model.state
    guard = model.guard
    disp = protocol.kind == "displacement"
    d_hat = np.asarray(protocol.direction, float)
    peak = protocol.max_magnitude
    F_peak = model.K_H * peak if disp else peak
    dt0, auto = _initial_time_step(model, F_peak, d_hat)
    dt = dt0
    outs = np.sort(np.asarray([] if output_times is None else output_times, float))
    k_out = 0
    positions, temps = {}, {}
    c = model.contact
    Xc = model.X[c]
    times, force, displ = [0.0], [0.0], [0.0]
    drift = DriftDetector(o.drift_windows, o.drift_ratio, 0.0)
    drifting = False
    equilibrium = False
    status, message = "ok", ""
    n_free = int(model.free.sum())
    mf = model.mech_free
    n_outs = len(outs)
    F_buf = np.zeros(3)
    sp_buf = np.zeros(model.n)
    Xc_d = float(Xc @ d_hat)
    t_wall = time.perf_counter()
    t = 0.0

    def snapshots():  # store the output times reached by t
        nonlocal k_out
        while k_out < n_outs and t >= outs[k_out] - 1e-12 * max(t, 1.0):
            positions[float(outs[k_out])] = st.P.copy()
            temps[float(outs[k_out])] = st.T.copy()
            k_out += 1

    try:
        for seg in protocol.segments:
            hold = seg.kind == "hold"
            equilibrium = False
            if hold:
                drift.reset()
            tau = 0.0
            eps = 1e-12 * max(seg.duration, 1e-300)
            while tau < seg.duration - eps:
                if st.n_steps >= o.max_steps:
                    raise _MaxSteps()
                h = min(dt, seg.duration - tau)
                val = seg.value(tau)
                if disp:
                    u_next = seg.value(tau + h)
                    model.advance(model.K_H * val * d_hat, h, target=Xc + u_next * d_hat,
                                  target_velocity=seg.rate * d_hat)
                else:
                    np.multiply(d_hat, val, out=F_buf)
                    model.advance(F_buf, h, F_mag=abs(val))
                tau += h
                t += h
                step = st.n_steps
                v2 = guard.check_motion(step, st.V, h, st.v2, st.imax)
                if step % o.guard_every == 0:
                    guard.check_state(step, st.P, v2, h)
                if hold:
                    np.sqrt(v2, out=sp_buf)  # pinned nodes have v2 = 0
                    sp_sum = float(sp_buf.sum())
                    if not mf[c]:
                        sp_sum -= float(sp_buf[c])
                    drift.add(sp_sum / max(n_free, 1))
                if step % record_every == 0:
                    times.append(t)
                    force.append(float(st.reaction @ d_hat) if disp else val)
                    displ.append(float(st.P[c] @ d_hat) - Xc_d)
                if k_out < n_outs:
                    snapshots()
                if auto and step % o.recheck_every == 0:
                    K = model.closure.stiffness(st.P, st.T)
                    dt_now, _, _ = stable_time_step(
                        model.masses, model.damping, K, mf, o.integrator, o.safety,
                        V=st.V, L_min=model.L_min, speed_fraction=o.speed_fraction)
                    dt = min(dt0, dt_now)
                if hold and step % o.equilibrium_every == 0:
                    F_mag = abs(val) * (model.K_H if disp else 1.0)
                    if equilibrium_reached(st.R, st.V, h, mf, F_mag, model.L_bar,
                                           o.equilibrium_force_tol, o.equilibrium_motion_tol):
                        equilibrium = True
                        t += seg.duration - tau  # the rest of the hold is skipped
                        break
            if hold:
                drifting = _hold_drifts(model, drift, seg, dt, F_peak, equilibrium)
                snapshots()
        if times[-1] != t:
            times.append(t)
            force.append(float(st.reaction @ d_hat))
            displ.append(float((st.P[c] - Xc) @ d_hat))
    except StabilityError as err:
        if on_instability == "raise":
            raise
        status, message = "unstable", str(err)
    except _MaxSteps:
        status = "truncated"
        message = (f"stopped at max_steps={o.max_steps} at t={t:.6g} s of "
                   f"{protocol.duration:.6g} s")
    wall = time.perf_counter() - t_wall
    if drifting:
        message = (message + "; " if message else "") + (
            f"closure {o.closure} drifting: mean speed does not decay over the hold "
            f"(docs/MODEL.md §3 F3, §4 L)")
        warnings.warn(message, DriftWarning, stacklevel=3)
    positions[float(t)] = st.P.copy()
    temps[float(t)] = st.T.copy()
    return Trajectory(
        times=np.asarray(times), force=np.asarray(force), displacement=np.asarray(displ),
        positions=positions, temperature=st.T.copy(), n_steps=st.n_steps, dt=float(dt0),
        wall_time_per_step=wall / max(st.n_steps, 1), equilibrium=bool(equilibrium),
        drifting=bool(drifting), status=status, message=message,
        rest_points=model.X.copy(), faces=model.faces, temperatures=temps,
        contact=c, supports=model.supports.copy(), bookkeeping=model.bookkeeping(),
        heat_stats=dict(getattr(model.heat, "stats", {}) or {}),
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
