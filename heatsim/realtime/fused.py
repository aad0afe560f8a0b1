"""FusedStepper: the fused whole-step kernel as a stepper of `HeatAnalogyModel` (docs/MODEL.md §2).

One call advances the model by ``n_steps`` steps of the literal loop (§2) without leaving
compiled code (``heatsim._compiled.whole_step``): heat (Eq. 9-12: Jacobi / Gauss-Seidel
relaxation sweeps, explicit sub-steps, or the steady field as ``q_c`` times a cached unit
response), the thermal force (Eq. 17-19) plus the tether of closure A (§4 A), and the Eq. 22
(or symplectic) update with the supports pinned, the speed guard (§5) and the
geometry-refresh test (§5 "re-solve T once any node has moved").

It is one more stepper over the model's `ModelState` (``model.state``), next to the model's
reference stepper, and talks to the heat solve only through its public seam
(``heatsim.heat.base.AssembledHeatSolve``: ``operator``, ``refresh``, ``theta`` /
``set_theta``, ``record_steps``, ``substeps_for``, ``unit_response``). Coverage is declared,
not guessed: the closure's ``fused_form`` ("thermal": L, "tethered": A) and the heat solve's
``fused_form`` ("jacobi", "gauss_seidel", "explicit", "steady"); plus unweighted edge forces,
no saturation and the current geometry for the forces. `FusedStepper.unsupported(model)` says
why not.

Why it is fast (docs/PERFORMANCE.md): no allocation per step, every index array precomputed at
construction, the thermal force in one pass over the edges, heat written straight into T,
one dispatch per batch of steps instead of ~15 numpy calls and ~10 temporary arrays per step.

The steady shortcut is exact algebra, not an approximation: only q_c is non-zero (Eq. 4), so
``K_II theta = q_c A_c e_c`` has the solution ``theta = q_c u`` with ``u = K_II^{-1} A_c e_c``;
``u`` is solved once per geometry version and each step costs one scaling.

The compiled kernel has a numpy twin (``backend="numpy"``) giving the same state within
1e-12 relative (tests/heatsim/realtime/test_fused.py).
"""

from __future__ import annotations

import math

import numpy as np

from heatsim._compiled import whole_step as kernel
from heatsim._compiled.guards import inverted_face
from heatsim.errors import ParameterError, StabilityError
from heatsim.heat.base import HeatSolve

__all__ = ["FusedStepper", "inverted_face", "HEAT_MODES", "CLOSURE_FORMS", "HAVE_NUMBA"]

HAVE_NUMBA = kernel.HAVE_NUMBA
#: heat phase of the kernel by the heat solve's ``fused_form``
HEAT_MODES = kernel.HEAT_MODES
#: force form of the kernel by the closure's ``fused_form``: the tether on or off
CLOSURE_FORMS = {"thermal": False, "tethered": True}


def _heat_form(heat) -> str | None:
    return heat.fused_form if isinstance(heat, HeatSolve) else None


