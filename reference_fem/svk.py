"""St Venant-Kirchhoff reference: Newton with load stepping (docs/FEM.md §2).

For each load factor s (0 < s <= 1) the dead external force is ``s f_ext`` and the prescribed
displacements are ``s values``. Each Newton iterate assembles R = R_int(u) - s f_ext and the
consistent tangent once (F and S computed once per iterate, :class:`ElasticityAssembler`),
solves the condensed system, and backtracks the step until det F > 0 at every quadrature
point and (after the first iterate) the free residual decreases. A step converges when
``|R_free| <= rtol * max(|s f_ext|, |R_int on constrained DOFs|)``; a failed step is cut back
(halved) up to ``max_cutbacks`` times, after which SolverError names the load step, the load
factor and the residual. Along the path the load-path stiffness (:func:`_path_stiffness`) is
tracked: when it falls below ``limit_ratio`` of its initial value (or turns negative) the
solve reports a limit point (SVK softens in compression, docs/FEM.md §2 pitfalls).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from reference_fem.errors import ParameterError, SolverError
from reference_fem.linear import AUTO_DIRECT_MAX_DOFS, CG_RTOL, direct_factor, rigid_body_modes
from reference_fem.loads import boundary_conditions, vector_basis
from reference_fem.materials import ElasticityAssembler
from reference_fem.result import FEMResult, readout

__all__ = ["NewtonOptions", "newton_path", "limit_load_factor", "solve_svk"]


@dataclass(frozen=True)
class NewtonOptions:
    """Controls of the SVK Newton solve.

    rtol : residual tolerance relative to the load (the applied force or the reaction)
    max_iterations : Newton iterations per (sub)step before a cut-back
    max_cutbacks : halvings of a load increment before SolverError
    min_alpha : smallest line-search factor
    limit_ratio : load-path stiffness / initial stiffness below which a limit point is reported
    solver : "auto" | "direct" | "amg" for the condensed tangent systems
    predictor : start each load step from the secant extrapolation of the last two states
    tangent : "newton" refactorises the consistent tangent at every iterate; "auto" keeps the
        last factorised tangent while it contracts the residual by ``contraction`` per
        iterate (and refactorises when it does not, or when the line search fails)
    contraction : the residual ratio above which "auto" refactorises
    """

    rtol: float = 1e-8
    max_iterations: int = 25
    max_cutbacks: int = 8
    min_alpha: float = 1.0 / 64.0
    limit_ratio: float = 0.02
    solver: str = "auto"
    predictor: bool = True
    tangent: str = "auto"
    contraction: float = 0.1

    def __post_init__(self):
        if not (0 < self.rtol < 1):
            raise ParameterError(f"NewtonOptions.rtol must be in (0, 1), got {self.rtol}")
        if self.solver not in ("auto", "direct", "amg"):
            raise ParameterError(
                f"NewtonOptions.solver must be auto|direct|amg, got {self.solver!r}"
            )
        if self.tangent not in ("newton", "auto"):
            raise ParameterError(f"NewtonOptions.tangent must be newton|auto, got {self.tangent!r}")


class _Linear:
    """Solves the condensed tangent system; a factorisation is used for the load-path stiffness."""

    def __init__(self, K, free, solver, basis):
        Kff = K[free][:, free]
        n = Kff.shape[0]
        kind = solver if solver != "auto" else ("direct" if n <= AUTO_DIRECT_MAX_DOFS else "amg")
        self.K_fd = K[free][:, ~free]
        self.K_dd = K[~free][:, ~free]
        if kind == "amg":
            import pyamg

            B = rigid_body_modes(basis)[free]
            self._ml = pyamg.smoothed_aggregation_solver(Kff, B=B, symmetry="symmetric")
            self._Kff = Kff
            self.solve = self._cg
        else:
            self.solve = direct_factor(Kff).solve

    def _cg(self, b):
        x, code = spla.cg(self._Kff, b, rtol=CG_RTOL, maxiter=1000, M=self._ml.aspreconditioner())
        if code != 0:  # an indefinite tangent near a limit point: fall back to LU
            x = direct_factor(self._Kff).solve(b)
        return x


def _path_stiffness(lin, bc, free) -> float:
    """Stiffness of the load path at the current tangent (N/m; < 0 past a limit point).

    Force control: |f|^2 / (f . K_ff^-1 f). Displacement control: the Schur complement
    v . (K_dd - K_df K_ff^-1 K_fd) v along the prescribed pattern v, normalised by |v|^2.
    """
    f = bc.f_ext[free]
    if np.any(f):
        return float(f @ f / (f @ lin.solve(f)))
    v = bc.values
    g = lin.K_fd @ v
    return float((v @ (lin.K_dd @ v) - g @ lin.solve(g)) / (v @ v))


def newton_path(assembler, bc, load_factors, basis, options: NewtonOptions = NewtonOptions()):
    """Follow the load path through ``load_factors`` (increasing, starting above 0).

    Returns a dict of per-step lists: ``u`` (states), ``f_int``, ``iterations``,
    ``seconds``, ``cutbacks``, ``stiffness``, ``min_detF``. Raises SolverError.
    """
    n = assembler.n_dofs
    free = np.ones(n, dtype=bool)
    free[bc.dofs] = False
    u = np.zeros(n)
    out = {k: [] for k in ("u", "f_int", "iterations", "seconds", "cutbacks", "stiffness",
                           "min_detF", "residual")}
    s_done, history = 0.0, []  # (load factor, path stiffness) of every converged sub-step
    prev = (0.0, u)  # the previous converged state, for the secant predictor
    cache = {}  # the last factorised tangent
    for step, s_target in enumerate(load_factors, start=1):
        t0 = time.perf_counter()
        iters = cutbacks = 0
        ds0 = ds = s_target - s_done
        while s_done < s_target - 1e-14:
            s_new = min(s_done + ds, s_target)
            guess = None
            if options.predictor and prev is not None and s_done > prev[0]:
                guess = u + (s_new - s_done) / (s_done - prev[0]) * (u - prev[1])
            ok, u_new, k, info = _newton_step(assembler, bc, free, u, s_new, basis, options, guess,
                                              cache)
            iters += k
            if ok:
                prev = (s_done, u)
                u, s_done = u_new, s_new
                history.append((s_new, info["stiffness"]))
                ds = min(2.0 * ds, ds0)
                continue
            cutbacks += 1
            ds *= 0.5
            if cutbacks > options.max_cutbacks:
                raise SolverError(_failure_message(step, s_new, info, history, bc.control))
        kin = assembler.kinematics(u)
        out["u"].append(u.copy())
        out["f_int"].append(assembler.internal_force(kin))
        out["iterations"].append(iters)
        out["seconds"].append(time.perf_counter() - t0)
        out["cutbacks"].append(cutbacks)
        out["stiffness"].append(info["stiffness"])
        out["min_detF"].append(float(kin.detF.min()))
        out["residual"].append(info["residual"])
    out["initial_stiffness"] = history[0][1] if history else None
    out["history"] = history
    out["factorisations"] = cache.get("factorisations", 0)
    return out


def limit_load_factor(history) -> float:
    """Load factor where the path stiffness k extrapolates to 0 (inf if it does not fall).

    Near a limit point k ~ sqrt(s_lim - s), so k^2 is extrapolated linearly from the last two
    converged sub-steps.
    """
    if len(history) < 2:
        return np.inf
    (s1, k1), (s2, k2) = history[-2], history[-1]
    if k2 <= 0:
        return s2
    if k2 >= k1 or s2 <= s1:
        return np.inf
    return s2 + k2**2 * (s2 - s1) / (k1**2 - k2**2)


def _failure_message(step, s, info, history, control="force"):
    rel = info.get("residual", float("nan"))
    msg = (
        f"SVK Newton cannot go on at load step {step} (load factor {s:.6g}): relative residual "
        f"{rel:.3e} after cut-backs ({info.get('reason', 'no convergence')})"
    )
    s_lim = limit_load_factor(history)
    ratio = history[-1][1] / history[0][1] if history else 1.0
    if ratio < 0.1 or s >= s_lim - 1e-3 * s_lim:
        msg += (
            f"; limit point near load factor {s_lim:.4g}: the load-path stiffness fell to "
            f"{ratio:.3g} of its initial value (SVK softens in compression, docs/FEM.md §2; "
            + ("use displacement control or a smaller load)" if control == "force"
               else "the material under the patch is past its compressive peak: "
                    "use a smaller displacement)")
        )
    return msg


def _newton_step(assembler, bc, free, u0, s, basis, options, guess=None, cache=None):
    """Newton iterations for load factor ``s`` from ``u0`` (or from ``guess`` when it keeps
    det F > 0); returns (ok, u, iterations, info); on failure ``u`` is ``u0``.

    ``cache["lin"]`` carries the last factorised tangent between calls (``tangent="auto"``).
    """
    cache = {} if cache is None else cache
    u = u0.copy()
    target = s * bc.values
    f_ext = s * bc.f_ext
    ref_load = np.linalg.norm(f_ext[free])
    kin = assembler.kinematics(u)
    if guess is not None:
        kin_g = assembler.kinematics(guess)
        if kin_g.detF.min() > 0:
            u, kin = guess.copy(), kin_g
    r_int = assembler.internal_force(kin)
    info = {"residual": np.inf, "stiffness": np.nan}
    lin, fresh, refresh = cache.get("lin"), False, options.tangent == "newton"
    for k in range(1, options.max_iterations + 1):
        R = r_int - f_ext
        if lin is None or refresh:
            lin, fresh = _Linear(assembler.tangent(kin), free, options.solver, basis), True
            cache["factorisations"] = cache.get("factorisations", 0) + 1
        else:
            fresh = False
        du = np.zeros_like(u)
        du[~free] = target - u[~free]
        du[free] = lin.solve(-R[free] - lin.K_fd @ du[~free])
        norm0 = np.linalg.norm(R[free])
        ok, alpha, trial, kin_t, r_t, norm_t = _line_search(assembler, u, du, f_ext, free, norm0,
                                                           target, options)
        if not ok:
            if not fresh:  # a lagged tangent may be the culprit: refactorise and retry
                refresh = True
                continue
            cache["lin"] = None
            info["reason"] = trial
            return False, u0, k, info
        u, kin, r_int = trial, kin_t, r_t
        ref = max(ref_load, np.linalg.norm(r_int[~free]), 1e-300)
        info["residual"] = norm_t / ref
        atol = 1e-12 * max(np.abs(target).max(initial=0.0), 1e-300)
        if info["residual"] <= options.rtol and np.allclose(u[~free], target, rtol=0, atol=atol):
            info["stiffness"] = _path_stiffness(lin, bc, free)
            cache["lin"] = lin
            return True, u, k, info
        # lagged tangent: keep it while it contracts the residual fast enough
        slow = norm0 > 0 and norm_t > options.contraction * norm0
        refresh = options.tangent == "newton" or slow
    cache["lin"] = None
    info["reason"] = f"no convergence in {options.max_iterations} iterations"
    return False, u0, options.max_iterations, info


def _line_search(assembler, u, du, f_ext, free, norm0, target, options):
    """Backtrack u + alpha du until det F > 0 everywhere and the free residual decreases.

    The decrease is not required when du carries a Dirichlet increment (the residual of the
    old state at the new prescribed values is not comparable). Returns
    (ok, alpha, trial or reason, kinematics, internal force, residual norm).
    """
    if not np.isfinite(du).all():
        return False, 0.0, "singular tangent", None, None, np.inf
    first = np.abs(du[~free]).max(initial=0.0) > 1e-12 * np.abs(target).max(initial=0.0)
    alpha = 1.0
    while alpha >= options.min_alpha:
        trial = u + alpha * du
        kin_t = assembler.kinematics(trial)
        if kin_t.detF.min() > 0:
            r_t = assembler.internal_force(kin_t)
            norm_t = np.linalg.norm((r_t - f_ext)[free])
            if first or norm_t < norm0 or norm0 == 0:
                return True, alpha, trial, kin_t, r_t, norm_t
            reason = "line search found no decrease"
        else:
            reason = "det F <= 0 at a quadrature point"
        alpha *= 0.5
    return False, alpha, reason, None, None, np.inf


def solve_svk(
    solid,
    material,
    supports,
    contact,
    load,
    order: int = 1,
    n_steps: int = 20,
    options: NewtonOptions = NewtonOptions(),
) -> FEMResult:
    """St Venant-Kirchhoff reference solve along ``n_steps`` equal load steps.

    Arguments as :func:`reference_fem.linear.solve_linear`. ``info`` of the result holds the
    cut-backs, the minimum det F per step, the load-path stiffness and ``limit_point``
    (first step whose stiffness fell below ``options.limit_ratio`` of the initial, or None).
    """
    t0 = time.perf_counter()
    if int(n_steps) < 1:
        raise ParameterError(f"n_steps must be >= 1, got {n_steps}")
    basis = vector_basis(solid, order)
    bc = boundary_conditions(solid, basis, supports, contact, load)
    asm = ElasticityAssembler(basis, material)
    s = np.linspace(0.0, 1.0, int(n_steps) + 1)
    path = newton_path(asm, bc, s[1:], basis, options)
    zero = readout(solid, basis, bc, np.zeros(basis.N), np.zeros(basis.N), 0.0)
    reads = [zero] + [readout(solid, basis, bc, u, f, si)
                      for u, f, si in zip(path["u"], path["f_int"], s[1:], strict=True)]
    comp = np.asarray(path["stiffness"])
    c0 = path["initial_stiffness"]
    soft = np.flatnonzero(comp < options.limit_ratio * c0)
    info = {
        "cutbacks": path["cutbacks"],
        "min_detF": path["min_detF"],
        "path_stiffness": comp,
        "relative_residual": path["residual"],
        "limit_point": int(soft[0]) + 1 if soft.size else None,
        "solver": options.solver,
        "factorisations": path["factorisations"],
    }
    return FEMResult(
        force=np.array([r["force"] for r in reads]),
        displacement=np.array([r["displacement"] for r in reads]),
        surface_displacement=np.stack([r["surface"] for r in reads]),
        newton_iterations=np.asarray(path["iterations"], dtype=np.int64),
        wall_time=time.perf_counter() - t0,
        model="fem_svk",
        load_factors=s,
        contact_reaction=np.stack([r["contact_reaction"] for r in reads]),
        support_reaction=np.stack([r["support_reaction"] for r in reads]),
        step_wall_times=np.asarray(path["seconds"]),
        order=order,
        n_dofs=int(basis.N),
        n_tets=solid.n_tets,
        info=info,
    )
