"""Runtime guards of the stepping (docs/MODEL.md §3 F3, §4 L, §5, §6).

`StabilityGuard` raises StabilityError(step, node) on NaN/Inf, a node moving more than an edge
length in one step, an inverted face (``heatsim._compiled.guards``, one pass) or kinetic-energy
growth; `DriftDetector` flags a mean speed that does not decay over a hold (closure drift).
"""

from __future__ import annotations

import numpy as np

from heatsim._compiled.guards import face_normals, inverted_face
from heatsim.errors import StabilityError

__all__ = ["StabilityGuard", "DriftDetector"]


class StabilityGuard:
    """Runtime guards of §5/§6: NaN/Inf, a node moving more than an edge length in one step,
    inverted faces (n_t . n_t0 < 0), kinetic-energy growth. Raises StabilityError(step, node).

    Parameters
    ----------
    X : (n, 3) rest points; faces : (m, 3) or None; L_min : minimum rest edge length;
    masses : (n,) or scalar; energy_growth : growth factor of the kinetic energy between two
    checks that trips (exponential blow-up, not the t^2 growth of a loaded start);
    backend : "numba" (the compiled inverted-face pass, default) | "numpy" (its twin).
    """

    def __init__(self, X, faces, L_min, masses, energy_growth=1e4, backend="numba"):
        self.backend = backend
        self.faces = None if faces is None else np.ascontiguousarray(faces, dtype=np.int64)
        self.L_min = float(L_min)
        self.masses = np.broadcast_to(np.asarray(masses, float), (len(X),))
        self.energy_growth = float(energy_growth)
        if self.faces is not None:
            self.n0 = self._normals(X)
        self._Ek_prev = None

    def reset(self):
        self._Ek_prev = None

    @property
    def energy_prev(self):
        """Kinetic energy at the last state check (J), None before the first: the reference of
        the growth test. Settable, for a stepper that runs the checks itself (the fused
        kernel's batches, ``heatsim.model.simulate``)."""
        return self._Ek_prev

    @energy_prev.setter
    def energy_prev(self, value):
        self._Ek_prev = None if value is None else float(value)

    def energy_floor(self, dt) -> float:
        """The growth test's floor 1/2 sum m (1e-3 L_min/dt)^2 (J) for the step dt (s)."""
        return 0.5 * float(self.masses.sum()) * (1e-3 * self.L_min / dt) ** 2

    def _normals(self, P):
        return face_normals(P, self.faces)

    def first_inverted(self, P) -> int:
        """Index of the first inverted face (n_t . n_t0 < 0, §6), or -1."""
        return inverted_face(P, self.faces, self.n0, self.backend)

    def check_motion(self, step, V, dt, v2=None, imax=None):
        """NaN/Inf and |V_i| dt > L_min (a node jumping an edge length). Every step.
        `v2`, `imax`: |V|^2 per node and the fastest node when already known."""
        if v2 is None:
            v2 = np.einsum("ij,ij->i", V, V)
            imax = None
        if imax is not None and imax < 0:
            node = -imax - 1
            raise StabilityError(f"non-finite velocity at node {node}, step {step} "
                                 f"(docs/MODEL.md §5)", step=step, node=node)
        vmax2 = v2[imax] if imax is not None else v2.max()
        if not np.isfinite(vmax2):
            node = int(np.flatnonzero(~np.isfinite(v2))[0])
            raise StabilityError(f"non-finite velocity at node {node}, step {step} "
                                 f"(docs/MODEL.md §5)", step=step, node=node)
        if vmax2 * dt * dt > self.L_min**2:
            node = int(np.argmax(v2))
            raise StabilityError(
                f"node {node} moves {np.sqrt(vmax2) * dt:.3g} m in one step at step {step}, "
                f"more than the edge length {self.L_min:.3g} m (dt={dt:.3g} s; docs/MODEL.md §5)",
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
                    f"(n_t . n_t0 < 0, docs/MODEL.md §6)", step=step, node=node)
        Ek = 0.5 * float(np.dot(self.masses, v2))
        prev = self._Ek_prev
        self._Ek_prev = Ek
        floor = 0.0 if dt is None else self.energy_floor(dt)
        if prev is not None and prev > 0 and Ek > floor and Ek > self.energy_growth * prev:
            node = int(np.argmax(self.masses * v2))
            raise StabilityError(
                f"kinetic energy grew by {Ek / prev:.3g}x between guard checks at step {step} "
                f"(limit {self.energy_growth:g}x, docs/MODEL.md §5); fastest node {node}",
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
