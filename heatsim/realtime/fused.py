"""Fused whole-step kernels for real-time stepping of `HeatAnalogyModel` (MODEL_SPEC §2 loop).

One call advances the model by ``n_steps`` steps of the literal loop (§2) without leaving
compiled code: heat (Eq. 9-12: Jacobi / Gauss-Seidel relaxation sweeps, explicit sub-steps, or
the steady field as ``q_c`` times a cached unit response), the thermal force (Eq. 17-19) plus
the tether of closure A (§4 A), and the Eq. 22 (or symplectic) update with the supports pinned,
the speed guard (§5) and the geometry-refresh test (§5 "re-solve T once any node has moved").

Why it is fast (docs/PERFORMANCE.md): no allocation per step, every index array precomputed at
construction, the thermal force in one pass over the edges (no edge-force array, no incidence
product), heat written straight into T, one dispatch per batch of steps instead of ~15 numpy
calls and ~10 temporary arrays per step.

The steady shortcut is exact algebra, not an approximation: only q_c is non-zero (Eq. 4), so
``K_II theta = q_c A_c e_c`` has the solution ``theta = q_c u`` with ``u = K_II^{-1} A_c e_c``;
``u`` is solved once per geometry version (one factorisation, reused until the heat solve
re-assembles) and each step costs one scaling.

Each compiled kernel has a numpy twin (``backend="numpy"``) giving the same state within
1e-12 relative (tests/heatsim/realtime/test_fused.py). Supported: closures L and A, heat "relaxation"
(jacobi, gauss_seidel), "explicit", "steady"; anisotropy conservative / literal; unweighted
edge forces; no saturation; both integrators. `FusedStepper.supports(model)` says why not.
"""

from __future__ import annotations

import math

import numpy as np

from heatsim.dynamics.integrate import forward_euler_step, symplectic_euler_step
from heatsim.errors import ParameterError, StabilityError

try:  # numba is a declared dependency; the numpy path is the reference
    from numba import njit
except ImportError:  # pragma: no cover
    njit = None

__all__ = ["FusedStepper", "inverted_face", "HEAT_MODES", "HAVE_NUMBA"]

HAVE_NUMBA = njit is not None
#: heat modes of the fused kernel
HEAT_MODES = {"jacobi": 0, "gauss_seidel": 1, "explicit": 2, "steady": 3}

# flags returned in out[1]
_OK, _UNSTABLE, _REFRESH = 0, 1, 2


def _jit(f):
    return f if njit is None else njit(cache=True, nogil=True, fastmath=False)(f)


