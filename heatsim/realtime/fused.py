"""FusedStepper: the fused whole-step kernel as a stepper of `HeatAnalogyModel` (docs/MODEL.md §2).

One call advances the model by many steps of the literal loop (§2) without leaving compiled
code (``heatsim._compiled.whole_step``): heat (Eq. 9-12: Jacobi / Gauss-Seidel relaxation
sweeps, explicit sub-steps, or the steady field as ``q_c`` times a cached unit response), the
thermal force (Eq. 17-19) plus the tether of closure A (§4 A), and the Eq. 22 (or symplectic)
update with the supports pinned, the speed guard (§5), the geometry-refresh test (§5 "re-solve
T once any node has moved") and, on request, the equilibrium test of §4.

Two ways in: ``advance(force, dt, n_steps)`` (one force for every step, or one
displacement-controlled step), and ``drive(dt, forces, targets, velocities)``: a batch with a
force (or a contact target) per step, logging per step the contact force, the contact position
and the sum of the node speeds, so that the simulate loop (``heatsim.model.simulate``) and the
haptic loop (``heatsim.realtime.haptic``) run the kernel between the points where they must
look instead of once per step.

It is one more stepper over the model's `ModelState` (``model.state``), next to the model's
reference stepper, and talks to the heat solve only through its public seam
(``heatsim.heat.base.AssembledHeatSolve``: ``operator``, ``refresh``, ``theta`` /
``set_theta``, ``record_steps``, ``substeps_for``, ``unit_response``). Coverage is declared,
not guessed: the closure's ``fused_form`` ("thermal": L, "tethered": A) and the heat solve's
``fused_form`` ("jacobi", "gauss_seidel", "explicit", "steady"); plus unweighted edge forces,
no saturation and the current geometry for the forces. `FusedStepper.unsupported(model)` says
why not.

Threads: ``threads=1`` runs the serial phases; ``threads >= 2`` the parallel ones (numba
``prange`` over fixed node blocks, per-node gathers, reductions combined in block order) on
meshes of at least ``PARALLEL_MIN_NODES`` stepped nodes. Both give the same bits for any
thread count (tests/heatsim/realtime/test_parallel.py), so the choice is one of speed only
(docs/PERFORMANCE.md).

The steady shortcut is exact algebra, not an approximation: only q_c is non-zero (Eq. 4), so
``K_II theta = q_c A_c e_c`` has the solution ``theta = q_c u`` with ``u = K_II^{-1} A_c e_c``;
``u`` is solved once per geometry version and each step costs one scaling.

The compiled kernel has a numpy twin (``backend="numpy"``) giving the same state within
1e-12 relative (tests/heatsim/realtime/test_fused.py).

Length: one stepper (construction, region, heat operator state, the two ways in and their
bookkeeping) that is cut at the kernel seam already; splitting it would spread its state.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from heatsim._compiled import whole_step as kernel
from heatsim._compiled._jit import MAX_THREADS, get_num_threads, set_num_threads
from heatsim._compiled.guards import inverted_face
from heatsim.dynamics.closures.base import Closure
from heatsim.errors import ParameterError, StabilityError
from heatsim.heat.base import HeatSolve

__all__ = ["FusedStepper", "inverted_face", "HEAT_MODES", "CLOSURE_FORMS", "HAVE_NUMBA",
           "MAX_THREADS", "PARALLEL_MIN_NODES"]

HAVE_NUMBA = kernel.HAVE_NUMBA
#: heat phase of the kernel by the heat solve's ``fused_form``
HEAT_MODES = kernel.HEAT_MODES
#: force phase of the kernel and the tether, by the closure's ``fused_form``: the thermal
#: force of Eq. 17-19 (L), plus the tether (A); closure M's edge springs, with or without the
#: tether (docs/MODEL.md §4 M)
#: closure T's tether to its targets, with its kinematic contact placed at X_c + S_H F_hat
#: (§4 T)
CLOSURE_FORMS = {"thermal": ("thermal", False), "tethered": ("thermal", True),
                 "springs": ("springs", False), "springs_tethered": ("springs", True),
                 "target": ("target", False)}
#: fewest stepped nodes for which ``threads >= 2`` runs the parallel phases (below, the
#: start-up of a parallel loop costs more than it saves; docs/PERFORMANCE.md)
PARALLEL_MIN_NODES = 8192


def _heat_form(heat) -> str | None:
    return heat.fused_form if isinstance(heat, HeatSolve) else None


class FusedStepper:
    """Advance a `HeatAnalogyModel` in place with the fused kernel (same state as
    ``model.step`` within 1e-12 relative; tests/heatsim/realtime/test_fused.py).

    Parameters
    ----------
    model : HeatAnalogyModel whose closure and heat solve declare a ``fused_form``
    backend : "numba" (compiled, default) | "numpy" (vectorised twin, the reference)
    threads : threads of the compiled kernel (1 = serial; 2 .. MAX_THREADS = the parallel
        phases on meshes of at least PARALLEL_MIN_NODES nodes); the results do not depend on it

    The model's state (P, V, T, g, R, v2, reaction, time, n_steps) and its heat solve's field
    and ``stats`` are updated as ``model.step`` would; extra counters are in ``self.stats``
    (``refreshes``: re-assemblies of the heat operator, ``unit_solves``: steady unit-response
    solves, ``calls``: kernel calls, ``steps``). After ``drive``: ``log_force``,
    ``log_contact``, ``log_speed`` (the per-step log) and ``reached`` (equilibrium).
    """

    def __init__(self, model, backend: str = "numba", threads: int = 1):
        why = self.unsupported(model)
        if why:
            raise ParameterError(f"FusedStepper: {why}")
        if backend not in ("numba", "numpy"):
            raise ParameterError(f"backend: allowed values ['numba', 'numpy']; got {backend!r}")
        self.backend = backend if HAVE_NUMBA else "numpy"
        self.threads = threads
        self.model = m = model
        heat = m.heat
        self.mode = HEAT_MODES[heat.fused_form]
        self.heatless = self.mode == HEAT_MODES["none"]
        relaxation = self.mode in (HEAT_MODES["jacobi"], HEAT_MODES["gauss_seidel"])
        self.sweeps = int(heat.sweeps) if relaxation else 1
        self.omega = float(heat.omega) if relaxation else 1.0
        kern = m.kernel
        n, n_e = m.n, len(kern.edges)
        force_kind, self.tether = CLOSURE_FORMS[m.closure.fused_form]
        self.springs = force_kind == "springs"
        # closure T: the contact is placed (its reaction is the driving force K_H u), the
        # heat lives on the rest geometry (assembled once, never refreshed by the motion)
        self.placed = force_kind == "target"
        self.rest = m.force_geometry_rest
        self._n0 = np.ascontiguousarray(m.rest_normals, dtype=float)
        self._t_flags = (m.options.energy_map, m.options.target_direction == "normal")
        if self.springs:  # closure M: the edge slots carry the rest lengths (step_phases)
            net = m.closure.springs
            k_edge, k_node, literal = np.asarray(net.L0, float), np.zeros(n), False
            if self.backend == "numba":  # L0 in the kernel's own arithmetic (x0^2 + x1^2 +
                # x2^2 left to right, not einsum's order): L = L0 exactly at rest, no force
                e0 = m.X[kern.edges[:, 1]] - m.X[kern.edges[:, 0]]
                k_edge = np.sqrt((e0[:, 0] * e0[:, 0] + e0[:, 1] * e0[:, 1])
                                 + e0[:, 2] * e0[:, 2])
            self._form = (kernel.FORCE_KINDS["springs"], float(net.k_s))
        else:
            literal = kern.anisotropy == "literal"
            k = np.asarray(kern.k, float)
            k_edge = np.zeros(n_e) if literal else np.broadcast_to(k, (n_e,))
            k_node = np.broadcast_to(k, (n,)) if literal else np.zeros(n)
            self._form = (kernel.FORCE_KINDS[force_kind], 0.0)
        self._edges = kernel.edges_group(kern.edges, k_edge, k_node, literal)
        self._conductivity = (k_edge, k_node, literal)
        self._tether = (self.tether, np.ascontiguousarray(m.kappa, dtype=float))
        self.pinned = np.ascontiguousarray(~m.free)
        self._inv_m = 1.0 / m.masses
        self._symplectic = m.options.integrator == "symplectic_euler"
        self.T0 = float(m.params.T0)
        self.Lmin2 = float(m.L_min) ** 2
        self._theta = np.zeros(n)
        self._work = np.zeros(n)
        self._T = np.full(n, self.T0)
        self._g = np.zeros((n, 3))
        self._out = np.zeros(5, dtype=np.int64)
        self._u = np.zeros(n)
        self._u_version = -1
        self._heat_key = None
        self._heat_group = None
        self._limits_op = self._limits = None
        # q_c from the force alone (the context's source law, not state-dependent): a batch of
        # forces gets its sources in one vectorised call; else one kernel call per step
        self._batch_source = (type(m.closure).source is Closure.source
                              and m.source.state_free)
        # no heat (closure M): no source, no operator, T = T0; the limits never ask for a
        # re-assembly (heatsim._compiled.whole_step, heat mode 4)
        if self.heatless:
            self._null_heat = self._null_heat_group(n)
            self._limits = kernel.limits_group(m.X, math.inf, self.Lmin2)
        self._c = m.contact
        self._mass_c = float(m.masses[m.contact])
        self._gamma_c = float(m.damping[m.contact])
        self._one = (np.zeros((1, 3)), np.zeros(1), np.zeros((1, 3)), np.zeros((1, 3)))
        self._no_target = (np.zeros(1), np.zeros((1, 3)))
        self._cap = 0
        self._grow(1)
        self.reached = self.guard_failed = False
        g = m.guard
        faces = g.faces if g.faces is not None else np.zeros((0, 3), dtype=np.int64)
        n0 = g.n0 if g.faces is not None else np.zeros((0, 3))
        self._guard_arrays = (np.ascontiguousarray(faces, dtype=np.int64),
                              np.ascontiguousarray(n0, dtype=np.float64), g.faces is not None,
                              np.ascontiguousarray(g.masses, dtype=np.float64),
                              float(g.energy_growth))
        self._ek = np.full(1, -1.0)
        self._no_guard = (0, *self._guard_arrays, 0.0, self._ek)
        self.stats = dict(calls=0, steps=0, refreshes=0, unit_solves=0)
        self._P_seen = self._ref_seen = None
        self._incidence = None
        if self.backend == "numpy":  # the twin's edge sums: signed for the springs
            self._incidence = m.closure.springs.D if self.springs else m.mesh.incidence
        self.set_region(None)

    @property
    def threads(self) -> int:
        """Threads of the compiled kernel (1 = serial phases)."""
        return self._threads

    @threads.setter
    def threads(self, value) -> None:
        if not (isinstance(value, (int, np.integer)) and 1 <= value <= MAX_THREADS):
            raise ParameterError(f"threads: allowed range integer in [1, {MAX_THREADS}] "
                                 f"(numba's pool); got {value!r}")
        self._threads = int(value)

    @property
    def parallel(self) -> bool:
        """True when the next call runs the parallel phases."""
        return (self.backend == "numba" and self._threads > 1
                and len(self._region[0]) >= PARALLEL_MIN_NODES)

    def set_region(self, active) -> None:
        """Step only the nodes of the boolean mask `active` (n,) (None: all nodes).

        Every other node is frozen at rest: T = T0 (Dirichlet) and pinned, like a support;
        the ring of frozen nodes next to the region (the ghost ring) is stepped as pinned so
        that its force g (from the edges into the region) is available to the caller.
        Edges with an active end are evaluated, so an active node sees all of its edges.
        """
        if active is None:
            self.region = None
            self._region = (np.arange(self.model.n, dtype=np.int64),
                            np.arange(len(self._edges[0]), dtype=np.int64))
            pinned, self._active_f = self.pinned, None
        else:
            a = np.asarray(active, dtype=bool)
            if a.shape != (self.model.n,):
                raise ParameterError(f"active: expected shape ({self.model.n},); got {a.shape}")
            ei, ej = self._edges[0], self._edges[1]
            ea = a[ei] | a[ej]
            ext = a.copy()
            ext[ei[ea]] = True
            ext[ej[ea]] = True
            self.region = a
            self._region = (np.flatnonzero(ext).astype(np.int64),
                            np.flatnonzero(ea).astype(np.int64))
            pinned = np.ascontiguousarray(self.pinned | ~a)
            self._active_f = a.astype(float)
        m = self.model
        self._nodes = (m.X, self._inv_m, m.damping, pinned, self._symplectic)
        self._red = kernel.reduction_rows(len(self._region[0]))
        self._chunks = {}
        self._heat_key = None

    def _chunks_for(self, n_chunks: int) -> tuple:
        """The force phase's edge lists for n_chunks chunks of the stepped nodes (cached)."""
        if n_chunks not in self._chunks:
            k_edge, k_node, literal = self._conductivity
            nodes, elist = self._region
            self._chunks[n_chunks] = kernel.edge_chunks(self.model.kernel.edges, nodes, elist,
                                                        n_chunks, k_edge, k_node, literal)
        return self._chunks[n_chunks]

    @property
    def ghost(self) -> np.ndarray:
        """Frozen nodes stepped as pinned next to the region (empty without a region)."""
        if self.region is None:
            return np.zeros(0, dtype=np.int64)
        nodes = self._region[0]
        return nodes[~self.region[nodes]]

    @staticmethod
    def unsupported(model) -> str:
        """Empty string when the fused kernel covers this model, else the reason."""
        o = model.options
        closure = model.closure
        if closure.fused_form not in CLOSURE_FORMS:
            from heatsim.dynamics.closures import CLOSURES

            allowed = sorted(k for k, c in CLOSURES.items() if c.fused_form in CLOSURE_FORMS)
            return f"closure {closure.name!r} not fused (allowed: {allowed})"
        target = CLOSURE_FORMS[closure.fused_form][0] == "target"
        if closure.kinematic_contact and not target:
            return f"closure {closure.name!r}: a kinematic contact is not fused"
        if o.saturation or (target and model.params.T_sat is not None):
            return "saturation S not fused"
        if o.edge_weighting != "unweighted" and closure.uses_heat:
            return "edge_weighting 'weighted' not fused"
        heat = model.heat
        if _heat_form(heat) not in HEAT_MODES:
            kind = heat.kind if isinstance(heat, HeatSolve) else type(heat).__name__
            return (f"heat {kind!r} not fused (allowed: the heat solves that declare a "
                    f"fused_form: relaxation, explicit, steady)")
        if model.force_geometry_rest and not target:  # T's forces do not use the geometry
            return "geometry 'rest' for the forces not fused"
        return ""
    # -- heat operator state --------------------------------------------------------------
    def _null_heat_group(self, n: int) -> tuple:
        """The heat group of heat mode 4 (no heat): an empty K, zero gains, theta = 0."""
        K = sp.csr_matrix((n, n))
        K.indptr = K.indptr.astype(np.int32)  # the index type of the assembled operators
        K.indices = K.indices.astype(np.int32)
        return kernel.heat_group(HEAT_MODES["none"], 1, 1.0, 1, K, np.zeros(n, dtype=np.int64),
                                 np.zeros(n), self._u, self._theta, self._work, self._T,
                                 self.T0)

    def _heat(self, dt, op=None):
        """(heat group, n_sub) for the operator `op` (default: the current one) and dt (cached
        per operator version, and per dt for explicit sub-steps)."""
        heat = self.model.heat
        if op is None:
            op = heat.operator
        key = (op.version, dt if self.mode == 2 else None)
        if key == self._heat_key:
            return self._heat_group, self._n_sub
        n_sub = 1
        free_f = op.free.astype(np.float64)
        if self.mode in (0, 1):
            diag = op.K.data[op.diag_slot]
            hg = np.where(free_f > 0, self.omega / np.where(diag != 0, diag, 1.0), 0.0)
            if self.mode == 1:
                hg = np.where(free_f > 0, 1.0, 0.0)
        elif self.mode == 2:
            n_sub = heat.substeps_for(dt)
            hg = (dt / n_sub * free_f) / op.capacity
        else:
            hg = free_f.copy()
        if self._active_f is not None:
            hg = hg * self._active_f
        self._heat_group = kernel.heat_group(
            self.mode, self.sweeps, self.omega, n_sub, op.K,
            np.ascontiguousarray(op.diag_slot, dtype=np.int64), np.ascontiguousarray(hg),
            self._u, self._theta, self._work, self._T, self.T0)
        self._n_sub = n_sub
        self._heat_key = key
        return self._heat_group, n_sub

    def rings_per_step(self, dt: float) -> int:
        """Edge rings the heat front can cross in one step of dt: Jacobi sweeps, explicit
        sub-steps; 0 for Gauss-Seidel (sweeps in node order) and steady (a global field)."""
        if self.mode == 0:
            return self.sweeps
        if self.mode == 2:
            return self._heat(dt)[1]
        return 0

    def _unit_response(self, P, version):
        """The steady unit response into the heat group's buffer, once per operator version."""
        if self._u_version != version:
            heat = self.model.heat
            self._u[:] = heat.unit_response(self.model.contact, P)
            self._u_version = heat.version
            self.stats["unit_solves"] += 1


    # -- stepping ----------------------------------------------------------------------------
    def advance(self, force, dt: float, n_steps: int = 1, target=None, target_velocity=None):
        """Advance by `n_steps` steps of length dt (s) under the contact force vector `force`
        (N), or with the contact displacement-controlled at `target` (m) with
        `target_velocity` (m/s), as ``model.advance`` (then n_steps must be 1).
        Returns the contact force vector (applied, or the reaction F_c = m a + gamma V + g_c).
        Raises StabilityError (speed guard, §5) as ``model.step`` would.
        """
        kin = target is not None
        if kin and n_steps != 1:
            raise ParameterError("n_steps: displacement control advances one step per call")
        if self.placed and not kin and n_steps > 1:  # each step places the contact anew
            rows = np.repeat(np.asarray(force, dtype=float).reshape(1, 3), int(n_steps), axis=0)
            self.drive(dt, rows)
            return self.model.state.reaction.copy()
        Fs, qs, tgts, tvs = self._one
        Fs[0] = np.asarray(force, dtype=float).reshape(3)
        if kin:
            tgts[0] = np.asarray(target, dtype=float).reshape(3)
            tvs[0] = np.asarray(target_velocity, dtype=float).reshape(3)
        F = Fs[0]
        self._run(float(dt), int(n_steps), Fs, qs, tgts, tvs, kin, False, None,
                  math.sqrt(float(F @ F)), self._no_guard)
        return self.model.state.reaction.copy()

    def drive(self, dt: float, forces, targets=None, velocities=None, *, speed: bool = False,
              equilibrium=None, guard_every: int = 0) -> int:
        """Advance ``len(forces)`` steps of dt (s), step s under the contact force
        ``forces[s]`` (N, ``(k, 3)``), or (with ``targets``) with the contact
        displacement-controlled at ``targets[s]`` (m, ``(k, 3)``) with ``velocities[s]``
        (m/s); ``forces`` then set the source (Eq. 4-8, the convention F = K_H u of
        ``model.step(probe=...)``).

        speed : log the sum of |V_i| over the stepped nodes after every step (drift, §4 L)
        equilibrium : None, or ``(every, force_tol_abs, motion_tol_abs)``: stop after the first
            step whose number (the model's step count) is a multiple of ``every`` at which
            ``max |F - g| <= force_tol_abs`` (N) and ``max |V| dt <= motion_tol_abs`` (m) on
            the free nodes (§4; ``heatsim.dynamics.integrate.equilibrium_reached``)
        guard_every : run the state checks of the model's ``StabilityGuard.check_state``
            (finite positions, inverted faces, kinetic-energy growth against the guard's
            ``energy_prev``) after every step whose number is a multiple of it (0 = never);
            a failed check stops the batch after that step (``guard_failed``) without raising:
            the caller then calls ``check_state`` (which raises). The guard's ``energy_prev``
            is kept up to date.

        Returns the steps done (fewer than k only at equilibrium, ``reached``, or at a failed
        guard check, ``guard_failed``).
        The per-step log is in ``log_force[:done]`` (the applied force, or the reaction under
        displacement control), ``log_contact[:done]`` (P_c) and ``log_speed[:done]``; it is
        also written for the steps before a StabilityError (speed guard, §5), which is raised
        as by ``advance``.
        """
        forces = np.ascontiguousarray(forces, dtype=float)
        k = forces.shape[0]
        if forces.shape != (k, 3) or k == 0:
            raise ParameterError(f"forces: expected shape (k, 3) with k >= 1; got "
                                 f"{forces.shape}")
        kin = targets is not None
        if kin:
            targets = np.ascontiguousarray(targets, dtype=float)
            velocities = np.ascontiguousarray(velocities, dtype=float)
            if targets.shape != (k, 3) or velocities.shape != (k, 3):
                raise ParameterError(f"targets, velocities: expected shape ({k}, 3); got "
                                     f"{targets.shape}, {velocities.shape}")
        else:
            targets = velocities = forces
        self._grow(k)
        F_mag = np.sqrt(np.vecdot(forces, forces))  # row by row as F @ F in `advance`
        qs = self.model.source.many(forces, F_mag) if self._batch_source else np.zeros(k)
        eq = None
        if equilibrium is not None:
            every, f_tol, v_tol = equilibrium
            eq = (int(every), float(f_tol), float(v_tol))
        guard = self._no_guard
        if guard_every:
            prev = self.model.guard.energy_prev
            self._ek[0] = -1.0 if prev is None else prev
            guard = (int(guard_every), *self._guard_arrays,
                     self.model.guard.energy_floor(float(dt)), self._ek)
        if k == 1:  # one row would be read as "the same row for every step"
            Fs, q1, tgts, tvs = self._one
            Fs[0], q1[0], tgts[0], tvs[0] = forces[0], qs[0], targets[0], velocities[0]
            forces, qs, targets, velocities = Fs, q1, tgts, tvs
            F_mag = float(F_mag[0])
        try:
            done = self._run(float(dt), k, forces, qs, targets, velocities, kin, bool(speed),
                             eq, F_mag, guard)
        finally:
            if guard_every:
                self.model.guard.energy_prev = self._ek[0] if self._ek[0] >= 0.0 else None
        if not kin or self.placed:  # the applied force (T: the force that places the contact)
            self.log_force[:done] = forces[:done]
        return done

    def _grow(self, k: int) -> None:
        if k > self._cap:
            self._cap = cap = max(k, 2 * self._cap, 64)
            self._log = (np.zeros((cap, 3)), np.zeros((cap, 3)), np.zeros(cap))
        self.log_force, self.log_contact, self.log_speed = self._log

    def _run(self, dt, k, Fs, qs, tgts, tvs, kin, want_speed, eq, F_mag, guard) -> int:
        """k steps of the drive rows (Fs, qs, tgts, tvs); returns the steps done."""
        m = self.model
        heat = m.heat
        st = m.state
        c = self._c
        multi = Fs.shape[0] > 1
        per_step_q = not self.heatless and (not self._batch_source
                                            or (not multi and self._source_per_step()))
        f_log, p_log, s_log = self._log
        eq_every, eq_f, eq_v = eq if eq is not None else (0, 0.0, 0.0)
        if not self.heatless and heat.theta is not self._theta:
            self._theta[:] = heat.theta
        self.reached = self.guard_failed = False
        out = self._out
        par = self.parallel
        if par and get_num_threads() != self._threads:
            set_num_threads(self._threads)
        chunks = self._chunks_for(self._threads if par else 1) if self.backend == "numba" \
            else None
        t_S, t_dir = self._no_target
        if self.placed:
            t_S, t_dir = self._target_rows(Fs, F_mag)
            if not kin:  # force control: the contact placed at X_c + S_H F_hat every step
                tgts, tvs = self._placement(t_S, t_dir, dt)
                kin = True
        form = (*self._form, t_S, t_dir, *self._t_flags, self._n0)
        done_total = 0
        while done_total < k:
            P, V = st.P, st.V
            j = done_total if multi else 0
            if self.heatless:
                heat_g, n_sub, area_c = self._null_heat, 1, 0.0
            else:
                heat_g, n_sub, area_c = self._heat_for_call(P, V, dt, out, per_step_q, multi,
                                                            Fs, F_mag, qs, j)
            n = 1 if per_step_q else k - done_total
            drive = (c, Fs, qs, tgts, tvs, kin, dt, area_c, self._mass_c, self._gamma_c, j)
            log = (f_log, p_log, s_log, want_speed, eq_every, st.n_steps, eq_f, eq_v)
            state = (P, V, self._g, st.R, st.v2)
            if self.backend == "numba":
                steps = kernel.whole_steps_par if par else kernel.whole_steps
                steps(n, heat_g, chunks, form, self._nodes, self._tether, state, drive,
                      self._region[0], self._limits, log, guard, self._red, out)
            else:
                kernel.whole_steps_numpy(n, heat_g, self._edges, form, self._nodes,
                                         self._tether, state, drive, self._region, self._limits,
                                         log, guard, out, self._incidence)
            done = int(out[0])
            self._record(done, dt, n_sub, kin, Fs, j, multi)
            done_total += done
            if out[1] == kernel.UNSTABLE:
                m.guard.check_motion(st.n_steps, V, dt, st.v2, None)
                raise StabilityError(f"speed guard tripped at step {st.n_steps} "
                                     f"(docs/MODEL.md §5)", step=st.n_steps, node=int(out[2]))
            if out[3] or out[4]:
                self.reached, self.guard_failed = bool(out[3]), bool(out[4])
                break
        return done_total

    def _heat_for_call(self, P, V, dt, out, per_step_q, multi, Fs, F_mag, qs, j):
        """Before a kernel call: the heat operator refreshed when the motion asks for it, the
        limits of its geometry, this call's source (as model.step) and the steady unit
        response; returns (heat group, sub-steps, contact area)."""
        m = self.model
        heat = m.heat
        geom = m.X if self.rest else P  # closure T: the heat on the rest geometry
        op = heat.operator
        if P is not self._P_seen or out[1] == kernel.REFRESH or op.P_ref is not self._ref_seen:
            # the kernel tracks the motion since the last assembly (flag REFRESH), so
            # the O(N) test of the heat solve runs only when it may trigger
            if heat.refresh(geom):
                self.stats["refreshes"] += 1
                op = heat.operator
            self._P_seen, self._ref_seen = P, op.P_ref
            out[1] = kernel.OK
        if op is not self._limits_op:
            self._limits = kernel.limits_group(
                op.P_ref, math.inf if self.rest else op.refresh_distance2, self.Lmin2)
            self._limits_op = op
        if per_step_q or not multi:  # the source of this call's force (as model.step)
            Fm = float(F_mag[j]) if multi else float(F_mag)
            qs[j] = m.closure.source(Fs[j], Fm, P, V)
        heat_g, n_sub = self._heat(dt, op)
        if self.mode == 3 and self._u_version != op.version:
            self._unit_response(geom, op.version)
        return heat_g, n_sub, op.areas[self._c]

    def _target_rows(self, Fs, F_mag) -> tuple:
        """Closure T's target amplitude S_H = |F| / K_H ``(m,)`` and direction F / |F|
        ``(m, 3)`` (0 for F = 0) per drive row, as ``TargetDisplacement.contact_target``."""
        Fm = np.atleast_1d(np.asarray(F_mag, dtype=float))
        nz = Fm != 0.0
        S = np.where(nz, self.model.source.displacement(Fm), 0.0)
        e = np.zeros_like(Fs)
        e[nz] = Fs[nz] / Fm[nz, None]
        return np.ascontiguousarray(S), np.ascontiguousarray(e)

    def _placement(self, S, e, dt) -> tuple:
        """Closure T's kinematic contact for the target rows (S, e) of `_target_rows`: targets
        X_c + S_H F_hat ``(m, 3)`` and velocities (target - previous position) / dt, the
        previous position being the contact now for the first row and the previous row's
        target after it."""
        tg = self.model.X[self._c] + S[:, None] * e
        prev = np.concatenate([self.model.state.P[self._c][None, :], tg[:-1]])
        return tg, (tg - prev) / dt

    def _source_per_step(self) -> bool:
        """A state-dependent source (self-consistent S) is re-evaluated every step."""
        return not self.model.source.state_free

    def _record(self, done, dt, n_sub, kin, Fs, j, multi) -> None:
        """Write the kernel's results into the model state and the heat solve's stats."""
        m = self.model
        st = m.state
        t = st.time
        for _ in range(done):  # one addition per step, as a loop of single steps
            t += dt
        st.time = t
        st.n_steps += done
        st.T = self._T
        st.g = self._g
        st.imax = int(self._out[2])
        last = (j + done - 1) if multi else 0
        if kin and not self.placed:
            st.reaction = self._log[0][last].copy()
        else:
            st.reaction = Fs[last].copy()
        heat = m.heat
        heat.record_steps(done, n_sub)
        if not self.heatless:
            heat.set_theta(self._theta)
        stats = self.stats
        stats["calls"] += 1
        stats["steps"] += done
