"""Line search of the Newton solver on the total potential, with a watchdog (docs/FEM.md §2).

Along a Newton direction du from u the merit is

.. math::

    \\varphi(\\alpha) = \\Pi_{int}(u + \\alpha\\, du) - \\Pi_{int}(u)
        - \\alpha\\, (f_{ext}\\cdot du + \\hat r_D \\cdot du_D),
    \\qquad \\hat r_D = (R_{int} - f_{ext})_D + K_{DD}\\, du_D + K_{DF}\\, du_F,

the stored energy minus the work of the dead loads and of the prescribed displacements (the
constraint forces taken as dead loads equal to the reactions the linearisation predicts at
the end of the step), so that phi'(0) = -du . K du < 0 for a positive definite tangent, also
when du carries a Dirichlet increment. :func:`backtrack` takes the largest alpha (1, then
safeguarded quadratic interpolation, factor 0.1 .. 0.5 per trial) with det F > 0 at every
quadrature point and the Armijo condition phi(alpha) <= c alpha phi'(0).

A monotone search damps the Newton steps of slender bodies far below 1: the linearised step
of a cantilever moves its points along tangents to their arcs, and the spurious stretch
raises the energy by orders of magnitude, although plain Newton converges from there. The
*watchdog* (Chamberlain, Powell, Lemarechal & Pedersen, Math. Prog. Study 16, 1982) lets up
to ``watchdog`` full steps (det F > 0 kept) go without the Armijo test; the last point that
passed it is the checkpoint, and if the merit, measured from the checkpoint, has not fallen
below its Armijo bound within those steps, the iteration returns to the checkpoint and
backtracks there. Each checkpoint therefore decreases the potential, as a monotone search
does, and the easy problems keep Newton's full steps.

When phi'(0) >= 0 (an indefinite tangent near a limit point) or |phi'(0)| is at round-off
level of the energy (at convergence) the search requires instead a decrease of the free
residual |R_F| (the rule before issue 12; ``line_search="residual"`` uses it always).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "Trial",
    "Direction",
    "direction",
    "evaluate",
    "complete",
    "merit",
    "armijo",
    "passes_checkpoint",
    "backtrack",
]


@dataclass(frozen=True)
class Trial:
    """An evaluated state: u, its kinematics, internal force, stored energy, |R_F| (``r_int``
    None and ``norm`` NaN for an energy-only trial, :func:`evaluate`)."""

    u: np.ndarray
    kin: object
    r_int: np.ndarray | None
    energy: float
    norm: float


@dataclass(frozen=True)
class Direction:
    """A search direction from ``start`` with phi'(0) (``slope``, J) and the work term
    ``work`` = f_ext . du + r_D . du_D (J per unit alpha); ``energy_ok`` says whether the
    energy merit applies (descent and above round-off); ``dirichlet`` whether du carries a
    prescribed increment."""

    start: Trial
    du: np.ndarray
    rD: np.ndarray | None
    slope: float
    work: float
    energy_ok: bool
    dirichlet: bool
    norm0: float


def direction(start: Trial, du, R, f_ext, free, lin, energy_mode: bool) -> Direction:
    """The merit terms of du at ``start`` (module docstring)."""
    dD = du[~free]
    scale = max(np.abs(start.u[~free] + dD).max(initial=0.0), 1e-300)
    dirichlet = bool(np.abs(dD).max(initial=0.0) > 1e-12 * scale)
    slope = work = 0.0
    ok, rD = False, None
    if energy_mode:
        rD = R[~free] + lin.K_dd @ dD + lin.K_fd.T @ du[free]  # predicted reactions
        slope = float(R @ du - rD @ dD)  # = -du . K du
        work = float(f_ext @ du + rD @ dD)
        tiny = 1e3 * np.finfo(float).eps * max(abs(start.energy), 1e-300)
        ok = slope < -tiny
    return Direction(start, du, rD, slope, work, ok, dirichlet, float(np.linalg.norm(R[free])))


def evaluate(assembler, u, f_ext, free, with_energy: bool, with_force: bool = True):
    """The Trial at u, or a reason string when det F <= 0 somewhere.

    ``with_force=False`` evaluates only the energy (``r_int`` None, ``norm`` NaN): the trials
    of an Armijo search that may be rejected; :func:`complete` adds R_int to an accepted one.
    """
    kin = assembler.kinematics(u)
    if not kin.detF.min() > 0:
        return "det F <= 0 at a quadrature point"
    e = assembler.energy(kin) if with_energy else 0.0
    t = Trial(u, kin, None, e, float("nan"))
    return complete(assembler, t, f_ext, free) if with_force else t


def complete(assembler, t: Trial, f_ext, free) -> Trial:
    """``t`` with its internal force R_int and |R_F| (from its kinematics, not recomputed)."""
    if t.r_int is not None:
        return t
    r = assembler.internal_force(t.kin)
    return Trial(t.u, t.kin, r, t.energy, float(np.linalg.norm((r - f_ext)[free])))


def merit(d: Direction, trial: Trial, alpha: float) -> float:
    """phi(alpha) of the module docstring for an evaluated trial at u + alpha du."""
    return (trial.energy - d.start.energy) - alpha * d.work


def armijo(d: Direction, trial: Trial, alpha: float, c: float) -> bool:
    phi = merit(d, trial, alpha)
    return bool(np.isfinite(phi) and phi <= c * alpha * d.slope)


def passes_checkpoint(d: Direction, trial: Trial, f_ext, free, c: float) -> bool:
    """Watchdog test: has the merit measured from the checkpoint d.start fallen below the
    Armijo bound c phi'(0) of a full step there?"""
    if not d.energy_ok:
        return False
    du = trial.u - d.start.u
    work = float(f_ext @ du) + (float(d.rD @ du[~free]) if d.rD is not None else 0.0)
    phi = (trial.energy - d.start.energy) - work
    return bool(np.isfinite(phi) and phi <= c * d.slope)


def backtrack(assembler, d: Direction, f_ext, free, options, fresh: bool = True):
    """Largest accepted alpha along d (module docstring): returns (Trial, alpha) or
    (reason, None). A lagged tangent (``fresh=False``) must also lower |R_F|."""
    energy_mode = options.line_search == "energy"
    alpha, reason = 1.0, "line search found no decrease"
    while alpha >= options.min_alpha:
        # an Armijo trial needs only the energy; R_int is added when it is accepted
        t = evaluate(assembler, d.start.u + alpha * d.du, f_ext, free, energy_mode,
                     with_force=not d.energy_ok)
        if isinstance(t, str):
            reason = t
            alpha *= 0.5
            continue
        if d.energy_ok:
            if armijo(d, t, alpha, options.armijo):
                t = complete(assembler, t, f_ext, free)
                if not (fresh or d.dirichlet or t.norm < d.norm0):
                    return "lagged tangent did not lower the residual", None
                return t, alpha
            phi = merit(d, t, alpha)
            denom = 2.0 * (phi - d.slope * alpha)  # safeguarded quadratic interpolation
            a_q = -d.slope * alpha**2 / denom if np.isfinite(phi) and denom > 0 else 0.5 * alpha
            alpha = float(np.clip(a_q, 0.1 * alpha, 0.5 * alpha))
            continue
        if d.dirichlet or t.norm < d.norm0 or d.norm0 == 0:
            return t, alpha
        alpha *= 0.5
    return reason, None
