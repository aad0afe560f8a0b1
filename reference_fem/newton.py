"""Newton with load stepping, an energy line search, cut-backs and a budget (docs/FEM.md §2).

For each load factor s (0 < s <= 1) the dead external force is ``s f_ext`` and the prescribed
displacements are ``s values``. Each Newton iterate assembles R = R_int(u) - s f_ext and the
consistent tangent (:class:`reference_fem.assembler.ElasticityAssembler`), solves the
condensed system for du (whose Dirichlet part carries the prescribed increment), and
searches along du on the total potential (both laws are hyperelastic):

.. math::

    \\varphi(\\alpha) = \\Pi_{int}(u + \\alpha\\, du) - \\Pi_{int}(u)
        - \\alpha\\, f_{ext}\\cdot du - \\alpha\\, \\hat r_D \\cdot du_D,
    \\qquad \\hat r_D = (R_{int} - f_{ext})_D + K_{DD}\\, du_D + K_{DF}\\, du_F,

i.e. the stored energy minus the work of the dead loads and of the prescribed displacements,
whose constraint forces are taken as dead loads equal to the reactions the linearisation
predicts at the end of the step. Then phi'(0) = -du . K du < 0 whenever K is positive
definite, so a Newton step is a descent direction even when it carries a Dirichlet increment.
A step is accepted when det F > 0 at every quadrature point and the Armijo condition
phi(alpha) <= c alpha phi'(0) holds (safeguarded quadratic backtracking). When phi'(0) >= 0
(an indefinite tangent near a limit point) or the energy change is below round-off (at
convergence), the search falls back to requiring a decrease of the free residual (the
previous rule, ``line_search="residual"`` keeps it everywhere).

A step converges when ``|R_free| <= rtol * max(|s f_ext|, |R_int on constrained DOFs|)``
and the prescribed values are met. A failed sub-step is halved; the count of consecutive
halvings is reset after every converged sub-step (``max_cutbacks`` bounds it), and the
increment grows back (x2) after a success. A budget per load step (``max_step_iterations``
Newton iterations, ``max_step_seconds`` wall time) ends a hopeless solve with a SolverError
naming the step. The load-path stiffness (``reference_fem.limit_point.path_stiffness``) is
tracked to report limit points; the failure message also names the smallest principal
stretch reached (SVK's uniaxial compressive limit is the stretch 1/sqrt(3), docs/FEM.md §2
pitfalls).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from reference_fem import linesearch as ls
from reference_fem.errors import ParameterError, SolverError
from reference_fem.limit_point import (
    failure_message,
    law_label,
    limit_load_factor,
    path_stiffness,
    principal_stretch_range,
)
from reference_fem.linear import AUTO_DIRECT_MAX_DOFS, CG_RTOL, direct_factor, rigid_body_modes
from reference_fem.sparsity import Condensation

__all__ = [
    "NewtonOptions",
    "DEFAULT_OPTIONS",
    "newton_path",
    "limit_load_factor",
    "principal_stretch_range",
    "TangentSystem",
]


@dataclass(frozen=True)
class NewtonOptions:
    """Controls of the nonlinear Newton solve.

    rtol : residual tolerance relative to the load (the applied force or the reaction)
    max_iterations : Newton iterations per (sub)step before a cut-back
    max_cutbacks : consecutive halvings of a load increment before SolverError (the count is
        reset after each converged sub-step)
    min_alpha : smallest line-search factor
    limit_ratio : load-path stiffness / initial stiffness below which a limit point is reported
    solver : "auto" | "direct" | "amg" for the condensed tangent systems
    predictor : start each load step from the secant extrapolation of the last two states
    tangent : "newton" refactorises the consistent tangent at every iterate; "auto" keeps the
        last factorised tangent while it contracts the residual by ``contraction`` per
        iterate (and refactorises when it does not, or when the line search fails)
    contraction : the residual ratio above which "auto" refactorises
    line_search : "energy" (Armijo on the total potential, module docstring) or "residual"
        (a step must lower |R_free|: the rule before issue 12, kept for comparison)
    armijo : sufficient-decrease constant c of the energy line search
    max_step_iterations : budget of Newton iterations of one load step (all its sub-steps)
    max_step_seconds : budget of wall time of one load step (s); None (default) = no limit,
        so that whether a solve converges does not depend on the machine's load
    watchdog : full Newton steps allowed without sufficient decrease before the search
        returns to the last point that had it (0 = a monotone search;
        :mod:`reference_fem.linesearch`)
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
    line_search: str = "energy"
    armijo: float = 1e-4
    max_step_iterations: int = 40
    max_step_seconds: float | None = None
    watchdog: int = 5

    def __post_init__(self):
        if not (0 < self.rtol < 1):
            raise ParameterError(f"NewtonOptions.rtol must be in (0, 1), got {self.rtol}")
        if self.solver not in ("auto", "direct", "amg"):
            raise ParameterError(
                f"NewtonOptions.solver must be auto|direct|amg, got {self.solver!r}"
            )
        if self.tangent not in ("newton", "auto"):
            raise ParameterError(f"NewtonOptions.tangent must be newton|auto, got {self.tangent!r}")
        if self.line_search not in ("energy", "residual"):
            raise ParameterError(
                f"NewtonOptions.line_search must be energy|residual, got {self.line_search!r}"
            )
        for name in ("max_iterations", "max_step_iterations"):
            if int(getattr(self, name)) < 1:
                raise ParameterError(f"NewtonOptions.{name} must be >= 1, got "
                                     f"{getattr(self, name)}")
        if int(self.watchdog) < 0:
            raise ParameterError(f"NewtonOptions.watchdog must be >= 0, got {self.watchdog}")
        if int(self.max_cutbacks) < 0:
            raise ParameterError(f"NewtonOptions.max_cutbacks must be >= 0, got "
                                 f"{self.max_cutbacks}")
        if not (0 < self.min_alpha <= 1):
            raise ParameterError(f"NewtonOptions.min_alpha must be in (0, 1], got "
                                 f"{self.min_alpha}")
        if not (0 < self.armijo < 0.5):
            raise ParameterError(f"NewtonOptions.armijo must be in (0, 0.5), got {self.armijo}")
        if self.max_step_seconds is not None and not self.max_step_seconds > 0:
            raise ParameterError(
                f"NewtonOptions.max_step_seconds must be > 0 or None, got {self.max_step_seconds}"
            )