# ------------------------------------------------------------------------ compiled kernel
def _steps_py(n_steps, mode, sweeps, omega, Kp, Ki, Kd, diag_slot, hg, c, Qc, n_sub, u, qc,
              theta, work, T, T0, nodes, elist,
              ei, ej, ke, literal, kv,
              P, V, X, g, kappa, tether, inv_m, gamma, dt, pinned, F, symplectic,
              kin, target, target_vel, R, v2, P_ref, tol2, Lmin2, out):
    """`n_steps` steps of the §2 loop in place on the nodes `nodes` and the edges `elist`
    (all of them, or an active region with its frozen ghost ring: hg = 0, pinned);
    out = [steps done, flag, fastest node]."""
    nn = nodes.shape[0]
    # every node and every edge (nodes, elist are sorted: then nodes[i] = i, elist[e] = e):
    # skip the indirection (LLVM unswitches the loops on this flag)
    full = nn == P.shape[0] and elist.shape[0] == ei.shape[0]
    done = 0
    flag = 0
    imax = 0
    for _s in range(n_steps):
        # ---- heat (Eq. 9-12) on theta = T - T0, supports hold 0 (hg = 0 there)
        if mode == 0 or mode == 2:
            # Jacobi x += omega/K_ii (b - K x), or explicit x += h/C (Q - K x); ping-pong
            n_it = sweeps if mode == 0 else n_sub
            src = theta
            dst = work
            for _w in range(n_it):
                for ii in range(nn):
                    i = ii if full else nodes[ii]
                    if hg[i] == 0.0:
                        dst[i] = src[i]
                        continue
                    b = Qc if i == c else 0.0
                    if mode == 0:
                        s = 0.0
                        for p in range(Kp[i], Kp[i + 1]):
                            s += Kd[p] * src[Ki[p]]
                        dst[i] = src[i] + hg[i] * (b - s)
                    else:
                        r = b
                        for p in range(Kp[i], Kp[i + 1]):
                            r -= Kd[p] * src[Ki[p]]
                        dst[i] = src[i] + hg[i] * r
                src, dst = dst, src
            if n_it % 2 == 1:  # the result is in work
                for ii in range(nn):
                    i = ii if full else nodes[ii]
                    theta[i] = work[i]
                    T[i] = T0 + work[i]
            else:
                for ii in range(nn):
                    i = ii if full else nodes[ii]
                    T[i] = T0 + theta[i]
        elif mode == 1:  # Gauss-Seidel / SOR in place, mesh order
            for _w in range(sweeps):
                for ii in range(nn):
                    i = ii if full else nodes[ii]
                    if hg[i] == 0.0:
                        continue
                    acc = Qc if i == c else 0.0
                    for p in range(Kp[i], Kp[i + 1]):
                        j = Ki[p]
                        if j != i:
                            acc -= Kd[p] * theta[j]
                    theta[i] = (1.0 - omega) * theta[i] + omega * acc / Kd[diag_slot[i]]
            for ii in range(nn):
                i = ii if full else nodes[ii]
                T[i] = T0 + theta[i]
        else:  # steady: theta = q_c u
            for ii in range(nn):
                i = ii if full else nodes[ii]
                theta[i] = qc * u[i]
                T[i] = T0 + theta[i]
        # ---- thermal force g^th (Eq. 17-19): one pass over the edges, f_e added to both
        # ends (F2), in edge order (the order of the incidence product of the numpy path)
        for ii in range(nn):
            i = ii if full else nodes[ii]
            g[i, 0] = 0.0
            g[i, 1] = 0.0
            g[i, 2] = 0.0
        for ee in range(elist.shape[0]):
            e = ee if full else elist[ee]
            a = ei[e]
            bb = ej[e]
            d0 = P[bb, 0] - P[a, 0]
            d1 = P[bb, 1] - P[a, 1]
            d2 = P[bb, 2] - P[a, 2]
            L2 = d0 * d0 + d1 * d1 + d2 * d2
            if literal:
                cc = (kv[a] * T[a] - kv[bb] * T[bb]) / L2
            else:
                cc = (T[a] - T[bb]) * ke[e] / L2
            f0 = cc * d0
            f1 = cc * d1
            f2 = cc * d2
            g[a, 0] += f0
            g[a, 1] += f1
            g[a, 2] += f2
            g[bb, 0] += f0
            g[bb, 1] += f1
            g[bb, 2] += f2
        # ---- tether (§4 A) and Eq. 22 / symplectic update, supports pinned; speed and
        # geometry-refresh tests
        vmax = -1.0
        imax = 0
        dmax = 0.0
        bad = False
        for ii in range(nn):
            i = ii if full else nodes[ii]
            p0 = P[i, 0]
            p1 = P[i, 1]
            p2 = P[i, 2]
            g0 = g[i, 0]
            g1 = g[i, 1]
            g2 = g[i, 2]
            if tether:
                k = kappa[i]
                g0 += k * (p0 - X[i, 0])
                g1 += k * (p1 - X[i, 1])
                g2 += k * (p2 - X[i, 2])
                g[i, 0] = g0
                g[i, 1] = g1
                g[i, 2] = g2
            r0 = -g0
            r1 = -g1
            r2 = -g2
            if pinned[i]:
                P[i, 0] = X[i, 0]
                P[i, 1] = X[i, 1]
                P[i, 2] = X[i, 2]
                V[i, 0] = 0.0
                V[i, 1] = 0.0
                V[i, 2] = 0.0
                R[i, 0] = r0
                R[i, 1] = r1
                R[i, 2] = r2
                v2[i] = 0.0
                continue
            if i == c and not kin:
                r0 += F[0]
                r1 += F[1]
                r2 += F[2]
            R[i, 0] = r0
            R[i, 1] = r1
            R[i, 2] = r2
            gm = gamma[i]
            im = inv_m[i]
            v0 = V[i, 0]
            v1 = V[i, 1]
            w2 = V[i, 2]
            a0 = (r0 - gm * v0) * im
            a1 = (r1 - gm * v1) * im
            a2 = (r2 - gm * w2) * im
            if symplectic:
                v0 += dt * a0
                v1 += dt * a1
                w2 += dt * a2
                p0 += dt * v0
                p1 += dt * v1
                p2 += dt * w2
            else:
                p0 += dt * v0
                p1 += dt * v1
                p2 += dt * w2
                v0 += dt * a0
                v1 += dt * a1
                w2 += dt * a2
            P[i, 0] = p0
            P[i, 1] = p1
            P[i, 2] = p2
            V[i, 0] = v0
            V[i, 1] = v1
            V[i, 2] = w2
            s = v0 * v0 + v1 * v1 + w2 * w2
            v2[i] = s
            if not s == s:
                bad = True
            elif s > vmax:
                vmax = s
                imax = i
            e0 = p0 - P_ref[i, 0]
            e1 = p1 - P_ref[i, 1]
            e2 = p2 - P_ref[i, 2]
            dd = e0 * e0 + e1 * e1 + e2 * e2
            if dd > dmax:
                dmax = dd
        if kin and not pinned[c]:  # displacement-controlled contact (model._advance)
            for d in range(3):
                P[c, d] = target[d]
                V[c, d] = target_vel[d]
                R[c, d] = 0.0
            s = target_vel[0] ** 2 + target_vel[1] ** 2 + target_vel[2] ** 2
            v2[c] = s
            if s > v2[imax]:
                imax = c
                vmax = s
            e0 = P[c, 0] - P_ref[c, 0]
            e1 = P[c, 1] - P_ref[c, 1]
            e2 = P[c, 2] - P_ref[c, 2]
            dmax = max(dmax, e0 * e0 + e1 * e1 + e2 * e2)
        done += 1
        if bad or vmax * dt * dt > Lmin2:
            flag = 1
            break
        if dmax > tol2:
            flag = 2
            break
    out[0] = done
    out[1] = flag
    out[2] = imax


