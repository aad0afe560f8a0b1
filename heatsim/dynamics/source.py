"""Heat source at the contact node from the external force (Eq. 4-8, docs/MODEL.md §4 A, §8.7-10).

The external work is turned into heat at the contact point, q = F S / A_c (Eq. 4), with the
contact displacement S deduced from Hooke's law (Eq. 6-8) through the rigid-punch compliance
K_H = 2 r_c E / (1 - nu^2), r_c = sqrt(A_c / pi) (default), taken from the current contact
displacement (self-consistent), or replaced by the Eq. 5 energy density h F^2 / (2 E A_c^2).
"""

from __future__ import annotations

import math

import numpy as np

from heatsim.errors import ParameterError

__all__ = [
    "punch_stiffness",
    "contact_area",
    "source_magnitude",
    "signed_source",
    "is_compressive",
    "ContactSource",
    "SOURCE_LAWS",
    "SIGNS",
]

SOURCE_LAWS = ("hooke", "self_consistent", "energy")
SIGNS = ("work", "literal")


def punch_stiffness(young: float, poisson: float, A_c: float) -> float:
    """Rigid flat-punch stiffness K_H = 2 r_c E / (1 - nu^2), r_c = sqrt(A_c/pi) (§4 A), N/m."""
    if not (A_c > 0):
        raise ParameterError(f"contact area A_c: allowed range (0, inf); got {A_c!r}")
    r_c = math.sqrt(A_c / math.pi)
    return 2.0 * r_c * young / (1.0 - poisson**2)


def contact_area(areas: np.ndarray, X: np.ndarray, contact: int,
                 contact_radius: float | None = None) -> float:
    """Loaded area A_c (Eq. 4, §8.8), m^2.

    None: the control area of the contact node; otherwise the sum of the control areas of the
    nodes within `contact_radius` of the contact node (rest positions `X`, shape (n, 3)).
    """
    if contact_radius is None:
        return float(areas[contact])
    d = np.linalg.norm(X - X[contact], axis=1)
    return float(areas[d <= contact_radius].sum())


def is_compressive(direction: np.ndarray, normal_c: np.ndarray) -> bool:
    """True when the load direction points into the body (F . n_c <= 0, §3 F4)."""
    return float(np.dot(direction, normal_c)) <= 0.0


def source_magnitude(law: str, F_mag: float, A_c: float, K_H: float, *,
                     S_contact: float | None = None, young: float | None = None,
                     thickness: float | None = None) -> float:
    """|q_c| in W/m^2-equivalent (source per area per pseudo-time, §8.6) for |F| = `F_mag`.

    - ``"hooke"`` (Eq. 4 with Eq. 6-8): S_H = |F|/K_H, |q_c| = |F| S_H / A_c.
    - ``"self_consistent"`` (§8.7): S = |(P_c - X_c) . F_hat| given as `S_contact`,
      |q_c| = |F| S / A_c.
    - ``"energy"`` (Eq. 5, §8.9): |q_c| = h |F|^2 / (2 E A_c^2), thickness h.
    """
    if law == "hooke":
        return F_mag * (F_mag / K_H) / A_c
    if law == "self_consistent":
        if S_contact is None:
            raise ParameterError("source 'self_consistent' needs the contact displacement S")
        return F_mag * abs(S_contact) / A_c
    if law == "energy":
        return thickness * F_mag**2 / (2.0 * young * A_c**2)
    raise ParameterError(f"source: allowed values {list(SOURCE_LAWS)} (docs/MODEL.md §4); "
                         f"got {law!r}")


def signed_source(magnitude: float, sign: str, compressive: bool) -> float:
    """Apply the sign convention (§3 F4, §8.10).

    ``"work"``: q >= 0 for compression and tension (the work of the force is positive).
    ``"literal"``: the seed's convention, a source for compression and a sink for tension.
    """
    if sign == "work":
        return magnitude
    if sign == "literal":
        return magnitude if compressive else -magnitude
    raise ParameterError(f"sign: allowed values {list(SIGNS)} (docs/MODEL.md §8.10); got {sign!r}")


