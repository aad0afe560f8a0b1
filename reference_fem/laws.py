"""Constitutive laws of the FEM references: linear, SVK, neo-Hookean (docs/FEM.md §2).

A law is an object with the first Piola-Kirchhoff stress ``first_pk(F)`` (Pa), the stored
energy density ``energy_density(F)`` (J/m^3) and the tangent moduli dP/dF; the vectorised
:class:`reference_fem.assembler.ElasticityAssembler` uses nothing else, so a new material is
a new subclass that registers itself with :func:`register_law` (no edit of the assembler or
of the Newton solver). All functions take deformation gradients ``F`` of shape ``(..., 3, 3)``
and are vectorised over the leading axes.

The tangent is given in the *structured isotropic* form

.. math::

    \\frac{\\partial P_{iJ}}{\\partial F_{kL}} = \\alpha\\, M_{iJ} M_{kL}
        + \\beta\\, M_{kJ} M_{iL} + \\delta_{ik} G_{JL} + B_{ik} \\delta_{JL},

(:class:`TangentTerms`; ``alpha``, ``beta`` scalars or ``(...,)`` arrays, ``M``, ``G``, ``B``
``(..., 3, 3)`` or None), which the assembler contracts with batched matrix products, or,
for a law that does not fit it, as the full fourth-order tensor ``moduli(F)`` ``(..., 3, 3,
3, 3)``; the base class builds ``moduli`` from the terms, so both paths can be compared.

- linear (small strain): eps = sym(F - I), P = lam tr(eps) I + 2 mu eps,
  W = lam/2 tr(eps)^2 + mu eps:eps; M = I, alpha = lam, beta = mu, G = mu I.
- SVK: E = (F^T F - I)/2, S = lam tr(E) I + 2 mu E, P = F S, W = lam/2 (tr E)^2 + mu E:E;
  M = F, alpha = lam, beta = mu, G = S, B = mu F F^T.
- compressible neo-Hookean: W = mu/2 (I1 - 3) - mu ln J + lam/2 (ln J)^2,
  P = mu (F - F^-T) + lam ln J F^-T; M = F^-T, alpha = lam, beta = mu - lam ln J, G = mu I.
  It has no compressive limit point: W -> inf as J -> 0.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from reference_fem.errors import ParameterError
from reference_fem.materials import Material, _mm33, det3, green_lagrange

__all__ = [
    "TangentTerms",
    "ConstitutiveLaw",
    "LinearLaw",
    "SaintVenantKirchhoff",
    "NeoHookean",
    "LAWS",
    "register_law",
    "get_law",
    "inv3",
]

#: name -> law class; filled by :func:`register_law`
LAWS: dict[str, type] = {}


def register_law(name: str):
    """Class decorator: make a :class:`ConstitutiveLaw` subclass selectable by ``name``."""

    def deco(cls):
        if name in LAWS and LAWS[name] is not cls:
            raise ParameterError(f"material law {name!r} is already registered")
        cls.name = name
        LAWS[name] = cls
        return cls

    return deco


def get_law(law, material: Material | None = None) -> ConstitutiveLaw:
    """A law instance from a registered name, a law class or a law instance.

    ``material`` (E, nu) is needed unless ``law`` is already an instance.
    """
    if isinstance(law, ConstitutiveLaw):
        return law
    if isinstance(law, str):
        if law not in LAWS:
            raise ParameterError(
                f"unknown material model {law!r}: choose one of {sorted(LAWS)}"
            )
        law = LAWS[law]
    if isinstance(law, type) and issubclass(law, ConstitutiveLaw):
        if not isinstance(material, Material):
            raise ParameterError(f"material law {law.__name__} needs a Material, got {material!r}")
        return law(material)
    raise ParameterError(f"material model must be a name, a law class or a law, got {law!r}")


def inv3(F: np.ndarray, J: np.ndarray | None = None) -> np.ndarray:
    """Batched 3x3 inverse by the adjugate, ``(..., 3, 3)``; ``J`` = det F if known."""
    J = det3(F) if J is None else J
    a = F
    cof = np.empty_like(F)
    cof[..., 0, 0] = a[..., 1, 1] * a[..., 2, 2] - a[..., 1, 2] * a[..., 2, 1]
    cof[..., 0, 1] = a[..., 0, 2] * a[..., 2, 1] - a[..., 0, 1] * a[..., 2, 2]
    cof[..., 0, 2] = a[..., 0, 1] * a[..., 1, 2] - a[..., 0, 2] * a[..., 1, 1]
    cof[..., 1, 0] = a[..., 1, 2] * a[..., 2, 0] - a[..., 1, 0] * a[..., 2, 2]
    cof[..., 1, 1] = a[..., 0, 0] * a[..., 2, 2] - a[..., 0, 2] * a[..., 2, 0]
    cof[..., 1, 2] = a[..., 0, 2] * a[..., 1, 0] - a[..., 0, 0] * a[..., 1, 2]
    cof[..., 2, 0] = a[..., 1, 0] * a[..., 2, 1] - a[..., 1, 1] * a[..., 2, 0]
    cof[..., 2, 1] = a[..., 0, 1] * a[..., 2, 0] - a[..., 0, 0] * a[..., 2, 1]
    cof[..., 2, 2] = a[..., 0, 0] * a[..., 1, 1] - a[..., 0, 1] * a[..., 1, 0]
    return cof / J[..., None, None]


@dataclass(frozen=True)
class TangentTerms:
    """dP/dF in the structured isotropic form of the module docstring (Pa).

    ``M`` (..., 3, 3) is required; ``alpha``, ``beta`` are floats or ``(...,)`` arrays;
    ``G`` and ``B`` are ``(..., 3, 3)`` or None (absent).
    """

    M: np.ndarray
    alpha: float | np.ndarray
    beta: float | np.ndarray
    G: np.ndarray | None = None
    B: np.ndarray | None = None

    def moduli(self) -> np.ndarray:
        """The full fourth-order tensor A_iJkL, shape ``(..., 3, 3, 3, 3)``."""
        M = self.M
        shape = M.shape[:-2]
        al = np.broadcast_to(np.asarray(self.alpha, dtype=np.float64), shape)
        be = np.broadcast_to(np.asarray(self.beta, dtype=np.float64), shape)
        A = al[..., None, None, None, None] * np.einsum("...ij,...kl->...ijkl", M, M)
        A += be[..., None, None, None, None] * np.einsum("...kj,...il->...ijkl", M, M)
        eye = np.eye(3)
        if self.G is not None:
            A += np.einsum("ik,...jl->...ijkl", eye, self.G)
        if self.B is not None:
            A += np.einsum("...ik,jl->...ijkl", self.B, eye)
        return A


class ConstitutiveLaw(ABC):
    """Base class of hyperelastic laws on a :class:`Material` (E, nu); see the module docstring.

    Subclasses implement :meth:`first_pk`, :meth:`energy_density` and either
    :meth:`tangent_terms` or :meth:`moduli` (a subclass with neither is a TypeError when it
    is defined). :meth:`evaluate` may return a dict of per-quadrature-point data (e.g. S)
    reused by the other methods of one iterate.
    """

    name = "abstract"
    #: True when W is finite at J -> 0 (nothing stops element inversion: SVK)
    has_compression_limit = False

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        base = ConstitutiveLaw
        if cls.tangent_terms is base.tangent_terms and cls.moduli is base.moduli:
            raise TypeError(f"{cls.__name__} defines neither tangent_terms nor moduli "
                            "(docs/FEM.md §2)")

    def __init__(self, material: Material):
        if not isinstance(material, Material):
            raise ParameterError(f"{type(self).__name__} needs a Material, got {material!r}")
        self.material = material
        self.lam, self.mu = material.lame

    def __repr__(self):
        return f"{type(self).__name__}({self.material!r})"

    def __eq__(self, other):
        return type(self) is type(other) and self.material == other.material

    def __hash__(self):
        return hash((type(self).__name__, self.material))

    def evaluate(self, F: np.ndarray) -> dict:
        """Per-point data of one iterate (default: nothing); passed back as ``data``."""
        return {}

    @abstractmethod
    def first_pk(self, F: np.ndarray, data: dict | None = None) -> np.ndarray:
        """First Piola-Kirchhoff stress P ``(..., 3, 3)`` (Pa)."""

    @abstractmethod
    def energy_density(self, F: np.ndarray, data: dict | None = None) -> np.ndarray:
        """Stored energy density W ``(...,)`` (J/m^3)."""

    def tangent_terms(self, F: np.ndarray, data: dict | None = None) -> TangentTerms | None:
        """The structured tangent, or None when the law gives only :meth:`moduli`."""
        return None

    def moduli(self, F: np.ndarray, data: dict | None = None) -> np.ndarray:
        """dP_iJ / dF_kL ``(..., 3, 3, 3, 3)`` (Pa), from :meth:`tangent_terms` unless a law
        overrides it (every law defines one of the two: ``__init_subclass__``)."""
        return self.tangent_terms(F, data).moduli()


@register_law("linear")
class LinearLaw(ConstitutiveLaw):
    """Small-strain isotropic elasticity written as a law of F (docs/FEM.md §1)."""

    def first_pk(self, F, data=None):
        eps = 0.5 * (F + np.swapaxes(F, -1, -2)) - np.eye(3)
        tr = np.trace(eps, axis1=-2, axis2=-1)
        return self.lam * tr[..., None, None] * np.eye(3) + 2.0 * self.mu * eps

    def energy_density(self, F, data=None):
        eps = 0.5 * (F + np.swapaxes(F, -1, -2)) - np.eye(3)
        tr = np.trace(eps, axis1=-2, axis2=-1)
        return 0.5 * self.lam * tr**2 + self.mu * np.einsum("...ij,...ij->...", eps, eps)

    def tangent_terms(self, F, data=None):
        eye = np.broadcast_to(np.eye(3), F.shape)
        return TangentTerms(M=eye, alpha=self.lam, beta=self.mu, G=self.mu * eye)


@register_law("svk")
class SaintVenantKirchhoff(ConstitutiveLaw):
    """St Venant-Kirchhoff (docs/FEM.md §2): S = lam tr(E) I + 2 mu E, P = F S."""

    has_compression_limit = True

    def evaluate(self, F):
        E = green_lagrange(F)
        tr = np.trace(E, axis1=-2, axis2=-1)
        S = self.lam * tr[..., None, None] * np.eye(3) + 2.0 * self.mu * E
        return {"E": E, "trE": tr, "S": S}

    def _data(self, F, data):
        return data if data and "S" in data else self.evaluate(F)

    def first_pk(self, F, data=None):
        return _mm33(F, self._data(F, data)["S"])

    def energy_density(self, F, data=None):
        d = self._data(F, data)
        return 0.5 * self.lam * d["trE"] ** 2 + self.mu * np.einsum("...ij,...ij->...", d["E"],
                                                                   d["E"])

    def tangent_terms(self, F, data=None):
        S = self._data(F, data)["S"]
        B = self.mu * _mm33(F, np.swapaxes(F, -1, -2))
        return TangentTerms(M=F, alpha=self.lam, beta=self.mu, G=S, B=B)


@register_law("neo_hookean")
class NeoHookean(ConstitutiveLaw):
    """Compressible neo-Hookean (docs/FEM.md §2; scikit-fem ex43):

    W = mu/2 (I1 - 3) - mu ln J + lam/2 (ln J)^2, P = mu (F - F^-T) + lam ln J F^-T,
    dP_iJ/dF_kL = mu d_ik d_JL + (mu - lam ln J) F^-1_Li F^-1_Jk + lam F^-1_Ji F^-1_Lk.

    Undefined for J <= 0 (NaN); the Newton line search keeps J > 0.
    """

    def evaluate(self, F):
        J = det3(F)
        with np.errstate(invalid="ignore", divide="ignore"):
            lnJ = np.log(J)
        FinvT = np.swapaxes(inv3(F, J), -1, -2)
        return {"J": J, "lnJ": lnJ, "FinvT": FinvT}

    def _data(self, F, data):
        return data if data and "FinvT" in data else self.evaluate(F)

    def first_pk(self, F, data=None):
        d = self._data(F, data)
        return self.mu * (F - d["FinvT"]) + self.lam * d["lnJ"][..., None, None] * d["FinvT"]

    def energy_density(self, F, data=None):
        d = self._data(F, data)
        I1 = np.einsum("...ij,...ij->...", F, F)
        return 0.5 * self.mu * (I1 - 3.0) - self.mu * d["lnJ"] + 0.5 * self.lam * d["lnJ"] ** 2

    def tangent_terms(self, F, data=None):
        d = self._data(F, data)
        eye = np.broadcast_to(np.eye(3), F.shape)
        return TangentTerms(M=d["FinvT"], alpha=self.lam, beta=self.mu - self.lam * d["lnJ"],
                            G=self.mu * eye)