class FusedStepper:
    """Advance a `HeatAnalogyModel` in place with the fused kernel (same state as
    ``model.step`` within 1e-12 relative; tests/heatsim/realtime/test_fused.py).

    Parameters
    ----------
    model : HeatAnalogyModel whose closure and heat solve declare a ``fused_form``
    backend : "numba" (compiled, default) | "numpy" (vectorised twin, the reference)

    The model's state (P, V, T, g, R, v2, reaction, time, n_steps) and its heat solve's field
    and ``stats`` are updated as ``model.step`` would; extra counters are in ``self.stats``
    (``refreshes``: re-assemblies of the heat operator, ``unit_solves``: steady unit-response
    solves, ``calls``, ``steps``).
    """

    def __init__(self, model, backend: str = "numba"):
        why = self.unsupported(model)
        if why:
            raise ParameterError(f"FusedStepper: {why}")
        if backend not in ("numba", "numpy"):
            raise ParameterError(f"backend: allowed values ['numba', 'numpy']; got {backend!r}")
        self.backend = backend if HAVE_NUMBA else "numpy"
        self.model = m = model
        heat = m.heat
        self.mode = HEAT_MODES[heat.fused_form]
        relaxation = self.mode in (HEAT_MODES["jacobi"], HEAT_MODES["gauss_seidel"])
        self.sweeps = int(heat.sweeps) if relaxation else 1
        self.omega = float(heat.omega) if relaxation else 1.0
        kern = m.kernel
        n, n_e = m.n, len(kern.edges)
        literal = kern.anisotropy == "literal"
        k = np.asarray(kern.k, float)
        self._edges = kernel.edges_group(
            kern.edges, np.zeros(n_e) if literal else np.broadcast_to(k, (n_e,)),
            np.broadcast_to(k, (n,)) if literal else np.zeros(n), literal)
        self.tether = CLOSURE_FORMS[m.closure.fused_form]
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
        self._out = np.zeros(3, dtype=np.int64)
        self._u = np.zeros(n)
        self._u_version = -1
        self._heat_key = None
        self._heat_group = None
        self._limits_op = self._limits = None
        self._source_per_step = m.options.source == "self_consistent"
        self._zero3 = np.zeros(3)
        self.stats = dict(calls=0, steps=0, refreshes=0, unit_solves=0)
        self._P_seen = self._ref_seen = None
        self._all = (np.arange(n, dtype=np.int64), np.arange(n_e, dtype=np.int64))
        self._incidence = m.mesh.incidence if self.backend == "numpy" else None
        self.set_region(None)

    def set_region(self, active) -> None:
        """Step only the nodes of the boolean mask `active` (n,) (None: all nodes).

        Every other node is frozen at rest: T = T0 (Dirichlet) and pinned, like a support;
        the ring of frozen nodes next to the region (the ghost ring) is stepped as pinned so
        that its force g (from the edges into the region) is available to the caller.
        Edges with an active end are evaluated, so an active node sees all of its edges.
        """
        if active is None:
            self.region = None
            self._region, pinned, self._active_f = self._all, self.pinned, None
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
        self._heat_key = None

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
        if o.saturation:
            return "saturation S not fused"
        if o.edge_weighting != "unweighted":
            return "edge_weighting 'weighted' not fused"
        heat = model.heat
        if _heat_form(heat) not in HEAT_MODES:
            kind = heat.kind if isinstance(heat, HeatSolve) else type(heat).__name__
            return (f"heat {kind!r} not fused (allowed: the heat solves that declare a "
                    f"fused_form: relaxation, explicit, steady)")
        if model.force_geometry_rest:
            return "geometry 'rest' for the forces not fused"
        return ""

    # -- heat operator state --------------------------------------------------------------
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
        m = self.model
        heat = m.heat
        st = m.state
        F = np.ascontiguousarray(force, dtype=float).reshape(3)
        kin = target is not None
        if kin and n_steps != 1:
            raise ParameterError("n_steps: displacement control advances one step per call")
        n_steps = int(n_steps)
        dt = float(dt)
        F_mag = math.sqrt(float(F @ F))
        c = m.contact
        # a state-dependent source (self-consistent S) is re-evaluated every step
        per_call = 1 if self._source_per_step else n_steps
        tgt = self._zero3 if not kin else np.ascontiguousarray(target, dtype=float)
        tv = self._zero3 if not kin else np.ascontiguousarray(target_velocity, dtype=float)
        if heat.theta is not self._theta:
            self._theta[:] = heat.theta
        done_total = 0
        out = self._out
        while done_total < n_steps:
            P, V = st.P, st.V
            op = heat.operator
            if P is not self._P_seen or out[1] == kernel.REFRESH or op.P_ref is not self._ref_seen:
                # the kernel tracks the motion since the last assembly (flag REFRESH), so
                # the O(N) test of the heat solve runs only when it may trigger
                if heat.refresh(P):
                    self.stats["refreshes"] += 1
                    op = heat.operator
                self._P_seen, self._ref_seen = P, op.P_ref
                out[1] = kernel.OK
            if op is not self._limits_op:
                self._limits = kernel.limits_group(op.P_ref, op.refresh_distance2, self.Lmin2)
                self._limits_op = op
            q = m.closure.source(F, F_mag, P, V)
            heat_g, n_sub = self._heat(dt, op)
            if self.mode == 3 and self._u_version != op.version:
                self._unit_response(P, op.version)
            Vc_old = V[c].copy() if kin else None
            k = min(per_call, n_steps - done_total)
            state = (P, V, self._g, st.R, st.v2)
            contact = (c, F, kin, tgt, tv, dt, q, q * op.areas[c])  # see kernel's docstring
            if self.backend == "numba":
                kernel.whole_steps(k, heat_g, self._edges, self._nodes, self._tether, state,
                                   contact, self._region, self._limits, out)
            else:
                kernel.whole_steps_numpy(k, heat_g, self._edges, self._nodes, self._tether,
                                         state, contact, self._region, self._limits, out,
                                         self._incidence)
            done = int(out[0])
            done_total += done
            self._record(done, dt, n_sub, kin, Vc_old, F)
            if out[1] == kernel.UNSTABLE:
                m.guard.check_motion(st.n_steps, V, dt, st.v2, None)
                raise StabilityError(f"speed guard tripped at step {st.n_steps} "
                                     f"(docs/MODEL.md §5)", step=st.n_steps, node=int(out[2]))
        return st.reaction.copy()

    def _record(self, done, dt, n_sub, kin, Vc_old, F) -> None:
        """Write the kernel's results into the model state and the heat solve's stats."""
        m = self.model
        st = m.state
        st.time += done * dt
        st.n_steps += done
        st.T = self._T
        st.g = self._g
        st.imax = int(self._out[2])
        if kin:
            c = m.contact
            V = st.V
            st.reaction = (m.masses[c] * (V[c] - Vc_old) / dt + m.damping[c] * V[c]
                           + self._g[c])
        else:
            st.reaction = F
        heat = m.heat
        heat.record_steps(done, n_sub)
        heat.set_theta(self._theta)
        stats = self.stats
        stats["calls"] += 1
        stats["steps"] += done
