"""Isotropic materials: E, nu, SVK stresses, SVK and neo-Hookean closed forms (docs/FEM.md §1-4).

.. math::

    E = \\tfrac12 (F^T F - I), \\quad S = \\lambda\\,\\mathrm{tr}(E) I + 2\\mu E, \\quad P = F S,
    \\quad W = \\tfrac{\\lambda}{2} (\\mathrm{tr} E)^2 + \\mu E:E.

Stress functions take deformation gradients of shape ``(..., 3, 3)`` and are vectorised over
the leading axes. The closed forms of docs/FEM.md §4 (uniaxial bar, hydrostatic dead pressure)
live here too, so the tests and the solver share one statement of them; so do the
neo-Hookean closed forms (docs/FEM.md §4): hydrostatic F = alpha I under dead pressure p,

.. math::

    P = \\frac{\\mu (\\alpha^2 - 1) + 3 \\lambda \\ln\\alpha}{\\alpha} I = -p I,

and uniaxial stress with free lateral faces, F = diag(l1, l2, l2): P22 = 0 gives
mu (l2^2 - 1) + lam ln(l1 l2^2) = 0 (one root, the left side increases with l2), then
P11 = mu (l1 - 1/l1) + lam ln(l1 l2^2) / l1.

The constitutive laws used by the solvers are :mod:`reference_fem.laws`; the vectorised
assembler is :mod:`reference_fem.assembler`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reference_fem.errors import ParameterError

__all__ = [
    "Material",
    "green_lagrange",
    "svk_second_pk",
    "svk_first_pk",
    "svk_energy_density",
    "svk_uniaxial_stress",
    "svk_uniaxial_lateral_stretch",
    "svk_hydrostatic_stretch",
    "neo_hookean_hydrostatic_stretch",
    "neo_hookean_uniaxial_lateral_stretch",
    "neo_hookean_uniaxial_stress",
    "ElasticityAssembler",  # noqa: F822  (PEP 562, from reference_fem.assembler)
]


@dataclass(frozen=True)
class Material:
    """Isotropic elastic material.

    Attributes
    ----------
    E : float
        Young's modulus (Pa), > 0.
    nu : float
        Poisson's ratio, in (-1, 0.5).
    """

    E: float
    nu: float

    def __post_init__(self):
        if not (np.isfinite(self.E) and self.E > 0):
            raise ParameterError(f"Material.E must be > 0 Pa, got {self.E}")
        if not (np.isfinite(self.nu) and -1.0 < self.nu < 0.5):
            raise ParameterError(f"Material.nu must lie in (-1, 0.5), got {self.nu}")

    @property
    def lame(self) -> tuple[float, float]:
        """Lamé parameters ``(lambda, mu)`` in Pa (skfem.models.elasticity.lame_parameters)."""
        lam = self.E * self.nu / ((1.0 + self.nu) * (1.0 - 2.0 * self.nu))
        mu = self.E / (2.0 * (1.0 + self.nu))
        return lam, mu

    @property
    def bulk_modulus(self) -> float:
        """K = lambda + 2 mu / 3 (Pa)."""
        lam, mu = self.lame
        return lam + 2.0 * mu / 3.0


def _mm33(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Batched 3x3 product A B over leading axes (faster than matmul for many 3x3 blocks)."""
    return (A[..., :, 0, None] * B[..., None, 0, :] + A[..., :, 1, None] * B[..., None, 1, :]
            + A[..., :, 2, None] * B[..., None, 2, :])


def det3(F: np.ndarray) -> np.ndarray:
    """Batched 3x3 determinant by the explicit formula, shape ``F.shape[:-2]``."""
    return (F[..., 0, 0] * (F[..., 1, 1] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 1])
            - F[..., 0, 1] * (F[..., 1, 0] * F[..., 2, 2] - F[..., 1, 2] * F[..., 2, 0])
            + F[..., 0, 2] * (F[..., 1, 0] * F[..., 2, 1] - F[..., 1, 1] * F[..., 2, 0]))


def green_lagrange(F: np.ndarray) -> np.ndarray:
    """E = (F^T F - I) / 2 for ``F`` of shape ``(..., 3, 3)``."""
    return 0.5 * (_mm33(np.swapaxes(F, -1, -2), F) - np.eye(3))


def svk_second_pk(F: np.ndarray, material: Material) -> np.ndarray:
    """Second Piola-Kirchhoff stress S (Pa), shape ``(..., 3, 3)``."""
    lam, mu = material.lame
    E = green_lagrange(F)
    tr = np.trace(E, axis1=-2, axis2=-1)
    return lam * tr[..., None, None] * np.eye(3) + 2.0 * mu * E


