"""Co-rotational FEM solves: the quasi-static equilibrium and the implicit dynamic step.

Model name in curves.csv: ``"fem_corotational"`` (element formulation in
:mod:`reference_fem.corotational`, docs/FEM.md §6).

Quasi-static (:func:`corotational_path`, :func:`solve_corotational`): for each load factor s
the dead force is ``s f_ext`` and the prescribed displacements ``s values``. Each iteration
computes the element rotations R(u), the residual r = f_int(u; R) - s f_ext and solves the
condensed system with the co-rotational tangent K_t(R) = sum R_e K_e R_e^T (the derivative
of R is ignored, so the iteration converges linearly, not quadratically: the rate is the
ratio of the missing rotational stiffness to K_t, which grows with the stress; on a slender
cantilever it reaches 1 near a tip load P L^2 / EI = 1.8, where only ``tangent="consistent"``,
Newton's method with the exact derivative, converges). It stops when
``|r_free| <= max(rtol * max(|s f_ext|, |f_int on constrained DOFs|), |round_off_free|)``, the
second term the rounding floor of f_int (:attr:`CorotationalAssembler.round_off`; it matters
only at loads some 1e4 times below the scenes'). ``tangent="newton"``
refactorises K_t at every iteration; ``"auto"`` keeps the last factorisation while the
residual contracts by ``contraction`` per iteration. A load increment that does not converge
in ``max_iterations`` (or diverges) is halved up to ``max_cutbacks`` times, then SolverError
names the load step. Factorisations are counted per equilibrium.

Dynamic (:func:`implicit_step`): one linearised backward-Euler step with the consistent mass
M and Rayleigh damping C = alpha M + beta K_t,

.. math::

    \\Big(\\frac{M}{h^2} + \\frac{C}{h} + K_t\\Big) \\Delta u
      = f_{ext} - f_{int}(u_n) + \\frac{M v_n}{h}, \\qquad
    u_{n+1} = u_n + \\Delta u, \\quad v_{n+1} = \\Delta u / h ,

one factorisation and one solve per step (SOFA's EulerImplicitSolver with one Newton
iteration; Baraff & Witkin 1998). As h grows it becomes one iteration of the static solve.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from reference_fem.corotational import CorotationalAssembler
from reference_fem.errors import ParameterError, SolverError
from reference_fem.linear import direct_factor
from reference_fem.loads import boundary_conditions, vector_basis
from reference_fem.result import FEMResult, path_fem_result, path_readouts

__all__ = ["MODEL_NAME", "CorotationalOptions", "corotational_path", "continuation",
           "implicit_step", "solve_corotational"]

#: The model's name in curves.csv.
MODEL_NAME = "fem_corotational"


@dataclass(frozen=True)
class CorotationalOptions:
    """Controls of the co-rotational quasi-static solve.

    rtol : residual tolerance relative to the load (the applied force or the reaction)
    max_iterations : iterations per load (sub)step before a cut-back
    max_cutbacks : halvings of a load increment before SolverError
    tangent : "newton" refactorises the usual tangent K_t(R) every iteration; "auto" keeps the
        last factorised K_t while the residual falls by ``contraction`` per iteration;
        "consistent" is Newton's method with the exact derivative, rotation included
        (:meth:`CorotationalAssembler.consistent_tangent`; quadratic convergence, needed
        where the usual tangent's linear rate reaches 1: slender bodies at large rotation)
    contraction : residual ratio above which "auto" refactorises
    divergence : residual / load ratio above which an increment is abandoned (cut back)
    """

    rtol: float = 1e-8
    max_iterations: int = 60
    max_cutbacks: int = 6
    tangent: str = "newton"
    contraction: float = 0.25
    divergence: float = 1e3

    def __post_init__(self):
        if not (0 < self.rtol < 1):
            raise ParameterError(f"CorotationalOptions.rtol must be in (0, 1), got {self.rtol}")
        if int(self.max_iterations) < 1:
            raise ParameterError("CorotationalOptions.max_iterations must be >= 1, "
                                 f"got {self.max_iterations}")
        if int(self.max_cutbacks) < 0:
            raise ParameterError("CorotationalOptions.max_cutbacks must be >= 0, "
                                 f"got {self.max_cutbacks}")
        if self.tangent not in ("newton", "auto", "consistent"):
            raise ParameterError("CorotationalOptions.tangent must be newton|auto|consistent, "
                                 f"got {self.tangent!r}")
        if not (0 < self.contraction < 1):
            raise ParameterError("CorotationalOptions.contraction must be in (0, 1), "
                                 f"got {self.contraction}")


class _Factor:
    """The condensed tangent K_FF factorised (SuperLU), with K_FD for Dirichlet increments.

    ``symmetric=False`` (the consistent tangent of P2) factorises with partial pivoting.
    """

    def __init__(self, K, free, symmetric: bool = True):
        K = K.tocsr()
        Kf = K[free]
        self.K_fd = Kf[:, ~free]
        Kff = Kf[:, free]
        if symmetric:
            self.solve = direct_factor(Kff).solve
        else:
            self.solve = spla.splu(Kff.tocsc(), permc_spec="MMD_AT_PLUS_A").solve


def _free_mask(n: int, dofs) -> np.ndarray:
    free = np.ones(n, dtype=bool)
    free[dofs] = False
    return free


def corotational_path(asm: CorotationalAssembler, bc, load_factors, options=CorotationalOptions()
                      ) -> dict:
    """Follow the load path through ``load_factors`` (increasing, in (0, 1]) from rest.

    The load at factor s is ``s bc.f_ext`` with the constrained DOFs at ``s bc.values``.
    Returns the dict of :func:`continuation`.
    """
    free = _free_mask(asm.n_dofs, bc.dofs)
    return continuation(asm, free, np.zeros(asm.n_dofs),
                        lambda s: (s * bc.f_ext, s * bc.values), load_factors, options)


def continuation(asm, free, u0, load_at, load_factors, options=CorotationalOptions()) -> dict:
    """Equilibria along a load path from the state ``u0`` (the equilibrium at factor 0).

    ``load_at(s)`` returns ``(f_ext (n_dofs,), values)``: the dead force (N) and the
    displacement (m) of the constrained DOFs (``~free``, in increasing DOF order) at load
    factor s; ``load_factors`` increase in (0, 1]. An increment that fails is halved (at most
    ``options.max_cutbacks`` times per step). Returns per-step lists ``u``, ``f_int``,
    ``iterations``, ``factorisations``, ``cutbacks``, ``residual``, ``seconds``.
    """
    u = np.array(u0, dtype=np.float64)
    s_done = 0.0
    out = {k: [] for k in ("u", "f_int", "iterations", "factorisations", "cutbacks", "residual",
                           "seconds")}
    for step, s_target in enumerate(load_factors, start=1):
        t0 = time.perf_counter()
        its = facts = cuts = 0
        ds0 = ds = s_target - s_done
        info = {}
        while s_done < s_target - 1e-14:
            s_new = min(s_done + ds, s_target)
            f_ext, target = load_at(s_new)
            ok, u_new, info = _equilibrium(asm, free, u, f_ext, target, options)
            its += info["iterations"]
            facts += info["factorisations"]
            if ok:
                u, s_done = u_new, s_new
                ds = min(2.0 * ds, ds0)
                continue
            cuts += 1
            ds *= 0.5
            if cuts > options.max_cutbacks:
                raise SolverError(
                    f"co-rotational solve cannot go on at load step {step} (load factor "
                    f"{s_new:.6g}): relative residual {info['residual']:.3e} after {cuts - 1} "
                    f"cut-backs ({info['reason']})")
        if "f_int" not in info:  # a zero increment: the state is already the equilibrium
            info = {"f_int": asm.internal_force(u, asm.rotations(u)), "residual": 0.0}
        out["u"].append(u.copy())
        out["f_int"].append(info["f_int"])
        out["iterations"].append(its)
        out["factorisations"].append(facts)
        out["cutbacks"].append(cuts)
        out["residual"].append(info["residual"])
        out["seconds"].append(time.perf_counter() - t0)
    return out


def _equilibrium(asm, free, u0, f_ext, target, options):
    """Co-rotational iterations at the load (f_ext, target) from ``u0``: (ok, u, info)."""
    u = u0.copy()
    lin, refresh = None, True
    info = {"iterations": 0, "factorisations": 0, "residual": np.inf, "reason": ""}
    norm_prev = np.inf
    atol = 1e-12 * max(np.abs(target).max(initial=0.0), 1e-300)
    floor = np.linalg.norm(asm.round_off[free])  # rounding of f_int (N)
    for k in range(1, options.max_iterations + 2):
        R = asm.rotations(u)
        f_int = asm.internal_force(u, R)
        r = f_int - f_ext
        norm = np.linalg.norm(r[free])
        ref = max(np.linalg.norm(f_ext[free]), np.linalg.norm(f_int[~free]), 1e-300)
        info["residual"] = norm / ref
        on_target = np.allclose(u[~free], target, rtol=0, atol=atol)
        if on_target and norm <= max(options.rtol * ref, floor):
            info["f_int"] = f_int
            return True, u, info
        if not np.isfinite(norm) or info["residual"] > options.divergence:
            info["reason"] = "diverged"
            return False, u0, info
        if k > options.max_iterations:
            break
        if options.tangent == "auto" and lin is not None and norm > options.contraction * norm_prev:
            refresh = True
        if options.tangent == "consistent":
            lin = _Factor(asm.consistent_tangent(u, R), free, symmetric=asm.n_local == 4)
            info["factorisations"] += 1
        elif refresh or lin is None:
            lin = _Factor(asm.tangent(R), free)
            info["factorisations"] += 1
            refresh = options.tangent == "newton"
        du = np.zeros_like(u)
        du[~free] = target - u[~free]
        du[free] = lin.solve(-r[free] - lin.K_fd @ du[~free])
        u = u + du
        info["iterations"] += 1
        norm_prev = norm
    info["reason"] = f"no convergence in {options.max_iterations} iterations"
    return False, u0, info


def implicit_step(asm: CorotationalAssembler, M, u, v, dt: float, f_ext, dofs, values,
                  rayleigh=(0.0, 0.0)):
    """One linearised backward-Euler step (module docstring): ``(u_new, v_new, f_int)``.

    ``M`` consistent mass (kg, CSR); ``f_ext`` (N, (n_dofs,)) at the new time; ``dofs`` and
    ``values`` the constrained DOFs and their displacement (m) at the new time; ``rayleigh``
    ``(alpha, beta)`` in 1/s and s. ``f_int = f_int(u_n) + K_t du`` is the elastic force at
    the new state as the step linearises it (N; on constrained DOFs the quasi-static
    reaction, without inertia and damping).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"implicit_step: dt must be > 0 s, got {dt}")
    alpha, beta = (float(x) for x in rayleigh)
    if alpha < 0 or beta < 0:
        raise ParameterError(f"implicit_step: Rayleigh (alpha, beta) must be >= 0, "
                             f"got {rayleigh}")
    free = _free_mask(asm.n_dofs, dofs)
    R = asm.rotations(u)
    f_int = asm.internal_force(u, R)
    K = asm.tangent(R)
    A = (1.0 / dt**2 + alpha / dt) * M + (1.0 + beta / dt) * K
    rhs = f_ext - f_int + M @ v / dt
    du = np.zeros_like(u)
    du[~free] = values - u[~free]
    lin = _Factor(A, free)
    du[free] = lin.solve(rhs[free] - lin.K_fd @ du[~free])
    return u + du, du / dt, f_int + K @ du


