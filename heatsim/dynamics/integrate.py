"""Time integration of Eq. 20-22, automatic time step and runtime guards (MODEL_SPEC §4, §5).

Eq. 20 as printed: m_i a_i + gamma_i v_i + g_i = F_i. Forward Euler exactly as Eq. 22
(V and P both from step n), or symplectic Euler (P from V^{n+1}). Supports are pinned
(V = 0, P = X). All updates are in place on (n, 3) arrays.
"""

from __future__ import annotations

import numpy as np

from heatsim.errors import ParameterError, StabilityError, TimeStepError

try:  # numba is a declared dependency; the numpy path is the reference
    from numba import njit
except ImportError:  # pragma: no cover
    njit = None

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
    "StabilityGuard",
    "DriftDetector",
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
                                 f"(MODEL_SPEC §5); got {integrator!r}")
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
        raise ParameterError(
            f"damping: node {node} has m={m_[node]:.6g}, gamma={g_[node]:.6g}, "
            f"K={K_[node]:.6g}; {integrator} is unstable for every dt with gamma = 0 "
            f"(MODEL_SPEC §5); allowed range gamma > 0")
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
            f"(safety {safety}, MODEL_SPEC §5) at node {node}: m={m_[node]:.6g} kg, "
            f"gamma={g_[node]:.6g} N s/m, K={K_[node]:.6g} N/m")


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


def step_function(integrator: str):
    """The in-place update for `integrator` (§5, §8.19)."""
    if integrator == "forward_euler":
        return forward_euler_step
    if integrator == "symplectic_euler":
        return symplectic_euler_step
    raise ParameterError(f"integrator: allowed values {list(INTEGRATORS)} (MODEL_SPEC §5); "
                         f"got {integrator!r}")


def _fused_step_py(P, V, g, F, c, inv_m, gamma, dt, pinned, X, symplectic, R, v2):
    """Reference loop of `fused_step` (compiled by numba)."""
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


_fused_step_numba = None if njit is None else njit(cache=True, nogil=True)(_fused_step_py)


def fused_step(P, V, g, F, c, inv_m, gamma, dt, pinned, X, symplectic, R, v2, backend="numba"):
    """One Eq. 22 (or symplectic) step in place with the supports pinned, R = F - g and
    v2 = |V|^2 per node written, in one pass (numba) or with numpy (reference).

    P, V, g, X, R : (n, 3); F : (3,) force at node c; inv_m, gamma : (n,); pinned : (n,) bool.
    Returns the index of the fastest node, or -(k + 1) when node k has a NaN speed.
    """
    if backend == "numba" and _fused_step_numba is not None:
        return _fused_step_numba(P, V, g, F, c, inv_m, gamma, dt, pinned, X, symplectic, R, v2)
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


def _first_inverted_py(P, faces, n0):
    """First face whose normal turned against its rest normal (n_t . n_t0 < 0), or -1."""
    for f in range(faces.shape[0]):
        a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
        u0, u1, u2 = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
        v0, v1, v2 = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
        d = ((u1 * v2 - u2 * v1) * n0[f, 0] + (u2 * v0 - u0 * v2) * n0[f, 1]
             + (u0 * v1 - u1 * v0) * n0[f, 2])
        if d < 0.0:
            return f
    return -1


_first_inverted_numba = None if njit is None else njit(cache=True, nogil=True)(
    _first_inverted_py)


def _face_normals(P, faces):
    a = P[faces[:, 1]] - P[faces[:, 0]]
    b = P[faces[:, 2]] - P[faces[:, 0]]
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                     a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