def svk_first_pk(F: np.ndarray, material: Material) -> np.ndarray:
    """First Piola-Kirchhoff stress P = F S (Pa), shape ``(..., 3, 3)``."""
    return _mm33(F, svk_second_pk(F, material))


def svk_energy_density(F: np.ndarray, material: Material) -> np.ndarray:
    """Stored energy W (J/m^3), shape ``F.shape[:-2]``."""
    lam, mu = material.lame
    E = green_lagrange(F)
    tr = np.trace(E, axis1=-2, axis2=-1)
    return 0.5 * lam * tr**2 + mu * np.einsum("...ij,...ij->...", E, E)


def svk_uniaxial_stress(stretch, material: Material):
    """Uniaxial SVK nominal stress with free lateral faces: P11 = (E/2) l (l^2 - 1) (Pa).

    docs/FEM.md §2: S22 = 0 gives E22 = -nu E11 exactly, so S11 = E_Y E11. Peaks in compression
    at l = 1/sqrt(3) with |P11| = E/(3 sqrt 3).
    """
    lam1 = np.asarray(stretch, dtype=np.float64)
    return 0.5 * material.E * lam1 * (lam1**2 - 1.0)


def svk_uniaxial_lateral_stretch(stretch, material: Material):
    """Lateral stretch of the uniaxial SVK bar: l2 = sqrt(1 - nu (l1^2 - 1)) (docs/FEM.md §2)."""
    lam1 = np.asarray(stretch, dtype=np.float64)
    return np.sqrt(1.0 - material.nu * (lam1**2 - 1.0))


def svk_hydrostatic_stretch(pressure: float, material: Material) -> float:
    """Stretch alpha of an SVK body under dead pressure p (Pa, > 0 compresses).

    Solves (3K/2) alpha (alpha^2 - 1) = -p on the stable branch alpha > 1/sqrt(3)
    (docs/FEM.md §4). No solution exists for p > K/sqrt(3): ParameterError.
    """
    K = material.bulk_modulus
    if pressure > K / np.sqrt(3.0):
        raise ParameterError(
            f"dead pressure {pressure:.6g} Pa exceeds the SVK limit K/sqrt(3) = "
            f"{K / np.sqrt(3.0):.6g} Pa: no hydrostatic equilibrium"
        )
    roots = np.roots([1.5 * K, 0.0, -1.5 * K, pressure])
    real = roots[np.abs(roots.imag) < 1e-9].real
    return float(real[real >= 1.0 / np.sqrt(3.0) - 1e-12].max())


def _increasing_root(f, lo: float, hi: float) -> float:
    """Root of an increasing scalar function on (lo, hi), bracket widened upward if needed."""
    from scipy.optimize import brentq

    with np.errstate(divide="ignore"):
        while f(hi) < 0:
            lo, hi = hi, 2.0 * hi
        return float(brentq(f, lo, hi, xtol=1e-15, rtol=1e-15, maxiter=500))


def neo_hookean_hydrostatic_stretch(pressure: float, material: Material) -> float:
    """Stretch alpha of a neo-Hookean body under dead pressure p (Pa, > 0 compresses).

    Solves mu (alpha^2 - 1) + 3 lam ln(alpha) + p alpha = 0 (module docstring). For p >= 0
    the left side increases with alpha on (0, 1], so the root is unique; in tension the
    smallest root above 1 is returned (unique while p > -2 sqrt(6 lam mu)).
    """
    lam, mu = material.lame

    def f(a):
        return mu * (a * a - 1.0) + 3.0 * lam * np.log(a) + pressure * a

    if pressure >= 0:
        return _increasing_root(f, 1e-300, 1.0) if pressure > 0 else 1.0
    return _increasing_root(f, 1.0, 2.0)


def neo_hookean_uniaxial_lateral_stretch(stretch, material: Material):
    """Lateral stretch l2 of the uniaxial neo-Hookean bar: mu (l2^2 - 1) + lam ln(l1 l2^2) = 0."""
    lam, mu = material.lame
    l1 = np.asarray(stretch, dtype=np.float64)
    out = np.empty(l1.shape)
    for idx, s in np.ndenumerate(l1):  # scalar root per requested stretch (not a mesh loop)
        out[idx] = _increasing_root(
            lambda x, s=s: mu * (x * x - 1.0) + lam * np.log(s * x * x), 1e-300, 2.0
        )
    return out if out.ndim else float(out)


def neo_hookean_uniaxial_stress(stretch, material: Material):
    """Nominal stress P11 (Pa) of the uniaxial neo-Hookean bar with free lateral faces."""
    lam, mu = material.lame
    l1 = np.asarray(stretch, dtype=np.float64)
    l2 = neo_hookean_uniaxial_lateral_stretch(l1, material)
    return mu * (l1 - 1.0 / l1) + lam * np.log(l1 * l2 * l2) / l1
