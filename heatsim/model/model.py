"""HeatAnalogyModel: the heat-conduction-analogy deformation model (Eq. 4-22, MODEL_SPEC §2-§5).

One step (MODEL_SPEC §2 "literal loop"): set q_c from the force (Eq. 4-8), advance the heat
field (Eq. 9-12, `heatsim.heat.solves`), compute the net internal force g by the closure
(Eq. 17-19 plus §4), update by Eq. 22 (or symplectic Euler) with the supports pinned, check
the runtime guards (§5). `simulate(protocol)` runs a load protocol and returns a `Trajectory`.
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from heatsim.dynamics.closures import CLOSURES, make_closure
from heatsim.dynamics.forces import ThermalForceKernel
from heatsim.dynamics.integrate import (
    DriftDetector,
    StabilityGuard,
    check_time_step,
    equilibrium_reached,
    fused_step,
    stable_time_step,
)
from heatsim.dynamics.source import (
    contact_area,
    is_compressive,
    punch_stiffness,
    signed_source,
    source_magnitude,
)
from heatsim.errors import DriftWarning, ParameterError, SnapThroughWarning, StabilityError
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.model.trajectory import Trajectory

__all__ = ["HeatAnalogyModel"]


def _node_set(key, nodes, n) -> np.ndarray:
    s = np.asarray(nodes)
    if s.size and not np.issubdtype(s.dtype, np.integer):
        raise ParameterError(f"{key}: expected integer node ids; got dtype {s.dtype}")
    s = np.unique(s.astype(np.int64).reshape(-1))
    if s.size and (s[0] < 0 or s[-1] >= n):
        bad = int(s[0] if s[0] < 0 else s[-1])
        raise ParameterError(f"{key}: allowed range [0, {n}); got node {bad}")
    return s


def _faces_of(mesh):
    faces = getattr(mesh, "faces", None)
    if faces is not None:
        return np.asarray(faces)
    quads = getattr(mesh, "quads", None)
    if quads is not None and len(quads):
        q = np.asarray(quads)
        return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])
    return None


class HeatAnalogyModel:
    """The surface model of Zhong et al. (ICRA 2005) with the closures of MODEL_SPEC §4.

    Parameters
    ----------
    mesh : SurfaceMesh or GridMesh (rest points X = mesh.points, m)
    supports : node ids of B (Dirichlet T = T0 and mechanically pinned, Eq. 3, §8.18)
    contact : the loaded node c (not in B, §6)
    params : ModelParameters; options : ModelOptions
    heat_solve : optional object with the HeatSolve protocol (reset, advance(P, q, dt), T,
        stats, explicit_bound); None builds one with `heatsim.heat.solves.make_heat_solve`.

    Attributes
    ----------
    positions (n, 3), velocities (n, 3), temperature (n,), time, n_steps; K_H, A_c, kappa (n,),
    masses (n,), damping (n,).
    """

    def __init__(self, mesh, supports, contact, params: ModelParameters | None = None,
                 options: ModelOptions | None = None, heat_solve=None):
        self.mesh = mesh
        self.params = params if params is not None else ModelParameters()
        self.options = options if options is not None else ModelOptions()
        p, o = self.params, self.options
        X = np.ascontiguousarray(mesh.points, dtype=np.float64).copy()
        n = len(X)
        self.X = X
        self.n = n
        self.supports = _node_set("supports", supports, n)
        if self.supports.size == 0:
            raise ParameterError("supports: empty; a Dirichlet/pinned set B is required "
                                 "(MODEL_SPEC §6); allowed: a non-empty set of node ids")
        c = int(np.asarray(contact).reshape(()))
        if not (0 <= c < n):
            raise ParameterError(f"contact: allowed range [0, {n}); got {c}")
        if c in set(self.supports.tolist()):
            raise ParameterError(f"contact: node {c} is a support; Dirichlet overrides the "
                                 f"source and the node is pinned (MODEL_SPEC §6)")
        self.contact = c
        for key in ("mass", "damping", "conductivity"):
            v = getattr(p, key)
            if isinstance(v, np.ndarray) and v.shape != (n,):
                raise ParameterError(f"{key}: expected a scalar or shape ({n},); got {v.shape}")
        if o.anisotropy == "literal" and p.T0 != 0.0:
            raise ParameterError(f"T0: the literal anisotropic form needs T0 = 0 (zero load must "
                                 f"give zero motion, MODEL_SPEC §4, §6); got {p.T0!r}")
        self.free = np.ones(n, dtype=bool)
        self.free[self.supports] = False

        # geometry at rest
        self.areas = np.asarray(mesh.control_areas(X), dtype=float)
        bad = np.flatnonzero(~(self.areas > 0))
        if bad.size:
            raise ParameterError(f"mesh: control area of node {bad[0]} is {self.areas[bad[0]]!r}"
                                 f"; must be > 0 (MODEL_SPEC §6)")
        self.rest_normals = np.asarray(mesh.vertex_normals(X), dtype=float)
        self.L_min = float(mesh.min_edge_length(X))
        self.L_bar = float(mesh.mean_edge_length(X))
        self.A_c = contact_area(self.areas, X, c, p.contact_radius)
        self.K_H = punch_stiffness(p.young, p.poisson, self.A_c)
        self.K_c = p.K_c if p.K_c is not None else self.K_H
        self.kappa = self.K_c * self.areas / self.A_c

        # mass, damping (Eq. 20, §8.2, §8.22)
        m = p.areal_density * self.areas if p.areal_density is not None else p.mass
        self.masses = np.broadcast_to(np.asarray(m, float), (n,)).copy()
        self.damping = np.broadcast_to(np.asarray(p.damping, float), (n,)).copy()

        # closure and force kernel
        closure_cls = CLOSURES[o.closure]
        self.force_geometry_rest = o.geometry == "rest" or closure_cls.rest_geometry
        self.heat_geometry = "rest" if self.force_geometry_rest else "current"
        self._weighted = o.edge_weighting == "weighted"
        if self._weighted and not hasattr(mesh, "edge_weights"):
            raise ParameterError("edge_weighting: 'weighted' needs a triangle net (w_ij from "
                                 "cotangents, MODEL_SPEC §8.15); allowed for GridMesh: "
                                 "['unweighted']")
        self._w0 = np.asarray(mesh.edge_weights(X)) if self._weighted else None
        sat = o.saturation
        self.kernel = ThermalForceKernel(
            mesh.edges, mesh.incidence, p.conductivity, o.anisotropy,
            weights=self._w0, T0=p.T0, T_sat=p.T_sat if sat else None,
            f_max=p.f_max if sat else None, backend=o.backend)
        if sat and p.T_sat is None and p.f_max is None:
            raise ParameterError("saturation: needs T_sat and/or f_max (MODEL_SPEC §4 S); "
                                 "got neither")
        self.closure = make_closure(o.closure, self)
        self.mech_free = self.free.copy()
        if self.closure.kinematic_contact:
            self.mech_free[c] = False

        # heat solve
        self.heat_kind = o.heat_kind
        if heat_solve is None and not getattr(closure_cls, "uses_heat", True):
            from heatsim.heat.null import NullHeatSolve  # closure without heat (e.g. "M")
            heat_solve = NullHeatSolve(n, p.T0)
        self.heat = heat_solve if heat_solve is not None else self._make_heat(self.heat_kind)
        self._probe_heat = None
        self._theta_unit = None

        self.guard = StabilityGuard(X, _faces_of(mesh), self.L_min, self.masses,
                                    o.energy_growth)
        self._symplectic = o.integrator == "symplectic_euler"
        self._inv_m1 = 1.0 / self.masses
        self._pinned = ~self.free
        self._zero3 = np.zeros(3)
        self._v2 = np.zeros(n)
        self._imax = 0
        self._q_key, self._q_val = None, 0.0
        self._q = np.zeros(n)
        self._acc = np.empty((n, 3))
        # fused whole-step kernel (heatsim.realtime.fused) for the configurations it covers
        from heatsim.realtime.fused import FusedStepper
        self._fused = (FusedStepper(self) if o.backend == "numba"
                       and not FusedStepper.unsupported(self) else None)
        self.reset()

    # ----------------------------------------------------------------- construction helpers
    def _heat_anisotropy(self):
        k = self.params.conductivity
        if self.options.anisotropy == "conservative" and not isinstance(k, np.ndarray):
            return "isotropic"
        return self.options.anisotropy

    def _make_heat(self, kind, geometry=None):
        from heatsim.heat import solves as heat_solves
        p = self.params
        opts = dict(self.options.heat_options)
        if kind != self.heat_kind:  # the probe solve of the dt bound: common options only
            common = getattr(heat_solves, "_COMMON_OPTIONS", ("weights",))
            opts = {k: v for k, v in opts.items() if k in common}
        return heat_solves.make_heat_solve(kind, self.mesh, p.conductivity, p.capacity,
                                           self.supports, T0=p.T0,
                                           anisotropy=self._heat_anisotropy(),
                                           geometry=geometry or self.heat_geometry, **opts)

    def edge_weights_at(self, P):
        """w_ij for the weighted option (§8.15): fixed at rest, or on the current P."""
        if not self._weighted:
            return None
        if self.force_geometry_rest or P is self.X:
            return self._w0
        return np.asarray(self.mesh.edge_weights(P))

    # ----------------------------------------------------------------------- state
    def reset(self):
        """Back to rest: P = X, V = 0, T = T0, t = 0."""
        self.P = self.X.copy()
        self.V = np.zeros_like(self.X)
        self.heat.reset()
        self.T = np.full(self.n, self.params.T0)
        self.time = 0.0
        self.n_steps = 0
        self.g = np.zeros_like(self.X)
        self.R = np.zeros_like(self.X)
        self.reaction = np.zeros(3)
        self.guard.reset()
        self._dt_cache = None

    @property
    def positions(self) -> np.ndarray:
        return self.P

    @property
    def velocities(self) -> np.ndarray:
        return self.V

    @property
    def temperature(self) -> np.ndarray:
        return self.T

    # ----------------------------------------------------------------------- source
    def contact_displacement_magnitude(self, F_mag: float) -> float:
        """S_H = |F| / K_H (Eq. 6-8 through the punch compliance, §4 A)."""
        return F_mag / self.K_H

    def source_q(self, F_vec, F_mag, P) -> float:
        """q_c of Eq. 4/5 with the options `source` and `sign` (§4, §8.7-10)."""
        if F_mag == 0.0:
            return 0.0
        o, p = self.options, self.params
        if o.source != "self_consistent":
            key = (F_vec[0], F_vec[1], F_vec[2])
            if key == self._q_key:
                return self._q_val
            self._q_key = None
        F_hat = F_vec / F_mag
        S = None
        if o.source == "self_consistent":
            S = float(np.dot(P[self.contact] - self.X[self.contact], F_hat))
        mag = source_magnitude(o.source, F_mag, self.A_c, self.K_H, S_contact=S,
                               young=p.young, thickness=p.thickness)
        q = signed_source(mag, o.sign, is_compressive(F_hat, self.rest_normals[self.contact]))
        if o.source != "self_consistent":
            self._q_key, self._q_val = key, q
        return q

    # ----------------------------------------------------------------------- time step
    def stiffness_bound(self, F_mag: float, direction=(0.0, 0.0, -1.0), P=None, T=None):
        """Per-node K_i of §5 for a load |F| = F_mag: from (P, T) when given, else from the
        steady temperature of that load on the rest geometry (upper bound of the transient)."""
        if T is None:
            d = np.asarray(direction, float)
            d = d / np.linalg.norm(d)
            q = self._q_estimate(F_mag * d, F_mag)
            # steady T is linear in q on the rest geometry: one solve for q_c = 1, cached
            T = self.params.T0 + q * self._unit_temperature() if q != 0.0 else \
                np.full(self.n, self.params.T0)
            P = self.X
        return self.closure.stiffness(self.X if P is None else P, T)

    def _unit_temperature(self) -> np.ndarray:
        """Steady T - T0 for q_c = 1 on the rest geometry (cached; §5 bound, F^2 scaling)."""
        if self._theta_unit is None:
            if self._probe_heat is None:
                self._probe_heat = (self.heat if self.heat_kind == "steady"
                                    and self.heat_geometry == "rest"
                                    else self._make_heat("steady", geometry="rest"))
            qv = np.zeros(self.n)
            qv[self.contact] = 1.0
            self._theta_unit = np.array(self._probe_heat.advance(self.X, qv, 1.0),
                                        copy=True) - self.params.T0
            self._probe_heat.reset()
        return self._theta_unit

    def _q_estimate(self, F_vec, F_mag):
        """q_c for the time-step bound: the Hooke value when the source depends on the state."""
        if self.options.closure == "W":  # power F . V_c with the terminal speed |F|/gamma_c
            return max(F_mag**2 / (self.damping[self.contact] * self.A_c),
                       source_magnitude("hooke", F_mag, self.A_c, self.K_H))
        if self.options.source == "self_consistent":
            return source_magnitude("hooke", F_mag, self.A_c, self.K_H)
        return self.source_q(F_vec, F_mag, self.X)

    def time_step_bound(self, F_mag: float, direction=(0.0, 0.0, -1.0)) -> tuple[float, int, str]:
        """Automatic Delta t (§5) for the load magnitude F_mag: (dt, node, which)."""
        K = self.stiffness_bound(F_mag, direction)
        dt, node, which = stable_time_step(self.masses, self.damping, K, self.mech_free,
                                           self.options.integrator, self.options.safety)
        if F_mag > 0:  # |V| dt <= 0.1 L_min with the terminal speed |F|/gamma_c (§5)
            dt_v = self.options.speed_fraction * self.L_min * self.damping[self.contact] / F_mag
            if dt_v < dt:
                dt, node, which = dt_v, self.contact, "speed"
        return dt, node, which

    def check_time_step(self, dt: float, F_mag: float, direction=(0.0, 0.0, -1.0)) -> None:
        """Raise TimeStepError when dt is above the §5 bound for load F_mag."""
        K = self.stiffness_bound(F_mag, direction)
        check_time_step(dt, self.masses, self.damping, K, self.mech_free,
                        self.options.integrator, self.options.safety)

    # ----------------------------------------------------------------------- one step
    def _advance(self, F_vec, dt, target=None, target_velocity=None, F_mag=None):
        """One step of Eq. 20-22 (force control, or kinematic contact when `target` given)."""
        c = self.contact
        P, V = self.P, self.V
        if F_mag is None:
            F_mag = math.sqrt(float(F_vec @ F_vec))
        closure = self.closure
        if self._fused is not None:  # same state within 1e-12 (tests/heatsim/realtime/test_fused.py)
            self._fused.advance(F_vec, dt, 1, target=target, target_velocity=target_velocity)
            return
        if closure.kinematic_contact:
            new = closure.contact_target(F_vec, F_mag)  # also sets the closure's S_H, F_hat
            if target is None:
                target_velocity = (new - P[c]) / dt
                target = new
        self._q[c] = closure.source(F_vec, F_mag, P, V)
        T = self.heat.advance(self.X if self.force_geometry_rest else P, self._q, dt)
        self.T = T
        g = closure.internal_force(P, V, T)
        self.g = g
        kin = target is not None
        if kin:
            Vc_old = V[c].copy()
        self._imax = fused_step(P, V, g, self._zero3 if kin else F_vec, c, self._inv_m1,
                                self.damping, dt, self._pinned, self.X,
                                self._symplectic, self.R, self._v2, self.options.backend)
        if kin:
            P[c] = target
            V[c] = target_velocity
            self.reaction = (self.masses[c] * (V[c] - Vc_old) / dt + self.damping[c] * V[c]
                             + g[c])
            self.R[c] = 0.0
            self._v2[c] = float(V[c] @ V[c])
            if self._v2[c] > self._v2[self._imax]:
                self._imax = c
        else:
            self.reaction = F_vec
        self.time += dt
        self.n_steps += 1

    def step(self, force=None, *, probe=None, dt=None):
        """One step for the haptic / API use (§8.17).

        force : (3,) contact force (N), force control; probe : (3,) contact position (m),
        displacement control (returns the reaction F_c = m a + gamma V + g_c).
        dt : step (s); None = the automatic bound for this load. Returns the contact force
        vector (applied or reaction).
        """
        if (force is None) == (probe is None):
            raise ParameterError("step: give exactly one of force= or probe=")
        c = self.contact
        if probe is not None:
            probe = np.asarray(probe, float).reshape(3)
            u = probe - self.X[c]
            u_mag = math.sqrt(float(u @ u))
            F_vec = self.K_H * u
        else:
            F_vec = np.asarray(force, dtype=float).reshape(3)
        F_mag = math.sqrt(float(F_vec @ F_vec))
        if dt is None:
            # the bound only falls as |F| grows (K_th ~ F^2, §5): recompute it (one steady
            # solve) only when |F| exceeds the load it was computed for, with 25% headroom
            if self._dt_cache is None or F_mag > self._dt_cache[0]:
                F_b = 1.25 * F_mag
                d = F_vec / F_mag if F_mag > 0 else np.array([0.0, 0.0, -1.0])
                self._dt_cache = (F_b, self.time_step_bound(F_b, d)[0])
            dt = self.options.dt or self._dt_cache[1]
        if probe is not None:
            vel = (probe - self.P[c]) / dt
            self._advance(F_vec if u_mag > 0 else np.zeros(3), dt, target=probe,
                          target_velocity=vel)
        else:
            self._advance(F_vec, dt, F_mag=F_mag)
        step = self.n_steps
        self.guard.check_motion(step, self.V, dt, self._v2, self._imax)
        if step % self.options.guard_every == 0:
            self.guard.check_state(step, self.P, self._v2, dt)
        return self.reaction.copy()

    # ----------------------------------------------------------------------- simulate
    def simulate(self, protocol, output_times=None, record_every: int = 1,
                 on_instability: str = "raise") -> Trajectory:
        """Run a load protocol from rest and return its Trajectory (§4, §5, §9).

        output_times : times (s) at which node positions and temperatures are stored (plus the
        final state). record_every : steps between samples of the force/displacement curve.
        on_instability : "raise" (StabilityError with .step, .node) or "return" (a Trajectory
        with status "unstable" and the message).
        Hold phases end early at equilibrium (§4 tolerances). Closure drift over hold phases is
        detected (§4 L) and reported as `drifting` (with a DriftWarning).
        """
        if on_instability not in ("raise", "return"):
            raise ParameterError(f"on_instability: allowed values ['raise', 'return']; "
                                 f"got {on_instability!r}")
        if not (isinstance(record_every, (int, np.integer)) and record_every >= 1):
            raise ParameterError(f"record_every: allowed range integer >= 1; got {record_every!r}")
        o = self.options
        self.reset()
        disp = protocol.kind == "displacement"
        d_hat = np.asarray(protocol.direction, float)
        peak = protocol.max_magnitude
        F_peak = self.K_H * peak if disp else peak
        K_peak = self.stiffness_bound(F_peak, d_hat)
        self._warn_snap_through(F_peak, d_hat)
        dt0, node0, _ = stable_time_step(self.masses, self.damping, K_peak, self.mech_free,
                                         o.integrator, o.safety)
        if F_peak > 0 and self.damping[self.contact] > 0:
            # |V| dt <= 0.1 L_min with the terminal speed |F|/gamma_c (§5); without damping
            # there is no terminal speed and the in-loop speed recheck applies
            dt0 = min(dt0, o.speed_fraction * self.L_min * self.damping[self.contact] / F_peak)
        if o.dt is not None:
            if o.enforce_dt:
                check_time_step(o.dt, self.masses, self.damping, K_peak, self.mech_free,
                                o.integrator, o.safety)
            dt0 = o.dt
        auto = o.dt is None
        if not dt0 > 0:
            raise ParameterError(f"dt: the automatic step is {dt0!r} (node {node0}); allowed "
                                 f"range (0, inf) (MODEL_SPEC §5)")
        dt = dt0
        outs = np.sort(np.asarray([] if output_times is None else output_times, float))
        k_out = 0
        positions, temps = {}, {}
        c = self.contact
        Xc = self.X[c]
        times, force, displ = [0.0], [0.0], [0.0]
        drift = DriftDetector(o.drift_windows, o.drift_ratio, 0.0)
        drifting = False
        equilibrium = False
        status, message = "ok", ""
        rest_speed = 0.0
        n_free = int(self.free.sum())
        mf = self.mech_free
        F_buf = np.zeros(3)
        sp_buf = np.zeros(self.n)
        Xc_d = float(Xc @ d_hat)
        t_wall = time.perf_counter()
        t = 0.0
        try:
            for seg in protocol.segments:
                hold = seg.kind == "hold"
                equilibrium = False
                if hold:
                    drift.reset()
                tau = 0.0
                eps = 1e-12 * max(seg.duration, 1e-300)
                while tau < seg.duration - eps:
                    if self.n_steps >= o.max_steps:
                        raise _MaxSteps()
                    h = min(dt, seg.duration - tau)
                    val = seg.value(tau)
                    if disp:
                        u_next = seg.value(tau + h)
                        self._advance(self.K_H * val * d_hat, h, target=Xc + u_next * d_hat,
                                      target_velocity=seg.rate * d_hat)
                    else:
                        np.multiply(d_hat, val, out=F_buf)
                        self._advance(F_buf, h, F_mag=abs(val))
                    tau += h
                    t += h
                    step = self.n_steps
                    v2 = self.guard.check_motion(step, self.V, h, self._v2, self._imax)
                    if step % o.guard_every == 0:
                        self.guard.check_state(step, self.P, v2, h)
                    if hold:
                        np.sqrt(v2, out=sp_buf)  # pinned nodes have v2 = 0
                        sp_sum = float(sp_buf.sum())
                        if not mf[c]:
                            sp_sum -= float(sp_buf[c])
                        drift.add(sp_sum / max(n_free, 1))
                    if step % record_every == 0:
                        times.append(t)
                        force.append(float(self.reaction @ d_hat) if disp else val)
                        displ.append(float(self.P[c] @ d_hat) - Xc_d)
                    while k_out < len(outs) and t >= outs[k_out] - 1e-12 * max(t, 1.0):
                        positions[float(outs[k_out])] = self.P.copy()
                        temps[float(outs[k_out])] = self.T.copy()
                        k_out += 1
                    if auto and step % o.recheck_every == 0:
                        K = self.closure.stiffness(self.P, self.T)
                        dt_now, _, _ = stable_time_step(
                            self.masses, self.damping, K, mf, o.integrator, o.safety,
                            V=self.V, L_min=self.L_min, speed_fraction=o.speed_fraction)
                        dt = min(dt0, dt_now)
                    if hold and step % o.equilibrium_every == 0:
                        F_mag = abs(val) * (self.K_H if disp else 1.0)
                        if equilibrium_reached(self.R, self.V, h, mf, F_mag, self.L_bar,
                                               o.equilibrium_force_tol,
                                               o.equilibrium_motion_tol):
                            equilibrium = True
                            skipped = seg.duration - tau
                            t += skipped
                            break
                if hold:
                    # at rest: below the equilibrium motion tolerance or 1e-8 of the
                    # terminal speed |F|/gamma (round-off floor)
                    g_min = float(self.damping.min())
                    rest_speed = max(o.equilibrium_motion_tol * self.L_bar / dt,
                                     1e-8 * F_peak / g_min if g_min > 0 else 0.0)
                    drift.rest_speed = rest_speed
                    drifting = (not equilibrium) and drift.drifting
                    if drifting and self.closure.restoring:
                        # a restoring closure is judged only over holds long against its
                        # slowest relaxation time gamma_i / K_i (else: a transient, not drift)
                        K = self.closure.stiffness(self.P, self.T)[mf]
                        tau = float(np.max(self.damping[mf] / np.maximum(K, 1e-300)))
                        drifting = seg.duration >= 50.0 * tau
                    while k_out < len(outs) and t >= outs[k_out] - 1e-12 * max(t, 1.0):
                        positions[float(outs[k_out])] = self.P.copy()
                        temps[float(outs[k_out])] = self.T.copy()
                        k_out += 1
            if times[-1] != t:
                times.append(t)
                force.append(float(self.reaction @ d_hat))
                displ.append(float((self.P[c] - Xc) @ d_hat))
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
                f"(MODEL_SPEC §3 F3, §4 L)")
            warnings.warn(message, DriftWarning, stacklevel=2)
        positions[float(t)] = self.P.copy()
        temps[float(t)] = self.T.copy()
        return Trajectory(
            times=np.asarray(times), force=np.asarray(force), displacement=np.asarray(displ),
            positions=positions, temperature=self.T.copy(), n_steps=self.n_steps, dt=float(dt0),
            wall_time_per_step=wall / max(self.n_steps, 1), equilibrium=bool(equilibrium),
            drifting=bool(drifting), status=status, message=message,
            rest_points=self.X.copy(), faces=_faces_of(self.mesh), temperatures=temps,
            contact=c, supports=self.supports.copy(), bookkeeping=self.bookkeeping(),
            heat_stats=dict(getattr(self.heat, "stats", {}) or {}),
        )

    def _warn_snap_through(self, F_mag: float, d_hat) -> None:
        """MODEL_SPEC §6: warn when the contact's negative stiffness 1.73 Q / Lbar^2 (F4,
        Q = q_c A_c) exceeds 0.5 kappa_c (closure A snaps through near 1.73 Q / L^2 = kappa_c)."""
        if self.options.closure != "A" or F_mag <= 0:
            return
        Q = abs(self._q_estimate(F_mag * np.asarray(d_hat, float), F_mag)) * self.A_c
        neg = 1.73 * Q / self.L_bar**2
        kc = float(self.kappa[self.contact])
        if neg > 0.5 * kc:
            warnings.warn(
                f"load |F| = {F_mag:.4g} N: the contact's thermal negative stiffness "
                f"1.73 Q/L^2 = {neg:.4g} N/m exceeds 0.5 kappa_c = {0.5 * kc:.4g} N/m; closure "
                f"A may snap through near |F| = {F_mag * np.sqrt(kc / neg):.4g} N "
                f"(MODEL_SPEC §4 A, §6)", SnapThroughWarning, stacklevel=3)

    def bookkeeping(self) -> dict:
        """Force bookkeeping of §9 on the current state: applied F (contact force vector), the
        net thermal thrust sum_free g^th, the tether sum sum_free kappa u (A, T), the support
        reaction sum_B g, and sum_free g (= F at equilibrium)."""
        free = self.free
        g = self.g.copy()
        out = {"F": self.reaction.copy(), "sum_free_g": g[free].sum(axis=0),
               "support_reaction": g[~free].sum(axis=0)}
        if self.options.closure != "T":
            gth = self.closure.thermal(self.P, self.T)
            out["sum_free_g_th"] = gth[free].sum(axis=0)
        if self.options.closure == "A":
            out["sum_free_tether"] = (self.kappa[free, None]
                                      * (self.P[free] - self.X[free])).sum(axis=0)
        elif self.options.closure == "T":
            out["sum_free_tether"] = g[free].sum(axis=0)
        return out


class _MaxSteps(Exception):
    pass
