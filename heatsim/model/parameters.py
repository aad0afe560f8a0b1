"""Physical parameters and model options of the heat-analogy model, validated on the way in.

`ModelParameters` holds the material and tissue constants (SI units); `ModelOptions` holds
every switch that resolves an ambiguity of the paper (docs/MODEL.md §4, §5, §8). Both are frozen
dataclasses; a bad value raises `heatsim.errors.ParameterError` naming the key, the allowed
values or range, and the value given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any

import numpy as np

from heatsim.errors import ParameterError

__all__ = ["ModelParameters", "ModelOptions", "OPTION_TABLE"]


def _check_positive(key: str, value, *, allow_zero: bool = False, allow_none: bool = False):
    """Validate a positive scalar or array; return it as float or float64 array."""
    if value is None:
        if allow_none:
            return None
        raise ParameterError(f"{key}: must be given (a positive number); got None")
    arr = np.asarray(value, dtype=float)
    if arr.ndim > 1:
        raise ParameterError(f"{key}: must be a scalar or a (n,) array; got shape {arr.shape}")
    bad = ~np.isfinite(arr) | ((arr < 0) if allow_zero else (arr <= 0))
    if np.any(bad):
        idx = int(np.flatnonzero(np.atleast_1d(bad))[0])
        rng = "[0, inf)" if allow_zero else "(0, inf)"
        v = float(np.atleast_1d(arr)[idx])
        where = f"[{idx}]" if arr.ndim == 1 else ""
        raise ParameterError(f"{key}{where}: allowed range {rng}; got {v!r}")
    if arr.ndim == 0:
        return float(arr)
    out = np.array(arr, dtype=np.float64, order="C", copy=True)  # own the data: frozen below
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class ModelParameters:
    """Physical constants of the model (SI units; docs/MODEL.md §1, §4, §8).

    Attributes
    ----------
    mass : float or (n,) array
        Node mass m_i in kg (Eq. 20). Ignored when `areal_density` is given.
    areal_density : float or None
        rho_A in kg/m^2; when given, m_i = rho_A A_i with A_i the rest control area (§8.2).
    damping : float or (n,) array
        Absolute damping gamma_i in N s/m (Eq. 20, §8.22). Must be > 0 for forward Euler (§5).
    conductivity : float or (n,) array
        Heat conductivity k or k_i (Eq. 1-2, 10, 12). Must satisfy k_i >= 1e-6 k_max (§6).
    capacity : float
        Thermal capacity a (Eq. 1; §8.3, default 1).
    T0 : float
        Dirichlet temperature on the supports (Eq. 3; §8.3, default 0).
    young, poisson : float
        E in Pa and nu in [0, 0.5): rigid-punch stiffness K_H = 2 r_c E / (1 - nu^2)
        (Eq. 6-8, §4 A).
    K_c : float or None
        Tether stiffness in N/m (closures A, T: kappa_i = K_c A_i / A_c); None means K_H (§4 A).
    contact_radius : float or None
        None: A_c is the rest control area of the contact node; else A_c = sum of A_i over the
        nodes within this radius (m) of the contact (§8.8).
    thickness : float
        h in m for the Eq. 5 energy-density source q_c = h F^2 / (2 E A_c^2) (§4, §8.9).
    spring_stiffness : float or None
        Edge spring k_s in N/m for closure E (§4 E); None means E * thickness.
    T_sat, f_max : float or None
        Saturation of closure S (§4 S): T <- T0 + T_s sat((T - T0)/T_s), |f_ij| <= f_max.
    """

    mass: Any = 1.0
    damping: Any = 10.0
    conductivity: Any = 0.4
    capacity: float = 1.0
    T0: float = 0.0
    young: float = 1.0e4
    poisson: float = 0.45
    K_c: float | None = None
    contact_radius: float | None = None
    thickness: float = 0.01
    spring_stiffness: float | None = None
    areal_density: float | None = None
    T_sat: float | None = None
    f_max: float | None = None

    def __post_init__(self):
        s = object.__setattr__
        s(self, "mass", _check_positive("mass", self.mass))
        tiny, m_min = float(np.finfo(np.float64).tiny), float(np.min(self.mass))
        if m_min < tiny:  # subnormal: 1/m overflows (the step divides by m)
            raise ParameterError(f"mass: allowed range [{tiny:.4g}, inf) (a subnormal mass has "
                                 f"no finite 1/m, docs/MODEL.md §5); got {m_min!r}")
        s(self, "damping", _check_positive("damping", self.damping, allow_zero=True))
        k = _check_positive("conductivity", self.conductivity)
        if isinstance(k, np.ndarray) and k.min() < 1e-6 * k.max():
            i = int(np.argmin(k))
            raise ParameterError(
                f"conductivity[{i}]: allowed range [1e-6 k_max, inf) = [{1e-6 * k.max():g}, inf)"
                f" (docs/MODEL.md §6); got {k[i]!r}")
        s(self, "conductivity", k)
        s(self, "capacity", _check_positive("capacity", self.capacity))
        if not math.isfinite(float(self.T0)):
            raise ParameterError(f"T0: allowed range (-inf, inf) finite; got {self.T0!r}")
        s(self, "T0", float(self.T0))
        s(self, "young", _check_positive("young", self.young))
        nu = float(self.poisson)
        if not (0.0 <= nu < 0.5):
            raise ParameterError(f"poisson: allowed range [0, 0.5); got {self.poisson!r}")
        s(self, "poisson", nu)
        for key in ("K_c", "contact_radius", "spring_stiffness", "areal_density", "T_sat",
                    "f_max"):
            s(self, key, _check_positive(key, getattr(self, key), allow_none=True))
        s(self, "thickness", _check_positive("thickness", self.thickness))
        for key in ("K_c", "contact_radius", "spring_stiffness", "areal_density", "T_sat",
                    "f_max"):
            v = getattr(self, key)
            if isinstance(v, np.ndarray):
                raise ParameterError(f"{key}: must be a scalar; got an array of shape {v.shape}")

    @property
    def lame(self) -> tuple[float, float]:
        """Lamé constants (lambda, mu) from E and nu (Eq. 8)."""
        E, nu = self.young, self.poisson
        return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))

    def with_values(self, **changes) -> ModelParameters:
        """A copy with some fields changed (validated again)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d.update(changes)
        return ModelParameters(**d)