class ContactSource:
    """q_c at the contact node for a contact force F (Eq. 4-8; §4, §8.7-10): the options
    ``source`` (law) and ``sign`` bound to one contact.

    Parameters
    ----------
    law : "hooke" | "self_consistent" | "energy"; sign : "work" | "literal"
    A_c : loaded area (m^2); K_H : punch stiffness (N/m)
    contact : the contact node c; X_c : (3,) its rest position (m); n_c : (3,) its rest normal
    young : E (Pa); thickness : h (m) of the Eq. 5 source

    ``source(F_vec, F_mag, P)`` is cached on the force vector for the laws that do not depend
    on the state (a constant load costs nothing per step); ``many(F_vecs, F_mags)`` is its
    vectorised twin over a batch of forces for those laws (``state_free``), with the same
    floating-point operations per force.
    """

    def __init__(self, law: str, sign: str, A_c: float, K_H: float, contact: int, X_c, n_c,
                 young: float, thickness: float):
        self.law, self.sign = law, sign
        self.contact = int(contact)
        self.A_c, self.K_H = float(A_c), float(K_H)
        self.X_c = np.asarray(X_c, dtype=float)
        self.n_c = np.asarray(n_c, dtype=float)
        self.young, self.thickness = young, thickness
        self._key, self._val = None, 0.0

    def displacement(self, F_mag: float) -> float:
        """S_H = |F| / K_H (m), the contact displacement of Eq. 6-8 (§4 A)."""
        return F_mag / self.K_H

    def __call__(self, F_vec, F_mag: float, P) -> float:
        """q_c (per area) for the contact force F_vec (3,) with |F| = F_mag on positions P."""
        if F_mag == 0.0:
            return 0.0
        state_free = self.law != "self_consistent"
        if state_free:
            key = (F_vec[0], F_vec[1], F_vec[2])
            if key == self._key:
                return self._val
            self._key = None
        F_hat = F_vec / F_mag
        S = None
        if not state_free:
            S = float(np.dot(P[self.contact] - self.X_c, F_hat))
        mag = source_magnitude(self.law, F_mag, self.A_c, self.K_H, S_contact=S,
                               young=self.young, thickness=self.thickness)
        q = signed_source(mag, self.sign, is_compressive(F_hat, self.n_c))
        if state_free:
            self._key, self._val = key, q
        return q

    @property
    def state_free(self) -> bool:
        """True when q_c depends on the force only (not on the positions)."""
        return self.law != "self_consistent"

    def many(self, F_vecs, F_mags) -> np.ndarray:
        """q_c (k,) for the forces F_vecs (k, 3) with |F| = F_mags (k,): ``__call__`` row by
        row (the same operations, so the same bits), for the state-free laws only."""
        if not self.state_free:
            raise ParameterError(f"source {self.law!r}: depends on the state; allowed for "
                                 f"many(): {[x for x in SOURCE_LAWS if x != 'self_consistent']}")
        F_mags = np.asarray(F_mags, dtype=float)
        nz = F_mags != 0.0
        safe = np.where(nz, F_mags, 1.0)
        if self.law == "hooke":
            mag = source_magnitude(self.law, safe, self.A_c, self.K_H)
        else:  # F**2 of a Python float is libm's pow, not always F*F: element by element
            mag = np.array([source_magnitude(self.law, float(f), self.A_c, self.K_H,
                                             young=self.young, thickness=self.thickness)
                            for f in safe])
        if self.sign == "literal":
            F_hat = np.asarray(F_vecs, dtype=float) / safe[:, None]
            mag = np.where(np.vecdot(F_hat, self.n_c) <= 0.0, mag, -mag)
        else:
            signed_source(1.0, self.sign, True)  # validates the sign option
        return np.where(nz, mag, 0.0)

    def estimate(self, F_vec, F_mag: float) -> float:
        """q_c for the time-step bound (§5): the Hooke value when the law depends on the state
        (self-consistent), else the source of F on the rest geometry."""
        if self.law == "self_consistent":
            return source_magnitude("hooke", F_mag, self.A_c, self.K_H)
        return self(F_vec, F_mag, None)