#: the default options (frozen, so one shared instance is safe as a default argument)
DEFAULT_OPTIONS = NewtonOptions()


class TangentSystem:
    """Solves the condensed tangent system; a factorisation is used for the load-path stiffness.

    ``condensation`` (a :class:`reference_fem.sparsity.Condensation` of K's pattern and
    ``free``, built once per load path) splits K into K_FF, K_FD and K_DD by precomputed
    index maps; without it (or for a K of another pattern) the blocks come from fancy
    indexing. Both give the same matrices entry for entry.
    """

    def __init__(self, K, free, solver, basis, condensation=None):
        if condensation is not None and condensation.fits(K):
            Kff, self.K_fd, self.K_dd = condensation.split(K.data)  # K_FF in CSC
        else:
            Kff = K[free][:, free]
            self.K_fd = K[free][:, ~free]
            self.K_dd = K[~free][:, ~free]
        n = Kff.shape[0]
        kind = solver if solver != "auto" else ("direct" if n <= AUTO_DIRECT_MAX_DOFS else "amg")
        if kind == "amg":
            import pyamg

            Kff = Kff.tocsr()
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


class _Budget:
    """Iterations and wall time of one load step against NewtonOptions' budget."""

    def __init__(self, options, step, s):
        self.options, self.step, self.s = options, step, s
        self.t0 = time.perf_counter()
        self.iterations = 0
        self.last_reason = None  # why the last attempt of this step failed

    def spent(self):
        o = self.options
        if self.iterations >= o.max_step_iterations:
            return f"iteration budget of {o.max_step_iterations} Newton iterations exhausted"
        if o.max_step_seconds is not None and time.perf_counter() - self.t0 > o.max_step_seconds:
            return f"wall-time budget of {o.max_step_seconds:g} s exhausted"
        return None


