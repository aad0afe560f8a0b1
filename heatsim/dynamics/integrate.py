"""Time integration of Eq. 20-22, the automatic time step, the equilibrium test (docs/MODEL.md §5).

Eq. 20 as printed: m_i a_i + gamma_i v_i + g_i = F_i. Forward Euler exactly as Eq. 22
(V and P both from step n), or symplectic Euler (P from V^{n+1}). Supports are pinned
(V = 0, P = X). All updates are in place on (n, 3) arrays; the node updates themselves live
in ``heatsim._compiled.steps`` (compiled pass and numpy twins). The runtime guards are in
``heatsim.dynamics.guards``.
"""

from __future__ import annotations

import numpy as np

from heatsim._compiled import steps as compiled
from heatsim._compiled.steps import forward_euler_step, symplectic_euler_step
from heatsim.errors import ParameterError, TimeStepError

__all__ = [
    "INTEGRATORS",
    "node_time_step_bounds",
    "stable_time_step",
    "check_time_step",
    "forward_euler_step",
    "symplectic_euler_step",
    "step_function",
    "fused_step",
    "equilibrium_reached",
]

INTEGRATORS = ("forward_euler", "symplectic_euler")


def node_time_step_bounds(m, gamma, K, integrator: str = "forward_euler",
                          safety: float = 0.9) -> np.ndarray:
    """Per-node stable Delta t of a damped oscillator m, gamma, K (§5), shape (n,).

    Forward Euler (Eq. 22): underdamped (gamma^2 < 4 m K): dt <= theta gamma / K; otherwise
    dt <= theta (gamma - sqrt(gamma^2 - 4 m K)) / K = theta 4m / (gamma + sqrt(...)), -> 2m/gamma
    as K -> 0. gamma = 0 gives 0 (unstable for any dt). Symplectic Euler:
    dt <= theta min(2m/gamma, (sqrt(gamma^2 + 4mK) - gamma)/K).
    Written in the cancellation-free forms; K = 0 is allowed.
    """
    m, gamma, K = np.broadcast_arrays(np.asarray(m, float), np.asarray(gamma, float),
                                      np.asarray(K, float))
    with np.errstate(divide="ignore", invalid="ignore"):
        if integrator == "forward_euler":
            disc = gamma**2 - 4.0 * m * K
            under = disc < 0
            over = 4.0 * m / (gamma + np.sqrt(np.where(under, 0.0, disc)))
            bound = np.where(under, gamma / np.where(K > 0, K, 1.0), over)
            bound = np.where(gamma > 0, bound, 0.0)
        elif integrator == "symplectic_euler":
            b1 = np.where(gamma > 0, 2.0 * m / np.where(gamma > 0, gamma, 1.0), np.inf)
            b2 = 4.0 * m / (np.sqrt(gamma**2 + 4.0 * m * K) + gamma)
            bound = np.minimum(b1, b2)
        else:
            raise ParameterError(f"integrator: allowed values {list(INTEGRATORS)} "
                                 f"(docs/MODEL.md §5); got {integrator!r}")
    return safety * bound


def stable_time_step(m, gamma, K, free: np.ndarray, integrator: str = "forward_euler",
                     safety: float = 0.9, V: np.ndarray | None = None, L_min: float | None = None,
                     speed_fraction: float = 0.1) -> tuple[float, int, str]:
    """Automatic Delta t (§5): the smallest per-node bound over the free nodes, and the speed
    limit |V_i| dt <= speed_fraction L_min. Returns (dt, node, which) with which in
    {"mechanics", "speed"}. Raises ParameterError when no positive step exists (gamma = 0).
    """
    m_, g_, K_ = (np.broadcast_to(np.asarray(a, float), free.shape) for a in (m, gamma, K))
    b = node_time_step_bounds(m_[free], g_[free], K_[free], integrator, safety)
    idx = np.flatnonzero(free)
    k = int(np.argmin(b))
    dt, node, which = float(b[k]), int(idx[k]), "mechanics"
    if not dt > 0:
        if g_[node] > 0:  # the bound underflowed: m too small against gamma and K
            raise ParameterError(
                f"mass: node {node} has m={m_[node]:.6g} kg, gamma={g_[node]:.6g}, "
                f"K={K_[node]:.6g}; its stable time step underflows to 0 (docs/MODEL.md §5); "
                "allowed: a mass that keeps m / gamma and m / K representable (> 1e-300 s)")
        raise ParameterError(
            f"damping: node {node} has m={m_[node]:.6g}, gamma={g_[node]:.6g}, "
            f"K={K_[node]:.6g}; {integrator} is unstable for every dt with gamma = 0 "
            f"(docs/MODEL.md §5); allowed range gamma > 0")
    if V is not None and L_min is not None:
        v2 = np.einsum("ij,ij->i", V, V)
        vmax = float(np.sqrt(v2.max())) if v2.size else 0.0
        if vmax > 0 and speed_fraction * L_min / vmax < dt:
            dt, node, which = speed_fraction * L_min / vmax, int(np.argmax(v2)), "speed"
    if not np.isfinite(dt):
        raise ParameterError("dt: no finite stability bound (gamma = 0 and K = 0); give dt")
    return dt, node, which