_steps_numba = _jit(_steps_py)


def _steps_numpy(n_steps, mode, sweeps, omega, K, Kd_diag, hg, c, Qc, n_sub, u, qc,
                 theta, T, T0, inc_rows, adj_k_edge, edges, literal, kv, P, V, X, g, kappa,
                 tether, inv_m, gamma, dt, pinned, F, symplectic, kin, target, target_vel,
                 R, v2, P_ref, tol2, Lmin2, out, incidence):
    """Numpy twin of `_steps_py` (vectorised; the reference)."""
    free = hg != 0.0
    b = np.zeros_like(theta)
    b[c] = Qc
    done, flag, imax = 0, 0, 0
    ei, ej = edges[:, 0], edges[:, 1]
    acc = np.empty_like(V)
    for _s in range(n_steps):
        if mode == 0:
            for _w in range(sweeps):
                theta += hg * (b - K @ theta)
        elif mode == 1:
            import scipy.sparse as sp
            from scipy.sparse.linalg import spsolve_triangular
            f = np.flatnonzero(free)
            A = K[f][:, f]
            d = Kd_diag[f]
            Lw = sp.csr_matrix(sp.tril(A, k=-1) + sp.diags_array(d / omega))
            U = sp.triu(A, k=1, format="csr")
            x = theta[f]
            for _w in range(sweeps):
                x = spsolve_triangular(Lw, b[f] - U @ x - (1.0 - 1.0 / omega) * d * x,
                                       lower=True)
            theta[f] = x
        elif mode == 2:
            for _w in range(n_sub):
                theta += hg * (b - K @ theta)
        else:
            np.multiply(qc, u, out=theta)
        np.add(T0, theta, out=T)
        dvec = P[ej] - P[ei]
        L2 = np.einsum("ij,ij->i", dvec, dvec)
        if literal:
            cc = (kv[ei] * T[ei] - kv[ej] * T[ej]) / L2
        else:
            cc = (T[ei] - T[ej]) * adj_k_edge / L2
        g[:] = incidence @ (cc[:, None] * dvec)
        if tether:
            g += kappa[:, None] * (P - X)
        np.negative(g, out=R)
        if not kin:
            R[c] += F
        update = symplectic_euler_step if symplectic else forward_euler_step
        update(P, V, R, inv_m[:, None], gamma[:, None], dt, acc)
        P[pinned] = X[pinned]
        V[pinned] = 0.0
        if kin:
            P[c] = target
            V[c] = target_vel
            R[c] = 0.0
        np.einsum("ij,ij->i", V, V, out=v2)
        done += 1
        if np.isnan(v2).any():
            flag = 1
            break
        imax = int(np.argmax(v2))
        if v2[imax] * dt * dt > Lmin2:
            flag = 1
            break
        dP = P - P_ref
        if float(np.einsum("ij,ij->i", dP, dP).max()) > tol2:
            flag = 2
            break
    out[0], out[1], out[2] = done, flag, imax


