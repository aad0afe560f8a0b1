"""The phases of the fused whole step (docs/MODEL.md §2 loop), each compiled twice: serial
(``*_s``, `jit`) and parallel (``*_p``, `jit_parallel`, numba ``prange``).

Every phase writes each node from one loop iteration only, and every reduction is made per
block into a row of ``red`` and combined in block order by the caller, so a step gives the same
bits on 1, 2 or more threads and in the serial copy (tests/heatsim/realtime/test_parallel.py):

* ``sweep``: one Jacobi sweep ``dst = src + omega/K_ii (b - K src)`` or one explicit heat
  sub-step ``dst = src + h/C (Q - K src)`` (Eq. 9-12) on ``theta = T - T0``, ``b = Q_c e_c``,
  over fixed blocks of ``BLOCK`` nodes; supports and frozen nodes (gain 0) copy ``src``.
* ``force``: the thermal force (Eq. 17-19), ``f_e = c_e (P_b - P_a)`` with
  ``c_e = k_e (T_a - T_b) / L_e^2`` (literal: ``(k_a T_a - k_b T_b) / L_e^2``), added to both
  ends (F2), owner-computes: the stepped nodes are cut into contiguous chunks (one per thread),
  each chunk walks, in edge order, the edges with an end among its nodes and adds f_e to those
  ends only (an edge across two chunks is evaluated by both). Each node's sum is therefore
  taken in edge order starting from 0, as in the one-chunk (serial) pass: the same bits for
  any number of chunks, with no atomic and no race. The temperature ``T0 + s theta`` (s = 1;
  for steady heat ``T0 + q_c u`` with the unit response u, s = q_c) is formed on the fly
  (``1.0 * x == x``).
* ``springs``: the edge springs of closure M (docs/MODEL.md §4 M), ``s_e = k_s (L_e - L0_e) / L_e``
  times ``d_e = P_b - P_a``, subtracted at end a and added at end b, over the same chunks and in
  the same edge order as ``force`` (the chunks carry the rest lengths L0 as their per-entry
  ``k_entry``, or as ``k0`` when every edge has the same): the order of the signed-incidence
  product of ``heatsim.dynamics.forces.spring_forces``. (The chunk walk is written out again,
  not shared with ``force``: a compiled phase would take the per-edge law as a callback.)
* ``target``: closure T's force ``g_i = kappa_i (P_i - P*_i)`` with the targets
  ``P*_i = X_i + S theta_i d_i`` (docs/MODEL.md §4 T), ``theta_i = max(0, (T_i - T0) /
  (T_c - T0))`` (its square root with the energy map), ``T_i = T0 + s fld_i`` as in ``force``,
  ``d_i`` the step's load direction or ``sgn n_i`` (rest normals oriented with the load); the
  targets are the rest points when S = 0 or T_c = T0. Per node, over fixed blocks.
* ``update``: the tether ``kappa (P - X)`` of closure A (§4 A), Eq. 22 (or symplectic Euler)
  with the supports pinned and the displacement-controlled contact placed at its target;
  per block: max |V|^2 and its first node, max |P - P_ref|^2 (geometry refresh test, §5),
  max |F - g|^2 on the free nodes (equilibrium test, §4), a NaN flag, the sum of |V|
  (drift detector, §4 L) and, at a guard step, the sum of m |V|^2 (kinetic-energy guard, §5).
* ``finish``: once per call: ``R = F - g`` (0 at a kinematic contact), ``v2 = |V|^2``, the heat
  field into ``theta`` and ``T = T0 + theta``.

Argument groups as in ``heatsim._compiled.whole_step``; ``chunks = (cptr, a, b, k_entry,
flags, nptr, k_mode, k0, k_node)`` (``whole_step.edge_chunks``): chunk r owns the stepped nodes
``nodes[nptr[r]:nptr[r + 1]]`` and the entries ``cptr[r]:cptr[r + 1]`` of the edge lists (ends
a, b as int32, flags 1: add to a, 2: add to b, 3: both); the conductivity form (0: one ``k0``
for every edge, 1: per entry ``k_entry``, 2: literal per node ``k_node``, Eq. 15).
"""

from __future__ import annotations

import math

from heatsim._compiled._jit import jit_pair, prange

__all__ = ["BLOCK", "RED_COLUMNS", "sweep_s", "sweep_p", "force_s", "force_p", "springs_s",
           "springs_p", "target_s", "target_p", "update_s",
           "update_p", "finish_s", "finish_p", "n_blocks"]

#: nodes per block of the node passes (fixed: reductions are combined in block order)
BLOCK = 2048
#: columns of the per-block reduction rows
RED_COLUMNS = 7  # max |V|^2, its node, max |P - P_ref|^2, NaN seen, max |R|^2, sum |V|,
#                  sum m |V|^2