# option name -> (allowed values, docs/MODEL.md section, description)
OPTION_TABLE: Mapping[str, tuple[tuple, str, str]] = MappingProxyType({
    "closure": (("L", "A", "T", "E", "W"), "§4",
                "L literal, A tethered (default), T target displacement, E edge springs, "
                "W energy-limited source"),
    "saturation": ((False, True), "§4 S", "CNN saturation of T and/or |f_ij| (with A or T)"),
    "heat": ((None, "steady", "implicit", "explicit", "relaxation"), "§4 switches, §8.5",
             "heat solve; None = the closure's default (steady; implicit for W)"),
    "anisotropy": (("conservative", "literal"), "§3 F5, §8.12",
                   "conservative div(k grad T) with harmonic edge k, or literal lap(kT)"),
    "source": (("hooke", "self_consistent", "energy"), "§4 A, §8.7, §8.9",
               "S from the punch compliance, the contact displacement, or the Eq. 5 energy"),
    "sign": (("work", "literal"), "§3 F4, §8.10", "work q >= 0, or literal (tension a sink)"),
    "edge_weighting": (("unweighted", "weighted"), "§8.15",
                       "literal unweighted sum of Eq. 19, or w_ij weighted"),
    "integrator": (("forward_euler", "symplectic_euler"), "§5, §8.19",
                   "forward Euler exactly as Eq. 22, or symplectic Euler"),
    "geometry": (("current", "rest"), "§8.11", "geometry of heat weights and Eq. 18"),
    "target_direction": (("force", "normal"), "§4 T", "direction d_i of the T closure target"),
    "energy_map": ((False, True), "§4 T", "theta^(1/2) target map of closure T"),
    "enforce_dt": ((True, False), "§5", "reject a requested dt above the stability bound"),
    "backend": (("numba", "numpy"), "§2 Eq. 18-19", "fused numba force kernel or numpy reference"),
})