# ------------------------------------------------------------------------ inversion guard
def _inverted_face_py(P, faces, n0):
    """First face with n_t . n_t0 < 0 (§6), or -1."""
    for f in range(faces.shape[0]):
        a = faces[f, 0]
        b = faces[f, 1]
        cc = faces[f, 2]
        ux = P[b, 0] - P[a, 0]
        uy = P[b, 1] - P[a, 1]
        uz = P[b, 2] - P[a, 2]
        vx = P[cc, 0] - P[a, 0]
        vy = P[cc, 1] - P[a, 1]
        vz = P[cc, 2] - P[a, 2]
        nx = uy * vz - uz * vy
        ny = uz * vx - ux * vz
        nz = ux * vy - uy * vx
        if nx * n0[f, 0] + ny * n0[f, 1] + nz * n0[f, 2] < 0.0:
            return f
    return -1


_inverted_face_numba = _jit(_inverted_face_py)


def inverted_face(P, faces, n0, backend="numba") -> int:
    """Index of the first inverted face (n_t . n_t0 < 0, MODEL_SPEC §6) or -1; one pass.

    P (n, 3); faces (m, 3) int64; n0 (m, 3) rest face normals (unnormalised).
    """
    if backend == "numba" and HAVE_NUMBA:
        return int(_inverted_face_numba(P, faces, n0))
    f = faces
    n = np.cross(P[f[:, 1]] - P[f[:, 0]], P[f[:, 2]] - P[f[:, 0]])
    bad = np.flatnonzero(np.einsum("ij,ij->i", n, n0) < 0)
    return int(bad[0]) if bad.size else -1


