"""The node update of Eq. 20-22 with the supports pinned, compiled and in numpy (docs/MODEL.md §5).

Eq. 20 as printed, ``m_i a_i + gamma_i v_i + g_i = F_i``, with the residual ``R = F - g``:

* forward Euler exactly as Eq. 22: ``P += dt V^n``, ``V += dt (R - gamma V^n) / m``;
* symplectic Euler: ``V += dt (R - gamma V^n) / m``, then ``P += dt V^{n+1}``.

``forward_euler_step`` / ``symplectic_euler_step`` are the numpy updates (all nodes, in place;
also used by the numpy twin of the fused whole step). ``point_update`` is the compiled pass of
``heatsim.dynamics.integrate.fused_step``: R, the update, pinning and ``|V|^2`` per node in
one loop; ``point_update_numpy`` is its twin (same state within 1e-12 relative,
tests/heatsim/dynamics/test_integrate.py).

Argument groups (plain tuples):

* ``state = (P, V, g, R, v2)``: positions, velocities, internal force, residual ``(n, 3)``
  and ``|V|^2`` ``(n,)``, updated in place (g is read only);
* ``nodes = (X, inv_m, gamma, pinned, symplectic)``: rest points ``(n, 3)``, ``1/m`` (1/kg),
  gamma (N s/m) ``(n,)``, the pinned mask ``(n,)`` bool and the integrator flag;
* ``load = (c, F, dt)``: the loaded node, its force ``(3,)`` (N) and the step (s).
"""

from __future__ import annotations

import numpy as np

from heatsim._compiled._jit import HAVE_NUMBA, jit

__all__ = ["HAVE_NUMBA", "forward_euler_step", "symplectic_euler_step", "point_update",
           "point_update_numpy"]


def forward_euler_step(P, V, R, inv_m, gamma, dt, acc):
    """Eq. 22 in place: V += dt (R - gamma V)/m; P += dt V^n (R = F - g, all (n, 3))."""
    np.multiply(gamma, V, out=acc)
    np.subtract(R, acc, out=acc)
    acc *= inv_m
    P += dt * V
    acc *= dt
    V += acc


def symplectic_euler_step(P, V, R, inv_m, gamma, dt, acc):
    """Symplectic Euler in place: V += dt (R - gamma V)/m; P += dt V^{n+1}."""
    np.multiply(gamma, V, out=acc)
    np.subtract(R, acc, out=acc)
    acc *= inv_m
    acc *= dt
    V += acc
    P += dt * V


@jit
def point_update(state, nodes, load):  # pragma: no cover - compiled
    """One Eq. 22 (or symplectic) step of every node in place (groups: module docstring).

    Returns the fastest node, or ``-(k + 1)`` when node k is the first with a NaN speed.
    """
    P, V, g, R, v2 = state
    X, inv_m, gamma, pinned, symplectic = nodes
    c, F, dt = load
    vmax = -1.0
    imax = 0
    nan_node = -1
    for n in range(P.shape[0]):
        if pinned[n]:
            for d in range(3):
                P[n, d] = X[n, d]
                V[n, d] = 0.0
                R[n, d] = -g[n, d]
            v2[n] = 0.0
            continue
        s = 0.0
        for d in range(3):
            r = -g[n, d]
            if n == c:
                r += F[d]
            R[n, d] = r
            a = (r - gamma[n] * V[n, d]) * inv_m[n]
            if symplectic:
                V[n, d] += dt * a
                P[n, d] += dt * V[n, d]
            else:
                P[n, d] += dt * V[n, d]
                V[n, d] += dt * a
            s += V[n, d] * V[n, d]
        v2[n] = s
        if not s == s:  # NaN: report the first such node as -(n + 1)
            if nan_node < 0:
                nan_node = n
        elif s > vmax:
            vmax = s
            imax = n
    if nan_node >= 0:
        return -(nan_node + 1)
    return imax


def point_update_numpy(state, nodes, load) -> int:
    """Numpy twin of :func:`point_update`."""
    P, V, g, R, v2 = state
    X, inv_m, gamma, pinned, symplectic = nodes
    c, F, dt = load
    np.negative(g, out=R)
    R[c] += F
    update = symplectic_euler_step if symplectic else forward_euler_step
    update(P, V, R, inv_m[:, None], gamma[:, None], dt, np.empty_like(V))
    P[pinned] = X[pinned]
    V[pinned] = 0.0
    np.einsum("ij,ij->i", V, V, out=v2)
    nan = np.flatnonzero(np.isnan(v2))
    if nan.size:
        return -(int(nan[0]) + 1)
    return int(np.argmax(v2))