def solve_corotational(solid, material, supports, contact, load, order: int = 1,
                       n_steps: int = 1, options: CorotationalOptions = CorotationalOptions()
                       ) -> FEMResult:
    """Co-rotational quasi-static solve along ``n_steps`` equal load steps (FEMResult).

    Arguments as :func:`reference_fem.solve_svk`. ``info`` holds the factorisations and
    iterations per step (``factorisations`` their total), the cut-backs and the residuals.
    """
    t0 = time.perf_counter()
    if int(n_steps) < 1:
        raise ParameterError(f"n_steps must be >= 1, got {n_steps}")
    basis = vector_basis(solid, order)
    bc = boundary_conditions(solid, basis, supports, contact, load)
    asm = CorotationalAssembler(basis, material)
    s = np.linspace(0.0, 1.0, int(n_steps) + 1)
    path = corotational_path(asm, bc, s[1:], options)
    reads = path_readouts(solid, basis, bc, path, s)
    info = {"factorisations": int(sum(path["factorisations"])),
            "factorisations_per_step": path["factorisations"], "cutbacks": path["cutbacks"],
            "relative_residual": path["residual"], "tangent": options.tangent,
            "rtol": options.rtol, "solver": "direct"}
    return path_fem_result(solid, basis, path, reads, s, model=MODEL_NAME, order=order,
                           wall=time.perf_counter() - t0, info=info)