def newton_path(assembler, bc, load_factors, basis, options: NewtonOptions = DEFAULT_OPTIONS):
    """Follow the load path through ``load_factors`` (increasing, starting above 0).

    Returns a dict of per-step lists: ``u`` (states), ``f_int``, ``iterations``,
    ``seconds``, ``cutbacks`` (halvings in the step), ``substeps``, ``stiffness``,
    ``min_detF``, ``residual``, ``stretch`` (min, max principal stretch); and
    ``initial_stiffness``, ``history``, ``factorisations``. Raises SolverError naming the
    load step when it cannot go on (cut-backs, or the step's budget, exhausted); its
    ``partial`` attribute holds this dict for the steps converged before.
    """
    n = assembler.n_dofs
    free = np.ones(n, dtype=bool)
    free[bc.dofs] = False
    u = np.zeros(n)
    keys = ("u", "f_int", "iterations", "seconds", "cutbacks", "substeps", "stiffness",
            "min_detF", "residual", "stretch")
    out = {k: [] for k in keys}
    s_done, history = 0.0, []  # (load factor, path stiffness) of every converged sub-step
    prev = (0.0, u)  # the previous converged state, for the secant predictor
    pattern = getattr(assembler, "pattern", None)  # K's CSR pattern, fixed for the path
    cond = Condensation(pattern.indptr, pattern.indices, free) if pattern is not None else None
    cache = {"factorisations": 0, "condensation": cond}  # and the last factorised tangent
    label = law_label(assembler)
    for step, s_target in enumerate(load_factors, start=1):
        budget = _Budget(options, step, s_target)
        cutbacks = halvings = substeps = 0
        ds0 = ds = s_target - s_done
        info = {"residual": np.inf, "stiffness": np.nan}
        while s_done < s_target - 1e-14:
            s_new = min(s_done + ds, s_target)
            guess = None
            if options.predictor and s_done > prev[0]:
                guess = u + (s_new - s_done) / (s_done - prev[0]) * (u - prev[1])
            ok, u_new, info = _newton_step(assembler, bc, free, u, s_new, basis, options, guess,
                                           cache, budget)
            if ok:
                prev = (s_done, u)
                u, s_done = u_new, s_new
                history.append((s_new, info["stiffness"]))
                substeps += 1
                halvings = 0  # the cut-back budget is per sub-step
                ds = min(2.0 * ds, ds0)
                continue
            spent = budget.spent()
            cutbacks += 1
            halvings += 1
            ds *= 0.5
            if spent or halvings > options.max_cutbacks:
                reason = info.get("reason", "no convergence")
                if spent and spent not in reason:
                    info["reason"] = f"{reason}; {spent}"
                err = SolverError(failure_message(label, step, s_new, s_done, info, history,
                                                   bc.control, assembler, u))
                out["initial_stiffness"] = history[0][1] if history else None
                out["history"] = history
                out["factorisations"] = cache["factorisations"]
                err.partial = out  # the converged steps before the failure
                raise err
        state = info.get("state")  # the converged Trial at u: its F and R_int, not recomputed
        if state is not None and state.u is u:
            kin, f_int = state.kin, state.r_int
        else:
            kin = assembler.kinematics(u)
            f_int = assembler.internal_force(kin)
        out["u"].append(u.copy())
        out["f_int"].append(f_int)
        out["iterations"].append(budget.iterations)
        out["seconds"].append(time.perf_counter() - budget.t0)
        out["cutbacks"].append(cutbacks)
        out["substeps"].append(substeps)
        out["stiffness"].append(info["stiffness"])
        out["min_detF"].append(float(kin.detF.min()))
        out["residual"].append(info["residual"])
        out["stretch"].append(principal_stretch_range(assembler, u, kin.F))
    out["initial_stiffness"] = history[0][1] if history else None
    out["history"] = history
    out["factorisations"] = cache["factorisations"]
    return out