# ------------------------------------------------------------------------ the stepper
class FusedStepper:
    """Advance a `HeatAnalogyModel` in place with the fused kernel (same state as
    ``model.step`` within 1e-12 relative; tests/heatsim/realtime/test_fused.py).

    Parameters
    ----------
    model : HeatAnalogyModel with closure L or A and heat relaxation / explicit / steady
    backend : "numba" (compiled, default) | "numpy" (vectorised twin, the reference)

    The model's arrays (P, V, T, g, R, reaction, time, n_steps) and its heat solve's field and
    ``stats`` are updated as ``model.step`` would; extra counters are in ``self.stats``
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
        o = m.options
        self.mode = HEAT_MODES["steady" if m.heat_kind == "steady" else
                               "explicit" if m.heat_kind == "explicit" else heat.method]
        self.sweeps = int(getattr(heat, "sweeps", 1))
        self.omega = float(getattr(heat, "omega", 1.0))
        kern = m.kernel
        self.ei = np.ascontiguousarray(kern.edges[:, 0], dtype=np.int64)
        self.ej = np.ascontiguousarray(kern.edges[:, 1], dtype=np.int64)
        self.literal = kern.anisotropy == "literal"
        n = m.n
        if self.literal:
            self.kv = np.ascontiguousarray(np.broadcast_to(np.asarray(kern.k, float), (n,)))
            self.k_edge = np.zeros(len(kern.edges))
        else:
            k_e = np.ascontiguousarray(np.broadcast_to(np.asarray(kern.k, float),
                                                       (len(kern.edges),)))
            self.kv = np.zeros(n)
            self.k_edge = k_e
        self.tether = o.closure == "A"
        self.kappa = np.ascontiguousarray(m.kappa, dtype=float)
        self.pinned = np.ascontiguousarray(~m.free)
        self.symplectic = o.integrator == "symplectic_euler"
        self.T0 = float(m.params.T0)
        self.Lmin2 = float(m.L_min) ** 2
        self._theta = np.zeros(n)
        self._work = np.zeros(n)
        self._T = np.full(n, self.T0)
        self._g = np.zeros((n, 3))
        self._out = np.zeros(3, dtype=np.int64)
        self._u = np.zeros(n)
        self._u_version = -1
        self._hg_key = None
        self._hg = np.zeros(n)
        self._zero3 = np.zeros(3)
        self.stats = dict(calls=0, steps=0, refreshes=0, unit_solves=0)
        self._P_seen = self._ref_seen = None
        self._all_nodes = np.arange(n, dtype=np.int64)
        self._all_edges = np.arange(len(kern.edges), dtype=np.int64)
        self.region = None
        self._nodes, self._elist, self._pinned_eff, self._active_f = (
            self._all_nodes, self._all_edges, self.pinned, None)
        if self.backend == "numpy":
            self._edges = np.ascontiguousarray(kern.edges)
            self._inc = m.mesh.incidence

    def set_region(self, active) -> None:
        """Step only the nodes of the boolean mask `active` (n,) (None: all nodes).

        Every other node is frozen at rest: T = T0 (Dirichlet) and pinned, like a support;
        the ring of frozen nodes next to the region (the ghost ring) is stepped as pinned so
        that its force g (from the edges into the region) is available to the caller.
        Edges with an active end are evaluated, so an active node sees all of its edges.
        """
        if active is None:
            self.region = None
            self._nodes, self._elist, self._pinned_eff, self._active_f = (
                self._all_nodes, self._all_edges, self.pinned, None)
            self._hg_key = None
            return
        a = np.asarray(active, dtype=bool)
        if a.shape != (self.model.n,):
            raise ParameterError(f"active: expected shape ({self.model.n},); got {a.shape}")
        ea = a[self.ei] | a[self.ej]
        ext = a.copy()
        ext[self.ei[ea]] = True
        ext[self.ej[ea]] = True
        self.region = a
        self._nodes = np.flatnonzero(ext).astype(np.int64)
        self._elist = np.flatnonzero(ea).astype(np.int64)
        self._pinned_eff = np.ascontiguousarray(self.pinned | ~a)
        self._active_f = a.astype(float)
        self._hg_key = None

    @property
    def ghost(self) -> np.ndarray:
        """Frozen nodes stepped as pinned next to the region (empty without a region)."""
        if self.region is None:
            return np.zeros(0, dtype=np.int64)
        return self._nodes[~self.region[self._nodes]]

    @staticmethod
    def unsupported(model) -> str:
        """Empty string when the fused kernel covers this model, else the reason."""
        o = model.options
        if o.closure not in ("L", "A"):
            return f"closure {o.closure!r} not fused (allowed: ['L', 'A'])"
        if o.saturation:
            return "saturation S not fused"
        if o.edge_weighting != "unweighted":
            return "edge_weighting 'weighted' not fused"
        if model.heat_kind not in ("relaxation", "explicit", "steady"):
            return f"heat {model.heat_kind!r} not fused (allowed: relaxation, explicit, steady)"
        if model.force_geometry_rest:
            return "geometry 'rest' for the forces not fused"
        h = model.heat
        for attr in ("_K", "_free_f", "_area", "_C", "_version", "_update_geometry"):
            if not hasattr(h, attr):
                return f"heat solve {type(h).__name__} lacks {attr}"
        return ""

    # -- heat operator state --------------------------------------------------------------
    def _refresh(self, P) -> None:
        heat = self.model.heat
        if heat._update_geometry(P):
            self.stats["refreshes"] += 1

    def _heat_arrays(self, dt):
        """(hg, n_sub) for the current operator version and dt."""
        heat = self.model.heat
        key = (heat._version, dt if self.mode == 2 else None)
        if key == self._hg_key:
            return self._hg, self._n_sub
        n_sub = 1
        if self.mode in (0, 1):
            diag = heat._K.data[heat._asm.diag_slot]
            hg = np.where(heat._free_f > 0, self.omega / np.where(diag != 0, diag, 1.0), 0.0)
            if self.mode == 1:
                hg = np.where(heat._free_f > 0, 1.0, 0.0)
        elif self.mode == 2:
            bound = heat.explicit_bound()
            h_max = heat.safety * bound
            if dt > h_max * (1.0 + 1e-12):
                if heat.on_large_dt == "raise":
                    heat.advance(self.model.P, 0.0, dt)  # raises TimeStepError with the node
                if heat.on_large_dt == "substep":
                    n_sub = math.ceil(dt / h_max)
            hg = (dt / n_sub * heat._free_f) / heat._C
        else:
            hg = heat._free_f.copy()
        if self._active_f is not None:
            hg = hg * self._active_f
        self._hg = np.ascontiguousarray(hg)
        self._n_sub = n_sub
        self._hg_key = key
        return self._hg, n_sub

    def _unit_response(self, P):
        heat = self.model.heat
        if self._u_version != heat._version:
            qv = np.zeros(self.model.n)
            qv[self.model.contact] = 1.0
            saved = heat._theta
            self._u = np.ascontiguousarray(heat.advance(P, qv, 1.0) - heat.T0)
            heat.stats["steps"] -= 1
            heat._theta = saved
            self._u_version = heat._version
            self.stats["unit_solves"] += 1
        return self._u

    # -- stepping ----------------------------------------------------------------------------
    def advance(self, force, dt: float, n_steps: int = 1, target=None, target_velocity=None):
        """Advance by `n_steps` steps of length dt (s) under the contact force vector `force`
        (N), or with the contact displacement-controlled at `target` (m) with
        `target_velocity` (m/s), as ``model._advance`` (then n_steps must be 1).
        Returns the contact force vector (applied, or the reaction F_c = m a + gamma V + g_c).
        Raises StabilityError (speed guard, §5) as ``model.step`` would.
        """
        m = self.model
        heat = m.heat
        F = np.ascontiguousarray(force, dtype=float).reshape(3)
        kin = target is not None
        if kin and n_steps != 1:
            raise ParameterError("n_steps: displacement control advances one step per call")
        n_steps = int(n_steps)
        dt = float(dt)
        F_mag = math.sqrt(float(F @ F))
        c = m.contact
        steady = self.mode == 3
        per_call = 1 if m.options.source == "self_consistent" else n_steps
        tgt = self._zero3 if not kin else np.ascontiguousarray(target, dtype=float)
        tv = self._zero3 if not kin else np.ascontiguousarray(target_velocity, dtype=float)
        if heat._theta is not self._theta:
            self._theta[:] = heat._theta
        done_total = 0
        out = self._out
        while done_total < n_steps:
            P, V = m.P, m.V
            if P is not self._P_seen or out[1] == _REFRESH or heat._P_ref is not self._ref_seen:
                # the kernel tracks the motion since the last assembly (flag _REFRESH), so
                # the O(N) test of the heat solve runs only when it may trigger
                self._refresh(P)
                self._P_seen, self._ref_seen = P, heat._P_ref
                out[1] = _OK
            q = m.closure.source(F, F_mag, P, V)
            hg, n_sub = self._heat_arrays(dt)
            u = self._unit_response(P) if steady else self._u
            Qc = q * heat._area[c]
            tol2 = (math.inf if heat.geometry == "rest"
                    else (heat.refresh_tol * heat._lbar) ** 2)
            Vc_old = V[c].copy() if kin else None
            k = min(per_call, n_steps - done_total)
            K = heat._K
            if self.backend == "numba":
                _steps_numba(k, self.mode, self.sweeps, self.omega, K.indptr, K.indices, K.data,
                             heat._asm.diag_slot, hg, c, Qc, n_sub, u, q, self._theta,
                             self._work, self._T, self.T0, self._nodes, self._elist, self.ei,
                             self.ej, self.k_edge, self.literal, self.kv, P, V, m.X, self._g,
                             self.kappa, self.tether, m._inv_m1, m.damping, dt,
                             self._pinned_eff, F, self.symplectic, kin,
                             tgt, tv, m.R, m._v2, heat._P_ref, tol2, self.Lmin2, out)
            else:
                _steps_numpy(k, self.mode, self.sweeps, self.omega, K,
                             K.data[heat._asm.diag_slot], hg, c, Qc, n_sub, u, q, self._theta,
                             self._T, self.T0, None, self.k_edge, self._edges, self.literal,
                             self.kv, P, V, m.X, self._g, self.kappa, self.tether, m._inv_m1,
                             m.damping, dt, self._pinned_eff, F, self.symplectic, kin, tgt, tv,
                             m.R, m._v2, heat._P_ref, tol2, self.Lmin2, out, self._inc)
            done = int(out[0])
            done_total += done
            m.time += done * dt
            m.n_steps += done
            st = heat.stats
            st["steps"] += done
            if self.mode in (0, 1):
                st["sweeps"] += done * self.sweeps
            elif self.mode == 2:
                st["substeps"] += done * n_sub
            else:
                st["reuses"] += done
            m.T = self._T
            m.g = self._g
            heat._theta = self._theta
            m._imax = int(out[2])
            if kin:
                m.reaction = (m.masses[c] * (V[c] - Vc_old) / dt + m.damping[c] * V[c]
                              + self._g[c])
            else:
                m.reaction = F
            self.stats["calls"] += 1
            self.stats["steps"] += done
            if out[1] == _UNSTABLE:
                m.guard.check_motion(m.n_steps, V, dt, m._v2, None)
                raise StabilityError(f"speed guard tripped at step {m.n_steps} "
                                     f"(MODEL_SPEC §5)", step=m.n_steps, node=int(out[2]))
        return m.reaction.copy()
