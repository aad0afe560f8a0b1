"""HeatAnalogyModel: the heat-conduction-analogy deformation model (Eq. 4-22, docs/MODEL.md §2-§5).

One step (docs/MODEL.md §2 "literal loop"): set q_c from the force (Eq. 4-8), advance the heat
field (Eq. 9-12, `heatsim.heat.solves`), compute the net internal force g by the closure
(Eq. 17-19 plus §4), update by Eq. 22 (or symplectic Euler) with the supports pinned, check
the runtime guards (§5). `simulate(protocol)` runs a load protocol and returns a `Trajectory`.

The model holds what does not change as it steps (mesh, parameters, options, masses, damping,
the closure, the heat solve, the force kernel) and one `ModelState` (``model.state``), written
only by its stepper (`heatsim.model.stepper.ReferenceStepper`, or the fused whole-step kernel
`heatsim.realtime.fused.FusedStepper` for the configurations it covers) and read by the
simulate loop (`heatsim.model.simulate`). The time-step bounds are in
`heatsim.model.time_step`, the heat-solve rules in `heatsim.model.heat_setup`.
"""

from __future__ import annotations

import math

import numpy as np

from heatsim.dynamics.closures import CLOSURES, ClosureContext, make_closure
from heatsim.dynamics.forces import ThermalForce, ThermalForceKernel
from heatsim.dynamics.guards import StabilityGuard
from heatsim.dynamics.source import ContactSource, contact_area, punch_stiffness
from heatsim.errors import ParameterError
from heatsim.model.heat_setup import heat_geometry, make_model_heat_solve
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.model.simulate import simulate
from heatsim.model.state import ModelState
from heatsim.model.stepper import ReferenceStepper
from heatsim.model.time_step import TimeStepBounds
from heatsim.model.trajectory import Trajectory
from heatsim.realtime.fused import FusedStepper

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


def _state_property(name: str, doc: str):
    return property(lambda self: getattr(self.state, name), doc=doc)


