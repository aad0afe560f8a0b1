"""The fused whole step of the literal loop (docs/MODEL.md §2), compiled and in numpy.

One call of ``whole_steps`` advances ``n_steps`` steps without leaving compiled code, each
step in three phases over the stepped nodes (all of them, or an active region with its frozen
ghost ring, see ``heatsim.realtime.active_region``):

1. heat (Eq. 9-12) on ``theta = T - T0`` (supports hold 0: their gain is 0): Jacobi
   ``x += omega/K_ii (b - K x)``, Gauss-Seidel / SOR in place in node order, explicit
   sub-steps ``x += h/C (Q - K x)``, or the steady field ``theta = q_c u`` (unit response u);
2. the thermal force (Eq. 17-19) by ``heatsim._compiled.forces.edge_force`` over the edges,
   f_e added to both ends (F2), plus the tether ``kappa (P - X)`` of closure A (§4 A);
3. the Eq. 22 / symplectic update with the supports pinned, the displacement-controlled
   contact (when kinematic), the speed guard ``|V| dt <= L_min`` (§5) and the geometry
   refresh test ``max |P - P_ref| > refresh_tol * Lbar`` (§5).

The call stops early on the speed guard (flag 1) or when the heat operator must be
re-assembled (flag 2); ``out = [steps done, flag, fastest node]``.

Argument groups (plain tuples; ``heat_group``, ``edges_group`` and ``limits_group`` below type
the ones ``heatsim.realtime.fused.FusedStepper`` caches, the others it builds per call):

* ``heat = (mode, sweeps, omega, n_sub, indptr, indices, data, diag_slot, gain, unit, theta,
  work, T, T0)``: mode 0 Jacobi, 1 Gauss-Seidel, 2 explicit, 3 steady; K ``(n, n)`` CSR
  arrays (W/K); ``diag_slot`` ``(n,)`` positions of K_ii; ``gain`` ``(n,)`` per-node factor
  (omega/K_ii, 1, h/C or 1 on free stepped nodes, 0 elsewhere); ``unit`` ``(n,)`` steady unit
  response; ``theta``, ``work`` ``(n,)`` field and ping-pong buffer; T ``(n,)`` output (K);
* ``edges = (i, j, k_edge, k_node, literal)``: edge ends, conductivity per edge
  (conservative) or per node (literal, Eq. 15);
* ``nodes = (X, inv_m, gamma, pinned, symplectic)`` and ``state = (P, V, g, R, v2)`` as in
  ``heatsim._compiled.steps``;
* ``tether = (on, kappa)``: closure A's ``kappa`` ``(n,)`` (N/m);
* ``contact = (c, F, kinematic, target, target_velocity, dt, q_c, Q_c)``: the loaded node, its
  force (N) or its prescribed position (m) and velocity (m/s), the step (s) and the source
  (``Q_c = q_c A_c``, W);
* ``region = (nodes, edges)``: sorted ids of the stepped nodes and edges (all: ``arange``);
* ``limits = (P_ref, refresh_tol2, step_len2)``: positions of the last assembly ``(n, 3)``,
  ``(refresh_tol Lbar)^2`` (inf: never) and ``L_min^2`` (m^2).

``whole_steps_numpy`` is the vectorised twin (same groups; same state within 1e-12 relative,
tests/heatsim/realtime/test_fused.py).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from heatsim._compiled._jit import HAVE_NUMBA, jit
from heatsim._compiled.forces import edge_force
from heatsim._compiled.steps import forward_euler_step, symplectic_euler_step

__all__ = ["HAVE_NUMBA", "HEAT_MODES", "OK", "UNSTABLE", "REFRESH", "whole_steps",
           "whole_steps_numpy", "heat_group", "edges_group", "limits_group"]

#: heat phase of the kernel by the heat solve's declared ``fused_form``
HEAT_MODES = {"jacobi": 0, "gauss_seidel": 1, "explicit": 2, "steady": 3}
#: flags in out[1]
OK, UNSTABLE, REFRESH = 0, 1, 2


@jit
def _heat_phase(heat, nn, nodes, full, c, Qc, qc):  # pragma: no cover - compiled
    """Phase 1: the heat field on the stepped nodes; T = T0 + theta."""
    (mode, sweeps, omega, n_sub, Kp, Ki, Kd, diag_slot, hg, u, theta, work, T, T0) = heat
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


@jit
def _force_phase(P, T, g, edges, nn, nodes, elist, full):  # pragma: no cover - compiled
    """Phase 2: g^th (Eq. 19) on the stepped nodes, one pass over the stepped edges in edge
    order (the order of the incidence product of the numpy twin)."""
    ei, ej, ke, kv, literal = edges
    for ii in range(nn):
        i = ii if full else nodes[ii]
        g[i, 0] = 0.0
        g[i, 1] = 0.0
        g[i, 2] = 0.0
    for ee in range(elist.shape[0]):
        e = ee if full else elist[ee]
        a = ei[e]
        b = ej[e]
        _c, f0, f1, f2 = edge_force(P, T, a, b, e, ke, kv, literal, 1.0, 0.0, 0.0, 0.0)
        g[a, 0] += f0
        g[a, 1] += f1
        g[a, 2] += f2
        g[b, 0] += f0
        g[b, 1] += f1
        g[b, 2] += f2


@jit
def _update_phase(state, nodes_c, tether, contact, P_ref, nn, nodes, full):  # pragma: no cover
    """Phase 3: tether, Eq. 22 / symplectic update, pinning, kinematic contact; returns
    (max |V|^2, fastest node, max |P - P_ref|^2, NaN seen)."""
    P, V, g, R, v2 = state
    X, inv_m, gamma, pinned, symplectic = nodes_c
    on, kappa = tether
    c, F, kin, target, target_vel, dt, _qc, _Qc = contact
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
        if on:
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
    if kin and not pinned[c]:  # displacement-controlled contact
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
    return vmax, imax, dmax, bad


@jit
def whole_steps(n_steps, heat, edges, nodes_c, tether, state, contact, region, limits,
                out):  # pragma: no cover - compiled
    """``n_steps`` steps of the §2 loop in place (groups: module docstring);
    out = [steps done, flag (OK 0, UNSTABLE 1, REFRESH 2), fastest node]."""
    nodes, elist = region
    P_ref, tol2, Lmin2 = limits
    P, _V, g, _R, _v2 = state
    T = heat[12]  # the temperature buffer of the heat group (see heat_group)
    c, _F, _kin, _target, _target_vel, dt, qc, Qc = contact
    nn = nodes.shape[0]
    # every node and every edge (nodes, elist sorted: then nodes[i] = i, elist[e] = e):
    # skip the indirection (LLVM unswitches the loops on this flag)
    full = nn == P.shape[0] and elist.shape[0] == edges[0].shape[0]
    done = 0
    flag = 0
    imax = 0
    for _s in range(n_steps):
        _heat_phase(heat, nn, nodes, full, c, Qc, qc)
        _force_phase(P, T, g, edges, nn, nodes, elist, full)
        vmax, imax, dmax, bad = _update_phase(state, nodes_c, tether, contact, P_ref, nn,
                                              nodes, full)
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


def whole_steps_numpy(n_steps, heat, edges, nodes_c, tether, state, contact, region, limits,
                      out, incidence):
    """Numpy twin of :func:`whole_steps` (vectorised over all nodes and edges; the region acts
    through the zero gains and the pinned mask). incidence: ``(n, n_e)`` CSR of ones."""
    (mode, sweeps, omega, n_sub, Kp, Ki, Kd, diag_slot, hg, u, theta, _work, T, T0) = heat
    ei, ej, ke, kv, literal = edges
    X, inv_m, gamma, pinned, symplectic = nodes_c
    on, kappa = tether
    P, V, g, R, v2 = state
    c, F, kin, target, target_vel, dt, qc, Qc = contact
    P_ref, tol2, Lmin2 = limits
    n = theta.size
    K = sp.csr_matrix((Kd, Ki, Kp), shape=(n, n))
    free = hg != 0.0
    b = np.zeros_like(theta)
    b[c] = Qc
    done, flag, imax = 0, 0, 0
    acc = np.empty_like(V)
    for _s in range(n_steps):
        if mode == 0:
            for _w in range(sweeps):
                theta += hg * (b - K @ theta)
        elif mode == 1:
            from scipy.sparse.linalg import spsolve_triangular

            f = np.flatnonzero(free)
            A = K[f][:, f]
            d = Kd[diag_slot][f]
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
            cc = (T[ei] - T[ej]) * ke / L2
        g[:] = incidence @ (cc[:, None] * dvec)
        if on:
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


# ------------------------------------------------------------------------------ groups
def heat_group(mode: int, sweeps: int, omega: float, n_sub: int, K, diag_slot, gain, unit,
               theta, work, T, T0: float) -> tuple:
    """``heat`` group; K a CSR matrix with int64-compatible index arrays (read, not copied)."""
    return (int(mode), int(sweeps), float(omega), int(n_sub), K.indptr, K.indices, K.data,
            diag_slot, gain, unit, theta, work, T, float(T0))


def edges_group(edges, k_edge, k_node, literal: bool) -> tuple:
    """``edges`` group from edges ``(n_e, 2)`` and the conductivity arrays (float64)."""
    e = np.asarray(edges)
    return (np.ascontiguousarray(e[:, 0], dtype=np.int64),
            np.ascontiguousarray(e[:, 1], dtype=np.int64),
            np.ascontiguousarray(k_edge, dtype=np.float64),
            np.ascontiguousarray(k_node, dtype=np.float64), bool(literal))


def limits_group(P_ref, refresh_tol2: float, step_len2: float) -> tuple:
    """``limits`` group: reference positions, (refresh_tol Lbar)^2 and L_min^2 (m^2)."""
    return (P_ref, float(refresh_tol2), float(step_len2))
