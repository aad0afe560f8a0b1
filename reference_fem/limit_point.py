"""Limit points of a Newton load path: the load-path stiffness, its extrapolation to zero, the
principal stretches reached, and the message a failed solve gives (docs/FEM.md §2 pitfalls).
"""

from __future__ import annotations

import numpy as np

__all__ = ["path_stiffness", "principal_stretch_range", "limit_load_factor", "failure_message",
           "law_label"]


def path_stiffness(lin, bc, free) -> float:
    """Stiffness of the load path at the current tangent (N/m; < 0 past a limit point).

    Force control: |f|^2 / (f . K_ff^-1 f). Displacement control: the Schur complement
    v . (K_dd - K_df K_ff^-1 K_fd) v along the prescribed pattern v, normalised by |v|^2.
    """
    f = bc.f_ext[free]
    if np.any(f):
        return float(f @ f / (f @ lin.solve(f)))
    v = bc.values
    if not np.any(v):
        return float("nan")
    g = lin.K_fd @ v
    return float((v @ (lin.K_dd @ v) - g @ lin.solve(g)) / (v @ v))


def principal_stretch_range(assembler, u, F=None) -> tuple[float, float]:
    """Smallest and largest principal stretch sqrt(eig(F^T F)) over all quadrature points
    (``F (M, Q, 3, 3)`` of u when the caller has it, else computed)."""
    if F is None:
        F = assembler.kinematics(u).F
    ev = np.linalg.eigvalsh(np.swapaxes(F, -1, -2) @ F)
    ev = np.sqrt(np.clip(ev, 0.0, None))
    return float(ev[..., 0].min()), float(ev[..., 2].max())


def law_label(assembler) -> str:
    name = getattr(assembler.law, "name", type(assembler.law).__name__)
    return {"svk": "SVK", "neo_hookean": "neo-Hookean", "linear": "linear"}.get(name, name)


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


def failure_message(label, step, s, s_done, info, history, control, assembler, u):
    rel = info.get("residual", float("nan"))
    msg = (
        f"{label} Newton cannot go on at load step {step} (load factor {s:.6g}): relative "
        f"residual {rel:.3e} after cut-backs ({info.get('reason', 'no convergence')}); last "
        f"converged load factor {s_done:.6g}"
    )
    s_lim = limit_load_factor(history)
    ratio = history[-1][1] / history[0][1] if history else 1.0
    lo, hi = principal_stretch_range(assembler, u)
    limit_stretch = 1.0 / np.sqrt(3.0)
    if ratio < 0.1 or (np.isfinite(s_lim) and s_lim < 1.05 * s):
        msg += (
            f"; limit point near load factor {s_lim:.4g}: the load-path stiffness fell to "
            f"{ratio:.3g} of its initial value"
        )
        if control == "force":
            msg += " (use displacement control or a smaller load)"
    msg += f"; smallest principal stretch reached {lo:.4f} (largest {hi:.4f})"
    if getattr(assembler.law, "has_compression_limit", False) and lo < 0.75:
        msg += (
            f"; SVK softens in compression (docs/FEM.md §2): its uniaxial compressive limit "
            f"stretch is 1/sqrt(3) = {limit_stretch:.4f}"
        )
        if control != "force":
            msg += ", the material under the patch is past its compressive peak: use a smaller " \
                   "displacement or the neo-Hookean law"
    return msg