class StabilityGuard:
    """Runtime guards of §5/§6: NaN/Inf, a node moving more than an edge length in one step,
    inverted faces (n_t . n_t0 < 0), kinetic-energy growth. Raises StabilityError(step, node).

    Parameters
    ----------
    X : (n, 3) rest points; faces : (m, 3) or None; L_min : minimum rest edge length;
    masses : (n,) or scalar; energy_growth : growth factor of the kinetic energy between two
    checks that trips (exponential blow-up, not the t^2 growth of a loaded start).
    """

    def __init__(self, X, faces, L_min, masses, energy_growth=1e4):
        self.faces = None if faces is None else np.asarray(faces, dtype=np.int64)
        self.L_min = float(L_min)
        self.masses = np.broadcast_to(np.asarray(masses, float), (len(X),))
        self.energy_growth = float(energy_growth)
        if self.faces is not None:
            self.n0 = self._normals(X)
        self._Ek_prev = None

    def reset(self):
        self._Ek_prev = None

    def _normals(self, P):
        return _face_normals(P, self.faces)

    def first_inverted(self, P) -> int:
        """Index of the first inverted face (n_t . n_t0 < 0), or -1."""
        if _first_inverted_numba is not None:
            return int(_first_inverted_numba(P, self.faces, self.n0))
        dots = np.einsum("ij,ij->i", self._normals(P), self.n0)
        bad = np.flatnonzero(dots < 0)
        return int(bad[0]) if bad.size else -1

    def check_motion(self, step, V, dt, v2=None, imax=None):
        """NaN/Inf and |V_i| dt > L_min (a node jumping an edge length). Every step.
        `v2`, `imax`: |V|^2 per node and the fastest node when already known."""
        if v2 is None:
            v2 = np.einsum("ij,ij->i", V, V)
            imax = None
        if imax is not None and imax < 0:
            node = -imax - 1
            raise StabilityError(f"non-finite velocity at node {node}, step {step} "
                                 f"(MODEL_SPEC §5)", step=step, node=node)
        vmax2 = v2[imax] if imax is not None else v2.max()
        if not np.isfinite(vmax2):
            node = int(np.flatnonzero(~np.isfinite(v2))[0])
            raise StabilityError(f"non-finite velocity at node {node}, step {step} "
                                 f"(MODEL_SPEC §5)", step=step, node=node)
        if vmax2 * dt * dt > self.L_min**2:
            node = int(np.argmax(v2))
            raise StabilityError(
                f"node {node} moves {np.sqrt(vmax2) * dt:.3g} m in one step at step {step}, "
                f"more than the edge length {self.L_min:.3g} m (dt={dt:.3g} s; MODEL_SPEC §5)",
                step=step, node=node)
        return v2

    def check_state(self, step, P, v2, dt=None):
        """Inverted faces and kinetic-energy growth (every guard_every steps). Growth counts
        only above the floor 1/2 sum m (1e-3 L_min/dt)^2 (a load change after a rest phase
        multiplies a tiny energy by a large factor legitimately)."""
        if not np.isfinite(P.sum()):
            node = int(np.flatnonzero(~np.isfinite(P).all(axis=1))[0])
            raise StabilityError(f"non-finite position at node {node}, step {step}",
                                 step=step, node=node)
        if self.faces is not None:
            face = self.first_inverted(P)
            if face >= 0:
                node = int(self.faces[face, 0])
                raise StabilityError(
                    f"face {face} (nodes {self.faces[face].tolist()}) inverted at step {step} "
                    f"(n_t . n_t0 < 0, MODEL_SPEC §6)", step=step, node=node)
        Ek = 0.5 * float(np.dot(self.masses, v2))
        prev = self._Ek_prev
        self._Ek_prev = Ek
        floor = 0.0 if dt is None else 0.5 * float(self.masses.sum()) * (1e-3 * self.L_min
                                                                           / dt) ** 2
        if prev is not None and prev > 0 and Ek > floor and Ek > self.energy_growth * prev:
            node = int(np.argmax(self.masses * v2))
            raise StabilityError(
                f"kinetic energy grew by {Ek / prev:.3g}x between guard checks at step {step} "
                f"(limit {self.energy_growth:g}x, MODEL_SPEC §5); fastest node {node}",
                step=step, node=node)


class DriftDetector:
    """Flags a mean speed that does not decay over a constant-load phase (§3 F3, §4 L).

    Feed the mean |V| over the free nodes each step of a hold phase (`add`); `drifting`
    splits the samples into `windows` windows and reports whether the last window's mean is
    at least `ratio` times the previous window's mean while above the rest threshold.
    """

    def __init__(self, windows: int = 4, ratio: float = 0.5, rest_speed: float = 0.0):
        self.windows, self.ratio, self.rest_speed = windows, ratio, rest_speed
        self.samples: list[float] = []

    def reset(self):
        self.samples = []

    def add(self, mean_speed: float):
        self.samples.append(mean_speed)

    def window_means(self) -> np.ndarray:
        s = np.asarray(self.samples, dtype=float)
        if len(s) < 2 * self.windows:
            return np.zeros(0)
        return np.array([w.mean() for w in np.array_split(s, self.windows)])

    @property
    def drifting(self) -> bool:
        w = self.window_means()
        if w.size < 2:
            return False
        return bool(w[-1] > self.rest_speed and w[-1] >= self.ratio * w[-2])
