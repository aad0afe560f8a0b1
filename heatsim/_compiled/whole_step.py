"""The fused whole step of the literal loop (docs/MODEL.md §2), compiled and in numpy.

One call of ``whole_steps`` (serial phases) or ``whole_steps_par`` (the parallel copies of the
phases, same bits) advances ``n_steps`` steps without leaving compiled code, each step in three
phases over the stepped nodes (all of them, or an active region with its frozen ghost ring, see
``heatsim.realtime.active_region``), the phases of ``heatsim._compiled.step_phases``:

1. heat (Eq. 9-12) on ``theta = T - T0`` (supports hold 0: their gain is 0): Jacobi
   ``x += omega/K_ii (b - K x)``, Gauss-Seidel / SOR in place in node order (serial), explicit
   sub-steps ``x += h/C (Q - K x)``, the steady field ``theta = q_c u`` (unit response u), or
   nothing (closure M, no heat);
2. the thermal force (Eq. 17-19) in one pass over the edges, f_e added to both ends (F2),
   each chunk of nodes adding the edges of its own nodes in edge order (or closure M's edge
   springs, the same pass with the spring force), plus the tether ``kappa (P - X)`` of closure
   A (§4 A; M's optional tether);
3. the Eq. 22 / symplectic update with the supports pinned, the displacement-controlled
   contact (when kinematic), the speed guard ``|V| dt <= L_min`` (§5), the geometry refresh
   test ``max |P - P_ref| > refresh_tol * Lbar`` (§5), every ``every`` steps the state guards
   (finite positions, inverted faces, kinetic-energy growth; §5, §6) and every ``eq_every``
   steps the equilibrium test of §4 (``max |F - g| <= force_tol |F|`` and
   ``max |V| dt <= motion_tol Lbar`` on the free nodes).

Per step the call writes a small log: the contact force (the reaction
``F_c = m_c a_c + gamma_c V_c + g_c`` under displacement control), the contact position and the
sum of the speeds |V_i| (for the drift detector of §4 L), so that a caller recording the curve
or sampling the drift need not stop after every step. The heat field is kept in its ping-pong
buffer between steps; ``R = F - g``, ``v2 = |V|^2``, ``theta`` and ``T = T0 + theta`` are
written once, at the end of the call.

The call stops early on the speed guard (flag 1), when the heat operator must be
re-assembled (flag 2), at equilibrium (``out[3] = 1``) or when a state guard check fails
(``out[4] = 1``); ``out = [steps done, flag, fastest node, equilibrium, guard]``.

Argument groups (plain tuples, typed by the builders below; the caller is
``heatsim.realtime.fused.FusedStepper``):

* ``heat = (mode, sweeps, omega, n_sub, indptr, indices, data, diag_slot, gain, unit, theta,
  work, T, T0)``: mode 0 Jacobi, 1 Gauss-Seidel, 2 explicit, 3 steady, 4 none (closure M:
  no heat, T = T0; K an empty placeholder); K ``(n, n)`` CSR
  arrays (W/K); ``diag_slot`` ``(n,)`` positions of K_ii; ``gain`` ``(n,)`` per-node factor
  (omega/K_ii, 1, h/C or 1 on free stepped nodes, 0 elsewhere); ``unit`` ``(n,)`` steady unit
  response; ``theta``, ``work`` ``(n,)`` field and ping-pong buffer; T ``(n,)`` output (K);
* ``chunks``: the edge lists of the force phase per chunk of nodes (``edge_chunks``; see
  ``heatsim._compiled.step_phases``); for the springs their conductivity slots carry the rest
  lengths L0 (m);
* ``form = (kind, k_s, S, e, emap, normal, n0)``: the force phase, `FORCE_KINDS` (0 the
  thermal force, 1 the edge springs of closure M with stiffness k_s, N/m; 2 closure T's
  ``kappa (P - P*)`` with the tether's kappa, per drive row the target amplitude S ``(m,)``
  (m) and the load direction e ``(m, 3)``, the energy map and the "normal" direction flags and
  the rest normals n0 ``(n, 3)``; see ``heatsim._compiled.step_phases``);
* ``nodes = (X, inv_m, gamma, pinned, symplectic)`` and ``state = (P, V, g, R, v2)`` as in
  ``heatsim._compiled.steps``; ``tether = (on, kappa)``: closure A's ``kappa`` ``(n,)`` (N/m);
* ``drive = (c, F, q, target, target_velocity, kinematic, dt, area_c, mass_c, gamma_c,
  offset)``: the loaded node; per step (rows ``offset + s``, or row 0 for every step when the
  arrays have one row) its force ``(m, 3)`` (N), source ``q_c`` ``(m,)`` (``Q_c = q_c area_c``,
  W), prescribed position ``(m, 3)`` (m) and velocity ``(m, 3)`` (m/s); the step dt (s); the
  contact's mass (kg) and damping (N s/m) for the reaction;
* ``region``: sorted ids of the stepped nodes (all: ``arange``); the stepped edges (those
  with an active end) are those of ``chunks``;
* ``limits = (P_ref, refresh_tol2, step_len2)``: positions of the last assembly ``(n, 3)``,
  ``(refresh_tol Lbar)^2`` (inf: never) and ``L_min^2`` (m^2);
* ``log = (force, contact, speed, want_speed, eq_every, eq_step0, eq_force, eq_motion)``:
  outputs ``(m, 3)``, ``(m, 3)``, ``(m,)`` at the rows of ``drive``; the equilibrium test
  every ``eq_every`` steps of the global count (``eq_step0`` steps before the call; 0 = off)
  with ``eq_force = force_tol |F|`` (N) and ``eq_motion = motion_tol Lbar`` (m);
* ``guard = (every, faces, n0, use_faces, masses, growth, floor, energy_prev)``: every
  ``every`` steps of the global count (0 = off) the state guards of
  ``heatsim.dynamics.guards.StabilityGuard.check_state``: finite positions, no inverted face
  (faces ``(m, 3)`` int64 and their rest normals n0), and the kinetic energy
  ``1/2 sum m |V|^2`` (masses ``(n,)``, kg) not above ``growth`` times the last check's
  ``energy_prev[0]`` (J; updated in place, <= 0: none) while above ``floor`` (J). A failed
  check stops the call after that step (``out[4] = 1``) and the caller's guard decides;
* ``red``: ``(n_blocks, RED_COLUMNS)`` scratch of the per-block reductions.

``whole_steps_numpy`` is the vectorised twin (same groups plus the edges and the incidence
matrix; same state within 1e-12 relative, tests/heatsim/realtime/test_fused.py).

Length: one driver (the per-step loop over the phases, its guards and log) beside its numpy
twin and the builders of its argument groups; the twin must sit next to the kernel it matches.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from heatsim._compiled._jit import HAVE_NUMBA, jit, jit_variant
from heatsim._compiled.guards import first_inverted_face as _first_inverted_face
from heatsim._compiled.guards import first_inverted_face_numpy
from heatsim._compiled.step_phases import (
    BLOCK,
    RED_COLUMNS,
    finish_p,
    finish_s,
    force_p,
    force_s,
    n_blocks,
    springs_p,
    springs_s,
    sweep_p,
    sweep_s,
    target_p,
    target_s,
    update_p,
    update_s,
)
from heatsim._compiled.steps import forward_euler_step, symplectic_euler_step

__all__ = ["HAVE_NUMBA", "HEAT_MODES", "FORCE_KINDS", "OK", "UNSTABLE", "REFRESH", "whole_steps",
           "whole_steps_par",
           "whole_steps_numpy", "heat_group", "edge_chunks", "edges_group", "limits_group",
           "reduction_rows", "BLOCK"]

#: heat phase of the kernel by the heat solve's declared ``fused_form``
HEAT_MODES = {"jacobi": 0, "gauss_seidel": 1, "explicit": 2, "steady": 3, "none": 4}
#: force phase of the kernel (``form``, module docstring): the thermal force of Eq. 17-19, the
#: edge springs of closure M, or the tether to closure T's targets
FORCE_KINDS = {"thermal": 0, "springs": 1, "target": 2}
#: flags in out[1]
OK, UNSTABLE, REFRESH = 0, 1, 2


@jit
def _gauss_seidel(Kp, Ki, Kd, diag_slot, hg, theta, sweeps, omega, nn, nodes, full, c,
                  Qc):  # pragma: no cover - compiled
    """Gauss-Seidel / SOR sweeps in place in node order (serial by nature)."""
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


def _whole_steps(n_steps, heat, chunks, form, nodes_c, tether, state, drive, region, limits,
                 log, guard, red, out):  # pragma: no cover - compiled
    """``n_steps`` steps of the §2 loop in place (groups: module docstring).
    out = [steps done, flag (OK 0, UNSTABLE 1, REFRESH 2), fastest node, equilibrium,
    guard check failed]."""
    (mode, sweeps, omega, n_sub, Kp, Ki, Kd, diag_slot, hg, u, theta, work, T, T0) = heat
    f_kind, k_s, t_S, t_dir, t_emap, t_normal, t_n0 = form
    kappa_t = tether[1]
    P, V, g, R, v2 = state
    X, _inv_m, _gamma, pinned, _symplectic = nodes_c
    c, Fs, qs, tgts, tvs, kin, dt, area_c, mass_c, gamma_c, off = drive
    nodes = region
    P_ref, tol2, Lmin2 = limits
    f_log, p_log, s_log, want_speed, eq_every, eq_step0, eq_f, eq_v = log
    g_every, faces, n0, use_faces, masses, growth, floor, ek_prev = guard
    nn = nodes.shape[0]
    # every node (nodes sorted: then nodes[i] = i): skip the indirection
    full = nn == P.shape[0]
    multi = Fs.shape[0] > 1
    nblk = (nn + BLOCK - 1) // BLOCK
    in_work = False  # the ping-pong buffer holds the field
    done = 0
    flag = 0
    imax = 0
    eq = 0
    trip = 0
    sc = 1.0
    fld = theta
    steady = mode == 3
    for s in range(n_steps):
        j = off + s if multi else 0
        check = g_every > 0 and (eq_step0 + s + 1) % g_every == 0
        qc = qs[j]
        Qc = qc * area_c
        F = Fs[j]
        vo0 = V[c, 0]
        vo1 = V[c, 1]
        vo2 = V[c, 2]
        # 1. heat
        if mode == 0 or mode == 2:
            n_it = sweeps if mode == 0 else n_sub
            for _w in range(n_it):
                src = work if in_work else theta
                dst = theta if in_work else work
                _SWEEP(Kp, Ki, Kd, hg, src, dst, nn, nodes, full, c, Qc, mode == 0)
                in_work = not in_work
            fld = work if in_work else theta
        elif mode == 1:
            _gauss_seidel(Kp, Ki, Kd, diag_slot, hg, theta, sweeps, omega, nn, nodes, full, c,
                          Qc)
        elif mode == 3:
            fld = u
            sc = qc
        # 2. thermal force (or closure M's springs, or closure T's targets); 3. tether, update
        if f_kind == 0:
            _FORCE(P, fld, sc, T0, chunks, g, nodes, full)
        elif f_kind == 1:
            _SPRINGS(P, k_s, chunks, g, nodes, full)
        else:
            _TARGET(P, fld, sc, T0, X, kappa_t, c, t_S[j], t_dir[j], t_emap, t_normal, t_n0, g,
                    nn, nodes, full)
        _UPDATE(P, V, g, nodes_c, tether, c, F, kin, tgts[j], tvs[j], dt, P_ref, nn, nodes,
                full, want_speed, masses, check, red)
        vmax = -1.0
        imax = 0
        dmax = 0.0
        bad = False
        rmax = 0.0
        spd = 0.0
        ek = 0.0
        for b in range(nblk):  # block order: the same bits on any number of threads
            if red[b, 0] > vmax:
                vmax = red[b, 0]
                imax = int(red[b, 1])
            dmax = max(dmax, red[b, 2])
            bad = bad or red[b, 3] != 0.0
            rmax = max(rmax, red[b, 4])
            spd += red[b, 5]
            ek += red[b, 6]
        # the step's log: contact force (reaction under displacement control), position, speed
        if kin:
            f_log[j, 0] = mass_c * (V[c, 0] - vo0) / dt + gamma_c * V[c, 0] + g[c, 0]
            f_log[j, 1] = mass_c * (V[c, 1] - vo1) / dt + gamma_c * V[c, 1] + g[c, 1]
            f_log[j, 2] = mass_c * (V[c, 2] - vo2) / dt + gamma_c * V[c, 2] + g[c, 2]
        p_log[j, 0] = P[c, 0]
        p_log[j, 1] = P[c, 1]
        p_log[j, 2] = P[c, 2]
        s_log[j] = spd
        done += 1
        if bad or vmax * dt * dt > Lmin2:
            flag = 1
            break
        if check:  # the state guards of §5, §6 (StabilityGuard.check_state decides on a trip)
            finite = True
            for ii in range(nn):
                i = ii if full else nodes[ii]
                if not (math.isfinite(P[i, 0]) and math.isfinite(P[i, 1])
                        and math.isfinite(P[i, 2])):
                    finite = False
                    break
            ek *= 0.5
            prev = ek_prev[0]
            if (not finite or (use_faces and _first_inverted_face(P, faces, n0) >= 0)
                    or (prev > 0.0 and ek > floor and ek > growth * prev)):
                trip = 1
            else:
                ek_prev[0] = ek
        if trip == 1:
            break
        if eq_every > 0 and (eq_step0 + done) % eq_every == 0:
            vm = math.sqrt(vmax) if vmax > 0.0 else 0.0
            if not (math.sqrt(rmax) > eq_f) and not (vm * dt > eq_v):
                eq = 1
        if dmax > tol2:
            flag = 2
        if eq == 1 or flag != 0:
            break
    if done > 0:
        mode_field = 2 if steady else (1 if in_work else 0)
        F = Fs[off + done - 1 if multi else 0]
        _FINISH(P, V, g, R, v2, pinned, c, F, kin, fld, sc, mode_field, theta, T, T0, nn, nodes,
                full)
    out[0] = done
    out[1] = flag
    out[2] = imax
    out[3] = eq
    out[4] = trip


# the driver's phases: the serial copies, and a second driver on the parallel ones
_SWEEP, _FORCE, _SPRINGS, _TARGET = sweep_s, force_s, springs_s, target_s
_UPDATE, _FINISH = update_s, finish_s
whole_steps = jit(_whole_steps)
whole_steps_par = jit_variant(_whole_steps, "par", _SWEEP=sweep_p, _FORCE=force_p,
                              _SPRINGS=springs_p, _TARGET=target_p, _UPDATE=update_p,
                              _FINISH=finish_p)


def whole_steps_numpy(n_steps, heat, edges, form, nodes_c, tether, state, drive, region,
                      limits, log, guard, out, incidence):
    """Numpy twin of :func:`whole_steps` (vectorised over all nodes and edges; the region acts
    through the zero gains and the pinned mask). ``edges = (i, j, k_edge, k_node, literal)``
    (``edges_group``); incidence: ``(n, n_e)`` CSR of ones."""
    (mode, sweeps, omega, n_sub, Kp, Ki, Kd, diag_slot, hg, u, theta, _work, T, T0) = heat
    ei, ej, ke, kv, literal = edges
    f_kind, k_s, t_S, t_dir, t_emap, t_normal, t_n0 = form
    X, inv_m, gamma, pinned, symplectic = nodes_c
    on, kappa = tether
    P, V, g, R, v2 = state
    c, Fs, qs, tgts, tvs, kin, dt, area_c, mass_c, gamma_c, off = drive
    P_ref, tol2, Lmin2 = limits
    f_log, p_log, s_log, want_speed, eq_every, eq_step0, eq_f, eq_v = log
    g_every, faces, n0, use_faces, masses, growth, floor, ek_prev = guard
    n = theta.size
    K = sp.csr_matrix((Kd, Ki, Kp), shape=(n, n))
    free = hg != 0.0
    multi = Fs.shape[0] > 1
    b = np.zeros_like(theta)
    done, flag, imax, eq, trip = 0, 0, 0, 0, 0
    acc = np.empty_like(V)
    update = symplectic_euler_step if symplectic else forward_euler_step
    for _s in range(n_steps):
        j = off + _s if multi else 0
        qc = float(qs[j])
        b[c] = qc * area_c
        F = Fs[j]
        Vc_old = V[c].copy()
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
        elif mode == 3:
            np.multiply(qc, u, out=theta)
        np.add(T0, theta, out=T)
        dvec = P[ej] - P[ei]
        L2 = np.einsum("ij,ij->i", dvec, dvec)
        if f_kind == 1:  # closure M: ke holds the rest lengths, incidence is signed
            L = np.sqrt(L2)
            g[:] = incidence @ ((k_s * (L - ke) / L)[:, None] * dvec)
        elif f_kind == 2:  # closure T: the tether to the targets (as TargetDisplacement)
            S, e = float(t_S[j]), t_dir[j]
            dTc = T[c] - T0
            Pstar = X
            if not (S == 0.0 or dTc == 0.0):
                th = np.clip((T - T0) / dTc, 0.0, None)
                if t_emap:
                    th = np.sqrt(th)
                if t_normal:
                    d = (1.0 if float(np.dot(e, t_n0[c])) >= 0.0 else -1.0) * t_n0
                else:
                    d = e[None, :]
                Pstar = X + (S * th)[:, None] * d
            g[:] = kappa[:, None] * (P - Pstar)
        elif literal:
            g[:] = incidence @ (((kv[ei] * T[ei] - kv[ej] * T[ej]) / L2)[:, None] * dvec)
        else:
            g[:] = incidence @ (((T[ei] - T[ej]) * ke / L2)[:, None] * dvec)
        if on:
            g += kappa[:, None] * (P - X)
        np.negative(g, out=R)
        if not kin:
            R[c] += F
        update(P, V, R, inv_m[:, None], gamma[:, None], dt, acc)
        P[pinned] = X[pinned]
        V[pinned] = 0.0
        if kin:
            P[c] = tgts[j]
            V[c] = tvs[j]
            R[c] = 0.0
            f_log[j] = mass_c * (V[c] - Vc_old) / dt + gamma_c * V[c] + g[c]
        np.einsum("ij,ij->i", V, V, out=v2)
        p_log[j] = P[c]
        s_log[j] = float(np.sqrt(v2).sum()) if want_speed else 0.0
        done += 1
        if np.isnan(v2).any():
            flag = 1
            break
        imax = int(np.argmax(v2))
        if v2[imax] * dt * dt > Lmin2:
            flag = 1
            break
        if g_every > 0 and (eq_step0 + done) % g_every == 0:
            ek = 0.5 * float(np.dot(masses, v2))
            prev = float(ek_prev[0])
            if (not np.isfinite(P.sum())
                    or (use_faces and first_inverted_face_numpy(P, faces, n0) >= 0)
                    or (prev > 0.0 and ek > floor and ek > growth * prev)):
                trip = 1
                break
            ek_prev[0] = ek
        if eq_every > 0 and (eq_step0 + done) % eq_every == 0:
            mf = ~pinned
            r2 = np.einsum("ij,ij->i", R[mf], R[mf])
            rmax = float(r2.max()) if r2.size else 0.0
            vmax = float(v2[mf].max()) if r2.size else 0.0
            if not (math.sqrt(rmax) > eq_f) and not (math.sqrt(vmax) * dt > eq_v):
                eq = 1
        dP = P - P_ref
        if float(np.einsum("ij,ij->i", dP, dP).max()) > tol2:
            flag = 2
        if eq or flag:
            break
    out[0], out[1], out[2], out[3], out[4] = done, flag, imax, eq, trip


# ------------------------------------------------------------------------------ groups
def heat_group(mode: int, sweeps: int, omega: float, n_sub: int, K, diag_slot, gain, unit,
               theta, work, T, T0: float) -> tuple:
    """``heat`` group; K a CSR matrix with int64-compatible index arrays (read, not copied)."""
    return (int(mode), int(sweeps), float(omega), int(n_sub), K.indptr, K.indices, K.data,
            diag_slot, gain, unit, theta, work, T, float(T0))


def edges_group(edges, k_edge, k_node, literal: bool) -> tuple:
    """``edges`` group of the numpy twin from edges ``(n_e, 2)`` and the conductivity arrays
    (float64): ``(i, j, k_edge, k_node, literal)``."""
    e = np.asarray(edges)
    return (np.ascontiguousarray(e[:, 0], dtype=np.int64),
            np.ascontiguousarray(e[:, 1], dtype=np.int64),
            np.ascontiguousarray(k_edge, dtype=np.float64),
            np.ascontiguousarray(k_node, dtype=np.float64), bool(literal))


def edge_chunks(edges, nodes, edge_ids, n_chunks: int, k_edge, k_node, literal: bool) -> tuple:
    """``chunks`` group of the force phase (``heatsim._compiled.step_phases``).

    edges ``(n_e, 2)`` (ends a, b); nodes: sorted ids of the stepped nodes; edge_ids: sorted
    ids of the stepped edges; n_chunks contiguous chunks of the stepped nodes with about equal
    numbers of edge ends. Chunk r lists, in edge order, the stepped edges with an end among its
    nodes, with the flags of the ends it owns. One conductivity for every edge is passed as the
    scalar k0 (mode 0), so the pass reads no conductivity array."""
    e = np.asarray(edges, dtype=np.int64)[edge_ids]
    n = len(k_node)
    nodes = np.asarray(nodes, dtype=np.int64)
    deg = np.bincount(e.ravel(), minlength=n)[nodes]
    n_chunks = max(1, min(int(n_chunks), len(nodes)))
    cum = np.cumsum(deg)
    cuts = np.searchsorted(cum, cum[-1] * np.arange(1, n_chunks) / n_chunks) if len(nodes) \
        else np.zeros(n_chunks - 1, dtype=np.int64)
    nptr = np.concatenate([[0], cuts, [len(nodes)]]).astype(np.int64)
    owner = np.full(n, -1, dtype=np.int64)
    for r in range(n_chunks):
        owner[nodes[nptr[r]:nptr[r + 1]]] = r
    oa, ob = owner[e[:, 0]], owner[e[:, 1]]
    ids = np.arange(len(e), dtype=np.int64)
    same = oa == ob
    # entries: (chunk, edge position, flags); an edge across two chunks appears in both
    ch = np.concatenate([oa, ob[~same]])
    pos = np.concatenate([ids, ids[~same]])
    fl = np.concatenate([np.where(same, 3, 1), np.full(int((~same).sum()), 2)])
    keep = ch >= 0
    ch, pos, fl = ch[keep], pos[keep], fl[keep]
    order = np.lexsort((pos, ch))
    ch, pos, fl = ch[order], pos[order], fl[order]
    cptr = np.zeros(n_chunks + 1, dtype=np.int64)
    np.cumsum(np.bincount(ch, minlength=n_chunks), out=cptr[1:])
    k_edge = np.ascontiguousarray(np.asarray(k_edge, dtype=np.float64)[edge_ids])
    if literal:
        mode, k0, k_entry = 2, 0.0, np.zeros(1)
    elif len(k_edge) and np.all(k_edge == k_edge[0]):
        mode, k0, k_entry = 0, float(k_edge[0]), np.zeros(1)
    else:
        mode, k0, k_entry = 1, 0.0, np.ascontiguousarray(k_edge[pos])
    return (cptr, np.ascontiguousarray(e[pos, 0], dtype=np.int32),
            np.ascontiguousarray(e[pos, 1], dtype=np.int32), k_entry,
            np.ascontiguousarray(fl, dtype=np.uint8), nptr, int(mode), float(k0),
            np.ascontiguousarray(k_node, dtype=np.float64))


def limits_group(P_ref, refresh_tol2: float, step_len2: float) -> tuple:
    """``limits`` group: reference positions, (refresh_tol Lbar)^2 and L_min^2 (m^2)."""
    return (P_ref, float(refresh_tol2), float(step_len2))


def reduction_rows(nn: int) -> np.ndarray:
    """``red`` scratch for nn stepped nodes."""
    return np.zeros((n_blocks(nn), RED_COLUMNS))