def _newton_step(assembler, bc, free, u0, s, basis, options, guess, cache, budget):
    """Newton iterations for load factor ``s`` from ``u0`` (or from ``guess`` when it keeps
    det F > 0); returns (ok, u, info); on failure ``u`` is ``u0``.

    ``cache["lin"]`` carries the last factorised tangent between calls (``tangent="auto"``);
    the line search and its watchdog are :mod:`reference_fem.linesearch`.
    """
    target = s * bc.values
    f_ext = s * bc.f_ext
    ref_load = np.linalg.norm(f_ext[free])
    energy_mode = options.line_search == "energy"
    cur = None
    if guess is not None:
        cur = ls.evaluate(assembler, guess, f_ext, free, energy_mode)
    if not isinstance(cur, ls.Trial):
        cur = ls.evaluate(assembler, u0.copy(), f_ext, free, energy_mode)
    info = {"residual": np.inf, "stiffness": np.nan}
    if not isinstance(cur, ls.Trial):
        info["reason"] = cur
        return False, u0, info
    lin, fresh, refresh = cache.get("lin"), False, options.tangent == "newton"
    ckpt, relaxed = None, 0  # watchdog: the last point that passed Armijo, steps since
    for _ in range(options.max_iterations):
        spent = budget.spent()
        if spent:
            info["reason"] = f"{budget.last_reason}; {spent}" if budget.last_reason else spent
            return False, u0, info
        budget.iterations += 1
        if ckpt is not None and relaxed >= options.watchdog:  # back to the checkpoint
            d, ckpt, relaxed = ckpt, None, 0
            t, _alpha = ls.backtrack(assembler, d, f_ext, free, options, True)
        else:
            R = cur.r_int - f_ext
            if lin is None or refresh:
                K_t = assembler.tangent(cur.kin)
                lin = TangentSystem(K_t, free, options.solver, basis, cache.get("condensation"))
                fresh = True
                cache["factorisations"] += 1
            else:
                fresh = False
            du = np.zeros_like(cur.u)
            du[~free] = target - cur.u[~free]
            du[free] = lin.solve(-R[free] - lin.K_fd @ du[~free])
            if not np.isfinite(du).all():
                t = "singular tangent"
            else:
                d = ls.direction(cur, du, R, f_ext, free, lin, energy_mode)
                t = None
                if d.energy_ok and fresh and relaxed < options.watchdog:
                    t = ls.evaluate(assembler, cur.u + du, f_ext, free, True)
                    if isinstance(t, ls.Trial) and ls.armijo(d, t, 1.0, options.armijo):
                        ckpt, relaxed = None, 0
                    elif isinstance(t, ls.Trial):  # a full step on the watchdog's credit
                        ckpt = d if ckpt is None else ckpt
                        relaxed += 1
                    else:
                        t = None
                if t is None:
                    t, _alpha = ls.backtrack(assembler, d, f_ext, free, options, fresh)
                    if isinstance(t, ls.Trial) and ckpt is not None:
                        relaxed += 1
        if not isinstance(t, ls.Trial):
            if not fresh:  # a lagged tangent may be the culprit: refactorise and retry
                refresh = True
                continue
            cache["lin"] = None
            info["reason"] = budget.last_reason = t
            return False, u0, info
        if ckpt is not None and ls.passes_checkpoint(ckpt, t, f_ext, free, options.armijo):
            ckpt, relaxed = None, 0
        norm0 = np.linalg.norm((cur.r_int - f_ext)[free])
        cur = t
        ref = max(ref_load, np.linalg.norm(cur.r_int[~free]), 1e-300)
        info["residual"] = cur.norm / ref
        atol = 1e-12 * max(np.abs(target).max(initial=0.0), 1e-300)
        if info["residual"] <= options.rtol and np.allclose(cur.u[~free], target, rtol=0,
                                                             atol=atol):
            info["stiffness"] = path_stiffness(lin, bc, free)
            info["state"] = cur
            cache["lin"] = lin
            return True, cur.u, info
        # lagged tangent: keep it while it contracts the residual fast enough
        slow = norm0 > 0 and cur.norm > options.contraction * norm0
        refresh = options.tangent == "newton" or slow
    cache["lin"] = None
    info["reason"] = budget.last_reason = f"no convergence in {options.max_iterations} iterations"
    return False, u0, info