class HeatAnalogyModel:
    """The surface model of Zhong et al. (ICRA 2005) with the closures of docs/MODEL.md §4.

    Parameters
    ----------
    mesh : SurfaceMesh or GridMesh (rest points X = mesh.points, m)
    supports : node ids of B (Dirichlet T = T0 and mechanically pinned, Eq. 3, §8.18)
    contact : the loaded node c (not in B, §6)
    params : ModelParameters; options : ModelOptions
    heat_solve : optional object with the HeatSolve protocol (``heatsim.heat.base.HeatSolve``:
        reset, advance(P, q, dt), T, stats, explicit_bound); None builds one with
        `heatsim.model.heat_setup.make_model_heat_solve`.

    Attributes
    ----------
    state : ModelState (positions P, velocities V, temperature T, g, R, reaction, time,
    n_steps; also as read-only properties of the model: ``positions``, ``velocities``,
    ``temperature``, ``P``, ``V``, ``T``, ``g``, ``R``, ``reaction``, ``time``, ``n_steps``);
    constants: X (n, 3) rest points, K_H, K_c, A_c, kappa (n,), masses (n,), damping (n,),
    areas (n,), rest_normals (n, 3), L_min, L_bar, free, mech_free, supports, contact;
    closure, heat, kernel (ThermalForceKernel), thermal (ThermalForce), source
    (ContactSource), guard (StabilityGuard), bounds (TimeStepBounds), stepper.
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
                                 "(docs/MODEL.md §6); allowed: a non-empty set of node ids")
        c = int(np.asarray(contact).reshape(()))
        if not (0 <= c < n):
            raise ParameterError(f"contact: allowed range [0, {n}); got {c}")
        if c in set(self.supports.tolist()):
            raise ParameterError(f"contact: node {c} is a support; Dirichlet overrides the "
                                 f"source and the node is pinned (docs/MODEL.md §6)")
        self.contact = c
        for key in ("mass", "damping", "conductivity"):
            v = getattr(p, key)
            if isinstance(v, np.ndarray) and v.shape != (n,):
                raise ParameterError(f"{key}: expected a scalar or shape ({n},); got {v.shape}")
        if o.anisotropy == "literal" and p.T0 != 0.0:
            raise ParameterError(f"T0: the literal anisotropic form needs T0 = 0 (zero load must "
                                 f"give zero motion, docs/MODEL.md §4, §6); got {p.T0!r}")
        self.free = np.ones(n, dtype=bool)
        self.free[self.supports] = False

        # geometry at rest
        self.areas = np.asarray(mesh.control_areas(X), dtype=float)
        bad = np.flatnonzero(~(self.areas > 0))
        if bad.size:
            raise ParameterError(f"mesh: control area of node {bad[0]} is {self.areas[bad[0]]!r}"
                                 f"; must be > 0 (docs/MODEL.md §6)")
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

        # force kernel, source, closure
        closure_cls = CLOSURES[o.closure]
        self.heat_geometry = heat_geometry(o)
        self.force_geometry_rest = self.heat_geometry == "rest"
        weighted = o.edge_weighting == "weighted"
        if weighted and not hasattr(mesh, "edge_weights"):
            raise ParameterError("edge_weighting: 'weighted' needs a triangle net (w_ij from "
                                 "cotangents, docs/MODEL.md §8.15); allowed for GridMesh: "
                                 "['unweighted']")
        w0 = np.asarray(mesh.edge_weights(X)) if weighted else None
        sat = o.saturation
        self.kernel = ThermalForceKernel(
            mesh.edges, mesh.incidence, p.conductivity, o.anisotropy,
            weights=w0, T0=p.T0, T_sat=p.T_sat if sat else None,
            f_max=p.f_max if sat else None, backend=o.backend)
        if sat and p.T_sat is None and p.f_max is None:
            raise ParameterError("saturation: needs T_sat and/or f_max (docs/MODEL.md §4 S); "
                                 "got neither")
        self.thermal = ThermalForce(self.kernel, X, self.force_geometry_rest, w0,
                                    mesh.edge_weights if weighted else None)
        self.source = ContactSource(o.source, o.sign, self.A_c, self.K_H, c, X[c],
                                    self.rest_normals[c], p.young, p.thickness)
        self.closure = make_closure(o.closure, self.closure_context())
        self.mech_free = self.free.copy()
        if self.closure.kinematic_contact:
            self.mech_free[c] = False

        # heat solve
        self.heat_kind = o.heat_kind
        if heat_solve is None and not closure_cls.uses_heat:
            from heatsim.heat.null import NullHeatSolve  # closure without heat (e.g. "M")
            heat_solve = NullHeatSolve(n, p.T0)
        self.heat = (heat_solve if heat_solve is not None
                     else make_model_heat_solve(mesh, self.supports, p, o))
        self.bounds = TimeStepBounds(self)

        self.faces = _faces_of(mesh)
        self.guard = StabilityGuard(X, self.faces, self.L_min, self.masses, o.energy_growth,
                                    backend=o.backend)
        self.reset()
        # the fused whole-step kernel for the configurations it covers (same state within
        # 1e-12, tests/heatsim/realtime/test_fused.py), else the reference stepper
        self._reference = ReferenceStepper(self)
        self._fused = (FusedStepper(self) if o.backend == "numba"
                       and not FusedStepper.unsupported(self) else None)

    def closure_context(self) -> ClosureContext:
        """The narrow view of this model a closure receives (`ClosureContext`)."""
        o = self.options
        return ClosureContext(
            X=self.X, rest_normals=self.rest_normals, contact=self.contact, kappa=self.kappa,
            K_H=self.K_H, A_c=self.A_c, L_bar=self.L_bar,
            contact_damping=float(self.damping[self.contact]), params=self.params,
            energy_map=o.energy_map, target_direction=o.target_direction,
            thermal=self.thermal, source=self.source, edges=self.kernel.edges,
            incidence=self.kernel.incidence)

    def edge_weights_at(self, P):
        """w_ij for the weighted option (§8.15): fixed at rest, or on the current P."""
        return self.thermal.weights_at(P)

    # ----------------------------------------------------------------------- state
    def reset(self):
        """Back to rest: P = X, V = 0, T = T0, t = 0 (a new `ModelState`)."""
        self.state = ModelState.at_rest(self.X, self.params.T0)
        self.heat.reset()
        self.guard.reset()
        self._dt_cache = None

    positions = _state_property("P", "Positions (n, 3) (m), the state's array.")
    velocities = _state_property("V", "Velocities (n, 3) (m/s).")
    temperature = _state_property("T", "Temperature (n,) of the last step (K).")
    P = _state_property("P", "Positions (n, 3) (m) (= positions).")
    V = _state_property("V", "Velocities (n, 3) (m/s) (= velocities).")
    T = _state_property("T", "Temperature (n,) (K) (= temperature).")
    g = _state_property("g", "Net internal force (n, 3) of the last step (N).")
    R = _state_property("R", "Residual F - g (n, 3) of the last step (N).")
    reaction = _state_property("reaction", "Contact force vector (3,) of the last step (N).")
    time = _state_property("time", "Simulated time (s).")
    n_steps = _state_property("n_steps", "Steps since the last reset.")

    @property
    def stepper(self):
        """The stepper that advances `state`: the fused kernel or the reference stepper."""
        return self._fused if self._fused is not None else self._reference

    # ----------------------------------------------------------------------- source
    def contact_displacement_magnitude(self, F_mag: float) -> float:
        """S_H = |F| / K_H (Eq. 6-8 through the punch compliance, §4 A)."""
        return self.source.displacement(F_mag)

    def source_q(self, F_vec, F_mag, P) -> float:
        """q_c of Eq. 4/5 with the options `source` and `sign` (§4, §8.7-10)."""
        return self.source(F_vec, F_mag, P)

    # ----------------------------------------------------------------------- time step
    def stiffness_bound(self, F_mag: float, direction=(0.0, 0.0, -1.0), P=None, T=None):
        """Per-node K_i of §5 for a load |F| = F_mag: from (P, T) when given, else from the
        steady temperature of that load on the rest geometry (upper bound of the transient)."""
        return self.bounds.stiffness(F_mag, direction, P, T)

    def time_step_bound(self, F_mag: float, direction=(0.0, 0.0, -1.0)) -> tuple[float, int, str]:
        """Automatic Delta t (§5) for the load magnitude F_mag: (dt, node, which)."""
        return self.bounds.bound(F_mag, direction)

    def check_time_step(self, dt: float, F_mag: float, direction=(0.0, 0.0, -1.0)) -> None:
        """Raise TimeStepError when dt is above the §5 bound for load F_mag."""
        self.bounds.check(dt, F_mag, direction)

    # ----------------------------------------------------------------------- one step
    def advance(self, force, dt: float, target=None, target_velocity=None, F_mag=None) -> None:
        """One step of Eq. 20-22 through the model's stepper, without the runtime guards.

        force : (3,) contact force (N); with `target` (m) and `target_velocity` (m/s) the
        contact is displacement-controlled (kinematic). F_mag: |force| when known. The result
        is in `state`.
        """
        if self._fused is not None:
            self._fused.advance(force, dt, 1, target=target, target_velocity=target_velocity)
        else:
            self._reference.step(force, dt, target, target_velocity, F_mag)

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
        st = self.state
        if probe is not None:
            vel = (probe - st.P[c]) / dt
            self.advance(F_vec if u_mag > 0 else np.zeros(3), dt, target=probe,
                         target_velocity=vel)
        else:
            self.advance(F_vec, dt, F_mag=F_mag)
        step = st.n_steps
        self.guard.check_motion(step, st.V, dt, st.v2, st.imax)
        if step % self.options.guard_every == 0:
            self.guard.check_state(step, st.P, st.v2, dt)
        return st.reaction.copy()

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
        return simulate(self, protocol, output_times, record_every, on_instability)

    def bookkeeping(self) -> dict:
        """Force bookkeeping of §9 on the current state: applied F (contact force vector), the
        net thermal thrust sum_free g^th, the tether sum sum_free kappa u (A, T), the support
        reaction sum_B g, and sum_free g (= F at equilibrium); the closure adds its terms."""
        st, free = self.state, self.free
        g = st.g.copy()
        out = {"F": np.array(st.reaction, copy=True), "sum_free_g": g[free].sum(axis=0),
               "support_reaction": g[~free].sum(axis=0)}
        out.update(self.closure.bookkeeping(st.P, st.T, g, free))
        return out