def n_blocks(nn: int) -> int:
    """Blocks of the node passes for nn stepped nodes."""
    return max(1, (nn + BLOCK - 1) // BLOCK)


def _sweep(Kp, Ki, Kd, hg, src, dst, nn, nodes, full, c, bc, jacobi):  # pragma: no cover
    nblk = (nn + BLOCK - 1) // BLOCK
    for blk in prange(nblk):
        hi = min(nn, (blk + 1) * BLOCK)
        for ii in range(blk * BLOCK, hi):
            i = ii if full else nodes[ii]
            gi = hg[i]
            if gi == 0.0:
                dst[i] = src[i]
                continue
            b = bc if i == c else 0.0
            if jacobi:
                s = 0.0
                for p in range(Kp[i], Kp[i + 1]):
                    s += Kd[p] * src[Ki[p]]
                dst[i] = src[i] + gi * (b - s)
            else:
                r = b
                for p in range(Kp[i], Kp[i + 1]):
                    r -= Kd[p] * src[Ki[p]]
                dst[i] = src[i] + gi * r


def _force(P, fld, sc, T0, chunks, g, nodes, full):  # pragma: no cover - compiled
    cptr, ea, eb, ek, fl, nptr, k_mode, k0, kv = chunks
    single = cptr.shape[0] == 2  # one chunk: every edge updates both ends
    for r in prange(cptr.shape[0] - 1):
        for ii in range(nptr[r], nptr[r + 1]):
            i = ii if full else nodes[ii]
            g[i, 0] = 0.0
            g[i, 1] = 0.0
            g[i, 2] = 0.0
        for q in range(cptr[r], cptr[r + 1]):
            a = ea[q]
            b = eb[q]
            d0 = P[b, 0] - P[a, 0]
            d1 = P[b, 1] - P[a, 1]
            d2 = P[b, 2] - P[a, 2]
            L2 = d0 * d0 + d1 * d1 + d2 * d2
            Ta = T0 + sc * fld[a]
            Tb = T0 + sc * fld[b]
            if k_mode == 0:
                cc = k0 * (Ta - Tb) / L2
            elif k_mode == 1:
                cc = ek[q] * (Ta - Tb) / L2
            else:
                cc = (kv[a] * Ta - kv[b] * Tb) / L2
            f0 = cc * d0
            f1 = cc * d1
            f2 = cc * d2
            fq = 3 if single else fl[q]
            if fq & 1:
                g[a, 0] += f0
                g[a, 1] += f1
                g[a, 2] += f2
            if fq & 2:
                g[b, 0] += f0
                g[b, 1] += f1
                g[b, 2] += f2


def _springs(P, k_s, chunks, g, nodes, full):  # pragma: no cover - compiled
    cptr, ea, eb, ek, fl, nptr, k_mode, k0, _kv = chunks
    single = cptr.shape[0] == 2
    for r in prange(cptr.shape[0] - 1):
        for ii in range(nptr[r], nptr[r + 1]):
            i = ii if full else nodes[ii]
            g[i, 0] = 0.0
            g[i, 1] = 0.0
            g[i, 2] = 0.0
        for q in range(cptr[r], cptr[r + 1]):
            a = ea[q]
            b = eb[q]
            d0 = P[b, 0] - P[a, 0]
            d1 = P[b, 1] - P[a, 1]
            d2 = P[b, 2] - P[a, 2]
            L = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            L0 = ek[q] if k_mode == 1 else k0
            s = k_s * (L - L0) / L
            f0 = s * d0
            f1 = s * d1
            f2 = s * d2
            fq = 3 if single else fl[q]
            if fq & 1:
                g[a, 0] -= f0
                g[a, 1] -= f1
                g[a, 2] -= f2
            if fq & 2:
                g[b, 0] += f0
                g[b, 1] += f1
                g[b, 2] += f2


def _target(P, fld, sc, T0, X, kappa, c, S, e, emap, normal, n0, g, nn, nodes,
            full):  # pragma: no cover - compiled
    dTc = (T0 + sc * fld[c]) - T0
    flat = S == 0.0 or dTc == 0.0
    sgn = 1.0
    if normal and not e[0] * n0[c, 0] + e[1] * n0[c, 1] + e[2] * n0[c, 2] >= 0.0:
        sgn = -1.0
    nblk = (nn + BLOCK - 1) // BLOCK
    for blk in prange(nblk):
        hi = min(nn, (blk + 1) * BLOCK)
        for ii in range(blk * BLOCK, hi):
            i = ii if full else nodes[ii]
            a = 0.0
            if not flat:
                th = ((T0 + sc * fld[i]) - T0) / dTc
                if th < 0.0:
                    th = 0.0
                if emap:
                    th = math.sqrt(th)
                a = S * th
            if normal:
                d0 = sgn * n0[i, 0]
                d1 = sgn * n0[i, 1]
                d2 = sgn * n0[i, 2]
            else:
                d0 = e[0]
                d1 = e[1]
                d2 = e[2]
            k = kappa[i]
            g[i, 0] = k * (P[i, 0] - (X[i, 0] + a * d0))
            g[i, 1] = k * (P[i, 1] - (X[i, 1] + a * d1))
            g[i, 2] = k * (P[i, 2] - (X[i, 2] + a * d2))


def _update(P, V, g, nodes_c, tether, c, F, kin, target, tv, dt, P_ref, nn, nodes, full,
            want_speed, masses, want_energy, red):  # pragma: no cover - compiled
    X, inv_m, gamma, pinned, symplectic = nodes_c
    on, kappa = tether
    nblk = (nn + BLOCK - 1) // BLOCK
    for blk in prange(nblk):
        hi = min(nn, (blk + 1) * BLOCK)
        vmax = -1.0
        imax = 0
        dmax = 0.0
        bad = 0.0
        rmax = 0.0
        sp = 0.0
        ek = 0.0
        for ii in range(blk * BLOCK, hi):
            i = ii if full else nodes[ii]
            if on:  # closure A: g = g^th + kappa (P - X) (§4 A)
                k = kappa[i]
                g[i, 0] += k * (P[i, 0] - X[i, 0])
                g[i, 1] += k * (P[i, 1] - X[i, 1])
                g[i, 2] += k * (P[i, 2] - X[i, 2])
            if pinned[i]:
                P[i, 0] = X[i, 0]
                P[i, 1] = X[i, 1]
                P[i, 2] = X[i, 2]
                V[i, 0] = 0.0
                V[i, 1] = 0.0
                V[i, 2] = 0.0
                continue
            if kin and i == c:  # displacement-controlled contact: R = 0
                p0 = target[0]
                p1 = target[1]
                p2 = target[2]
                v0 = tv[0]
                v1 = tv[1]
                w2 = tv[2]
            else:
                r0 = -g[i, 0]
                r1 = -g[i, 1]
                r2 = -g[i, 2]
                if i == c:
                    r0 += F[0]
                    r1 += F[1]
                    r2 += F[2]
                rr = r0 * r0 + r1 * r1 + r2 * r2
                if rr > rmax:
                    rmax = rr
                p0 = P[i, 0]
                p1 = P[i, 1]
                p2 = P[i, 2]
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
            if not s == s:
                bad = 1.0
            elif s > vmax:
                vmax = s
                imax = i
            if want_speed:
                sp += math.sqrt(s)
            if want_energy:
                ek += masses[i] * s
            e0 = p0 - P_ref[i, 0]
            e1 = p1 - P_ref[i, 1]
            e2 = p2 - P_ref[i, 2]
            dd = e0 * e0 + e1 * e1 + e2 * e2
            if dd > dmax:
                dmax = dd
        red[blk, 0] = vmax
        red[blk, 1] = imax
        red[blk, 2] = dmax
        red[blk, 3] = bad
        red[blk, 4] = rmax
        red[blk, 5] = sp
        red[blk, 6] = ek


def _finish(P, V, g, R, v2, pinned, c, F, kin, fld, sc, mode_field, theta, T, T0, nn, nodes,
            full):  # pragma: no cover - compiled
    nblk = (nn + BLOCK - 1) // BLOCK
    for blk in prange(nblk):
        hi = min(nn, (blk + 1) * BLOCK)
        for ii in range(blk * BLOCK, hi):
            i = ii if full else nodes[ii]
            r0 = -g[i, 0]
            r1 = -g[i, 1]
            r2 = -g[i, 2]
            if pinned[i]:
                v2[i] = 0.0
            else:
                if i == c:
                    if kin:
                        r0 = 0.0
                        r1 = 0.0
                        r2 = 0.0
                    else:
                        r0 += F[0]
                        r1 += F[1]
                        r2 += F[2]
                v0 = V[i, 0]
                v1 = V[i, 1]
                w2 = V[i, 2]
                v2[i] = v0 * v0 + v1 * v1 + w2 * w2
            R[i, 0] = r0
            R[i, 1] = r1
            R[i, 2] = r2
            if mode_field == 1:  # the field is in the ping-pong buffer
                theta[i] = fld[i]
            elif mode_field == 2:  # steady: theta = q_c u
                theta[i] = sc * fld[i]
            T[i] = T0 + theta[i]


sweep_s, sweep_p = jit_pair(_sweep)
force_s, force_p = jit_pair(_force)
springs_s, springs_p = jit_pair(_springs)
target_s, target_p = jit_pair(_target)
update_s, update_p = jit_pair(_update)
finish_s, finish_p = jit_pair(_finish)