@dataclass(frozen=True)
class ModelOptions:
    """Switches of the model; every choice that resolves an ambiguity of the paper.

    Attributes (allowed values; docs/MODEL.md section)
    -----------------------------------------------
    closure : "L" | "A" | "T" | "E" | "W"   (§4; default "A")
    saturation : bool      S closure flag, combined with the closure (§4 S)
    heat : None | "steady" | "implicit" | "explicit" | "relaxation"   (§4 switches, §8.5)
        None picks the closure's default ("steady"; "implicit" for W).
    anisotropy : "conservative" | "literal"   (§3 F5, §8.12). literal requires T0 = 0 (§6).
    source : "hooke" | "self_consistent" | "energy"   (§4 A, §8.7, §8.9)
    sign : "work" | "literal"   (§3 F4, §8.10)
    edge_weighting : "unweighted" | "weighted"   (§8.15)
    integrator : "forward_euler" | "symplectic_euler"   (§5, §8.19)
    geometry : "current" | "rest"   (§8.11; closure T always uses rest)
    target_direction : "force" | "normal"   (§4 T)
    energy_map : bool   (§4 T)
    dt : float or None   time step in s; None = automatic (§5)
    enforce_dt : bool   reject a requested dt above the §5 bound (TimeStepError); False lets
        it run so that the runtime guards can be exercised (§5)
    backend : "numba" | "numpy"   force kernel (same result within 1e-12 relative, tested)
    safety : float in (0, 1]   theta of §5 (0.9)
    speed_fraction : float   |V| dt <= speed_fraction * L_min (§5, 0.1)
    equilibrium_force_tol : float   max|F_i - g_i| <= tol |F| (§4, 1e-6)
    equilibrium_motion_tol : float  max|V_i| dt <= tol * Lbar (§4, 1e-8)
    equilibrium_every : int   steps between equilibrium checks in hold phases
    guard_every : int   steps between the inversion / energy guards (§5, §6)
    energy_growth : float   kinetic-energy growth factor between guard checks that trips (§5)
    recheck_every : int   steps between re-evaluations of the stiffness bound (§5)
    drift_windows : int   windows of the drift detector (§4 L)
    drift_ratio : float   mean speed of the last window >= ratio x previous one -> drifting
    max_steps : int   hard cap on steps of one simulate call (nothing hangs)
    heat_options : mapping   extra keyword options of `make_heat_solve` (e.g. refresh_tol)
    """

    closure: str = "A"
    saturation: bool = False
    heat: str | None = None
    anisotropy: str = "conservative"
    source: str = "hooke"
    sign: str = "work"
    edge_weighting: str = "unweighted"
    integrator: str = "forward_euler"
    geometry: str = "current"
    target_direction: str = "force"
    energy_map: bool = False
    dt: float | None = None
    enforce_dt: bool = True
    backend: str = "numba"
    safety: float = 0.9
    speed_fraction: float = 0.1
    equilibrium_force_tol: float = 1e-6
    equilibrium_motion_tol: float = 1e-8
    equilibrium_every: int = 10
    guard_every: int = 16
    energy_growth: float = 1e4
    recheck_every: int = 50
    drift_windows: int = 4
    drift_ratio: float = 0.5
    max_steps: int = 5_000_000
    heat_options: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        from heatsim.dynamics.closures import CLOSURES  # closures register themselves (plug-ins)

        for key, (allowed, section, _) in OPTION_TABLE.items():
            v = getattr(self, key)
            if key == "closure":
                allowed = tuple(CLOSURES)
            if not any(v is a or (type(v) is type(a) and v == a) for a in allowed):
                raise ParameterError(
                    f"{key}: allowed values {list(allowed)} (docs/MODEL.md {section}); got {v!r}")
        closure = CLOSURES[self.closure]  # the closure declares what it combines with
        if closure.transient_heat_only and self.heat == "steady":
            raise ParameterError(
                f"heat: closure {self.closure} needs a transient heat solve, allowed values "
                f"['implicit', 'explicit', 'relaxation'] (docs/MODEL.md §4 {self.closure}); "
                f"got 'steady'")
        if self.saturation and not closure.saturation:
            allowed = sorted(k for k, cls in CLOSURES.items() if cls.saturation)
            raise ParameterError(
                f"closure: saturation S combines with {allowed} (docs/MODEL.md §4 S); "
                f"got {self.closure!r}")
        if self.dt is not None:
            dt = float(self.dt)
            if not (math.isfinite(dt) and dt > 0):
                raise ParameterError(f"dt: allowed range (0, inf) or None; got {self.dt!r}")
            object.__setattr__(self, "dt", dt)
        for key, lo, hi in (("safety", 0.0, 1.0), ("speed_fraction", 0.0, 1.0),
                            ("drift_ratio", 0.0, 1.0)):
            v = float(getattr(self, key))
            if not (lo < v <= hi):
                raise ParameterError(f"{key}: allowed range ({lo}, {hi}]; got {v!r}")
        for key in ("equilibrium_force_tol", "equilibrium_motion_tol", "energy_growth"):
            v = float(getattr(self, key))
            if not (math.isfinite(v) and v > 0):
                raise ParameterError(f"{key}: allowed range (0, inf); got {v!r}")
        for key in ("equilibrium_every", "guard_every", "recheck_every", "drift_windows",
                    "max_steps"):
            v = getattr(self, key)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise ParameterError(f"{key}: allowed range integer >= 1; got {v!r}")
        if not isinstance(self.heat_options, Mapping):
            raise ParameterError(
                f"heat_options: must be a mapping of make_heat_solve options; got "
                f"{self.heat_options!r}")
        object.__setattr__(self, "heat_options", MappingProxyType(dict(self.heat_options)))

    @property
    def heat_kind(self) -> str:
        """The heat solve actually used (heat=None: the closure's ``default_heat``, §4:
        steady; implicit for W)."""
        if self.heat is not None:
            return self.heat
        from heatsim.dynamics.closures import CLOSURES

        return CLOSURES[self.closure].default_heat

    def with_values(self, **changes) -> ModelOptions:
        """A copy with some options changed (validated again)."""
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d.update(changes)
        return ModelOptions(**d)