def check_time_step(dt: float, m, gamma, K, free: np.ndarray,
                    integrator: str = "forward_euler", safety: float = 0.9) -> None:
    """Reject a requested dt above the §5 bound with TimeStepError naming node, m, gamma, K."""
    m_, g_, K_ = (np.broadcast_to(np.asarray(a, float), free.shape) for a in (m, gamma, K))
    b = np.full(free.shape, np.inf)
    b[free] = node_time_step_bounds(m_[free], g_[free], K_[free], integrator, safety)
    bad = np.flatnonzero(dt > b)
    if bad.size:
        node = int(bad[np.argmin(b[bad])])
        raise TimeStepError(
            f"dt={dt:.6g} s exceeds the {integrator} stability bound {b[node]:.6g} s "
            f"(safety {safety}, docs/MODEL.md §5) at node {node}: m={m_[node]:.6g} kg, "
            f"gamma={g_[node]:.6g} N s/m, K={K_[node]:.6g} N/m")


def step_function(integrator: str):
    """The in-place update for `integrator` (§5, §8.19)."""
    if integrator == "forward_euler":
        return forward_euler_step
    if integrator == "symplectic_euler":
        return symplectic_euler_step
    raise ParameterError(f"integrator: allowed values {list(INTEGRATORS)} (docs/MODEL.md §5); "
                         f"got {integrator!r}")


def fused_step(P, V, g, F, c, inv_m, gamma, dt, pinned, X, symplectic, R, v2, backend="numba"):
    """One Eq. 22 (or symplectic) step in place with the supports pinned, R = F - g and
    v2 = |V|^2 per node written, in one compiled pass (``heatsim._compiled.steps.point_update``)
    or by its numpy twin (``backend="numpy"``, the reference).

    P, V, g, X, R : (n, 3); F : (3,) force at node c; inv_m, gamma : (n,); pinned : (n,) bool.
    Returns the index of the fastest node, or -(k + 1) when node k has a NaN speed.
    """
    state, nodes, load = (P, V, g, R, v2), (X, inv_m, gamma, pinned, symplectic), (c, F, dt)
    if backend == "numba" and compiled.HAVE_NUMBA:
        return compiled.point_update(state, nodes, load)
    return compiled.point_update_numpy(state, nodes, load)


def equilibrium_reached(residual: np.ndarray, V: np.ndarray, dt: float, free: np.ndarray,
                        F_mag: float, L_bar: float, force_tol: float = 1e-6,
                        motion_tol: float = 1e-8) -> bool:
    """§4: max_i |F_i - g_i| <= force_tol |F| and max_i |V_i| dt <= motion_tol Lbar (free nodes).

    `residual` is F - g (n, 3); `free` a boolean mask of the nodes that count.
    """
    r2 = np.einsum("ij,ij->i", residual[free], residual[free])
    if r2.size and float(np.sqrt(r2.max())) > force_tol * F_mag:
        return False
    v2 = np.einsum("ij,ij->i", V[free], V[free])
    return not (v2.size and float(np.sqrt(v2.max())) * dt > motion_tol * L_bar)


