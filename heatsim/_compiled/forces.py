"""Compiled thermal forces (Eq. 17-19, docs/MODEL.md §3 F2, §4 S, §5).

``edge_force`` is the single compiled copy of the Eq. 18 edge force

.. math::  f_e = c_e (P_j - P_i), \\qquad
           c_e = w_e k_e (T_i - T_j) / L_e^2 \\;\\text{(conservative)}, \\quad
           c_e = w_e (k_i T_i - k_j T_j) / L_e^2 \\;\\text{(literal, Eq. 15)}

with the saturation of closure S (``T <- T0 + clip(T - T0, -T_sat, T_sat)``,
``|f_e| <= f_max``); it is inlined (``jit_inline``) into both loops that use it:
``thermal_pass`` (here) and the fused whole step (``heatsim._compiled.whole_step``), so the
compiled loops run as fast as the two hand-written copies they replace.

``thermal_pass`` is one pass over the edges: ``g_i = sum_e f_e`` added to *both* ends
(Eq. 19, non-reciprocal F2), the stiffness bound ``K_i = 2 sum |c_e|`` (§5) and optionally the
tether ``kappa_i (P_i - X_i)`` of closure A. Its numpy twin is the reference implementation in
``heatsim.dynamics.forces`` (``ThermalForceKernel(backend="numpy")``: ``thermal_coefficients``,
``saturate_temperature``, ``clamp_coefficients`` and the incidence product); the two agree
within 1e-12 relative (tests/heatsim/dynamics/test_forces.py).

Argument groups (plain tuples, built by the functions below):

* ``net = (i, j)``: edge ends ``(n_e,)`` int64, ``i < j``;
* ``law = (k, literal, w, use_w, T0, T_sat, f_max)``: ``k`` ``(n_e,)`` edge (conservative) or
  ``(n,)`` node (literal) conductivity (W/K), ``w`` ``(n_e,)`` edge weights used when
  ``use_w``; ``T_sat``, ``f_max`` > 0 switch the saturation on (0 = off);
* ``tether = (on, kappa, X, P_t)``: ``kappa`` ``(n,)`` (N/m), rest points ``X`` and the
  positions ``P_t`` ``(n, 3)`` the tether acts on (dummies when ``on`` is False).
"""

from __future__ import annotations

import numpy as np

from heatsim._compiled._jit import HAVE_NUMBA, jit, jit_inline

__all__ = ["HAVE_NUMBA", "edge_force", "thermal_pass", "edge_net", "force_law", "tether_group"]

_NO_ARRAY = np.zeros(1)
_NO_POINTS = np.zeros((1, 3))


@jit_inline
def edge_force(P, T, a, b, e, k_edge, k_node, literal, w, T0, T_sat, f_max):
    """Eq. 18 for edge e = (a, b) on positions P ``(n, 3)`` and temperatures T ``(n,)``.

    ``k_edge[e]`` (conservative) or ``k_node[a], k_node[b]`` (literal) is used; w is the
    edge weight (1.0 = unweighted); saturation is on for ``T_sat > 0`` / ``f_max > 0``.
    Returns ``(c_e, f0, f1, f2)`` with ``f_e = c_e (P_b - P_a)`` (N).
    """
    d0 = P[b, 0] - P[a, 0]
    d1 = P[b, 1] - P[a, 1]
    d2 = P[b, 2] - P[a, 2]
    L2 = d0 * d0 + d1 * d1 + d2 * d2
    Ta = T[a]
    Tb = T[b]
    if T_sat > 0.0:
        Ta = T0 + min(max(Ta - T0, -T_sat), T_sat)
        Tb = T0 + min(max(Tb - T0, -T_sat), T_sat)
    if literal:
        c = (k_node[a] * Ta - k_node[b] * Tb) / L2
    else:
        c = k_edge[e] * (Ta - Tb) / L2
    c *= w
    if f_max > 0.0:
        lim = f_max / np.sqrt(L2)
        c = min(max(c, -lim), lim)
    return c, c * d0, c * d1, c * d2


@jit
def thermal_pass(P, T, net, law, tether, g, K):  # pragma: no cover - compiled
    """g^th (Eq. 19) into g ``(n, 3)`` and the bound ``2 sum |c_e|`` (+ kappa) into K ``(n,)``.

    Groups: see the module docstring. With the tether on, g starts from ``kappa (P_t - X)``
    and K from ``kappa`` (closure A, §4 A).
    """
    i, j = net
    k, literal, w, use_w, T0, T_sat, f_max = law
    on, kappa, X, Pt = tether
    if on:
        for n in range(g.shape[0]):
            kn = kappa[n]
            g[n, 0] = kn * (Pt[n, 0] - X[n, 0])
            g[n, 1] = kn * (Pt[n, 1] - X[n, 1])
            g[n, 2] = kn * (Pt[n, 2] - X[n, 2])
            K[n] = kn
    else:
        g[:] = 0.0
        K[:] = 0.0
    for e in range(i.shape[0]):
        a = i[e]
        b = j[e]
        c, f0, f1, f2 = edge_force(P, T, a, b, e, k, k, literal, w[e] if use_w else 1.0,
                                   T0, T_sat, f_max)
        g[a, 0] += f0
        g[a, 1] += f1
        g[a, 2] += f2
        g[b, 0] += f0
        g[b, 1] += f1
        g[b, 2] += f2
        ac = 2.0 * abs(c)
        K[a] += ac
        K[b] += ac


def edge_net(edges) -> tuple:
    """``net`` group from edges ``(n_e, 2)``: C-contiguous int64 ``(i, j)``."""
    e = np.ascontiguousarray(edges, dtype=np.int64)
    return (np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1]))


def force_law(k, literal: bool, weights=None, T0: float = 0.0, T_sat=None, f_max=None) -> tuple:
    """``law`` group: conductivity ``k`` (edge or node array, float64), the form, optional
    weights ``(n_e,)`` and the saturation of closure S (None = off)."""
    return (np.ascontiguousarray(k, dtype=np.float64), bool(literal),
            _NO_ARRAY if weights is None else np.ascontiguousarray(weights, dtype=np.float64),
            weights is not None, float(T0), float(T_sat or 0.0), float(f_max or 0.0))


def tether_group(kappa=None, X=None, P_t=None) -> tuple:
    """``tether`` group: ``(True, kappa, X, P_t)``, or the off group when kappa is None."""
    if kappa is None:
        return (False, _NO_ARRAY, _NO_POINTS, _NO_POINTS)
    return (True, kappa, X, P_t)
