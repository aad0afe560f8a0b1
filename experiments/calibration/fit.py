"""The fit: free parameters of a closure by least squares against FEM targets (docs/MODEL.md §9
"calibrate K_c from a small-load FEM run", generalised to every closure).

For each closure the free parameters (:data:`FREE_PARAMETERS`) are fitted by
``scipy.optimize.least_squares`` in log space (all are positive) to the residuals

- the quasi-static contact load-displacement curve at the reference's load levels (a force
  staircase, each level held to the §4 equilibrium, continuing from the previous level), and
- the surface displacement field at the final load, node by node (triangle nets share the FEM
  surface nodes),

both divided by the reference contact displacement at the final load and by sqrt(count), so that
their norms are the relative RMS curve error and the relative RMS field error. Several load
cases are fitted together; the error on *held-out* cases (other load direction, magnitude,
contact point, shape) is reported next to the fit residuals, so that calibration is not mistaken
for accuracy.

Not fitted: the damping gamma and the isotropic conductivity k, because the quasi-static
(equilibrium) response does not depend on them (docs/MODEL.md §3 F1, §4 A "gamma changes only the
transient"); a conductivity contrast only matters with ``model.conductivity_map``, which the
validation scenes do not use.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from experiments.calibration.case_model import CaseModel
from experiments.calibration.staircase import quasi_static_response
from experiments.calibration.target import Reference
from heatsim.errors import ParameterError

__all__ = ["FreeParameter", "FREE_PARAMETERS", "case_residuals", "case_errors", "calibrate"]


@dataclass(frozen=True)
class FreeParameter:
    """A positive ``ModelParameters`` field fitted in log space; ``doc`` says what it does."""

    key: str
    doc: str


FREE_PARAMETERS: dict[str, tuple[FreeParameter, ...]] = {
    "A": (FreeParameter("K_c", "tether stiffness K_c (N/m), kappa_i = K_c A_i / A_c"),
          FreeParameter("young", "source modulus E_s (Pa): S_H = |F| / K_H(E_s), so the "
                        "thermal load q_c = |F| S_H / A_c scales as 1 / E_s")),
    "T": (FreeParameter("young", "displacement scale: the contact moves S_H = |F| / K_H(E_s)"),),
    "E": (FreeParameter("spring_stiffness", "edge spring k_s (N/m)"),
          FreeParameter("young", "source modulus E_s (Pa), scale of the thermal load")),
    "M": (FreeParameter("spring_stiffness", "edge spring k_s (N/m)"),
          FreeParameter("K_c", "tether stiffness K_c (N/m)")),
}


def case_residuals(d_model, U_model, ref: Reference, w_curve: float = 1.0,
                   w_field: float = 1.0) -> np.ndarray:
    """Residual vector: curve part ``w_curve (d_m - d_ref) / (s sqrt(k))`` and field part
    ``w_field (U_m - U_ref) / (s sqrt(n))`` (s = |d_ref| at the final load), so their norms are
    the relative RMS curve and field errors."""
    s = ref.scale
    rc = w_curve * (np.asarray(d_model) - ref.displacement) / (s * math.sqrt(len(ref.forces)))
    rf = w_field * (np.asarray(U_model) - ref.field).ravel() / (s * math.sqrt(len(ref.field)))
    return np.concatenate([rc, rf])


def case_errors(d_model, U_model, ref: Reference) -> dict:
    """Relative errors of one case: curve RMS, field RMS and max, contact displacement."""
    s = ref.scale
    err = np.linalg.norm(np.asarray(U_model) - ref.field, axis=1)
    return {
        "curve_rms": float(np.sqrt(np.mean((np.asarray(d_model) - ref.displacement) ** 2)) / s),
        "field_rms": float(np.sqrt(np.mean(err ** 2)) / s),
        "field_max": float(err.max() / s),
        "contact": float((d_model[-1] - ref.displacement[-1]) / s),
    }


_FAILED = 10.0  # residual entry of a run that went unstable or did not settle


def _evaluate(cm: CaseModel, values: dict, ref: Reference, hold: float):
    model = cm.model(values)
    d, U, traj = quasi_static_response(model, ref.forces, ref.direction, hold)
    ok = traj.status == "ok" and np.all(np.isfinite(U))
    return d, U, ok, traj


class _Budget(Exception):
    """The residual evaluations are used up."""


def calibrate(closure: str, fit: list[tuple[CaseModel, Reference]],
              held_out: list[tuple[CaseModel, Reference]] = (), keys=None, initial=None,
              bounds_factor: float = 100.0, max_evaluations: int = 40, hold: float = 5.0,
              w_curve: float = 1.0, w_field: float = 1.0, progress: bool = False,
              name: str | None = None) -> dict:
    """Fit the free parameters of ``closure`` to the references of the ``fit`` cases.

    fit, held_out : lists of (CaseModel, Reference); keys : parameter names (default
    :data:`FREE_PARAMETERS` of the closure); initial : starting values (default: the model's
    defaults, K_c = K_H, k_s = E h); the search is in log space within ``bounds_factor`` of the
    start; ``max_evaluations`` caps the residual evaluations (Jacobian columns included).

    Returns the calibration record (JSON-able): parameters, initial, cost, residual norms per
    fitted case, errors per held-out case, evaluations, status, message, wall time.
    """
    from scipy.optimize import least_squares

    if keys is None:
        if closure not in FREE_PARAMETERS:
            raise ParameterError(f"closure: calibratable closures {sorted(FREE_PARAMETERS)} "
                                 f"(L and W have no static equilibrium, docs/MODEL.md §3 F3, §4); "
                                 f"got {closure!r}")
        keys = [p.key for p in FREE_PARAMETERS[closure]]
    keys = list(keys)
    if not fit:
        raise ParameterError("fit: at least one (CaseModel, Reference) pair is needed")
    x_init = initial or fit[0][0].initial(keys)
    x0 = np.log([float(x_init[k]) for k in keys])
    lb, ub = x0 - math.log(bounds_factor), x0 + math.log(bounds_factor)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=max_evaluations, desc=f"calibrate {closure}", unit="eval",
                   leave=False)
    n_eval = [0]
    cache: dict[tuple, np.ndarray] = {}
    state: dict = {}

    def fun(x):
        key = tuple(np.round(x, 12))
        if key in cache:
            return cache[key]
        if n_eval[0] >= max_evaluations:
            raise _Budget()
        n_eval[0] += 1
        if bar is not None:
            bar.update(1)
        values = dict(zip(keys, np.exp(x).tolist(), strict=True))
        parts = []
        for cm, ref in fit:
            d, U, ok, _ = _evaluate(cm, values, ref, hold)
            r = case_residuals(d, U, ref, w_curve, w_field)
            parts.append(r if ok else np.full_like(r, _FAILED))
        out = np.concatenate(parts)
        cache[key] = out
        state["best"] = min(cache.items(), key=lambda kv: float(kv[1] @ kv[1]))
        return out

    t0 = time.perf_counter()
    status, message = "ok", ""
    try:
        sol = least_squares(fun, x0, bounds=(lb, ub), method="trf", diff_step=1e-3,
                            x_scale=1.0, xtol=1e-6, ftol=1e-8, gtol=1e-8)
        x_best, message = sol.x, str(sol.message)
    except _Budget:
        x_best = np.asarray(state["best"][0])
        status, message = "budget", f"stopped at max_evaluations={max_evaluations}"
    finally:
        if bar is not None:
            bar.close()
    values = dict(zip(keys, np.exp(x_best).tolist(), strict=True))
    r_best = fun(x_best) if tuple(np.round(x_best, 12)) in cache else None
    record = {
        "name": name or f"{closure}",
        "closure": closure,
        "parameters": values,
        "initial": {k: float(x_init[k]) for k in keys},
        "log_space": True,
        "bounds_factor": bounds_factor,
        "cost": float(0.5 * r_best @ r_best) if r_best is not None else float("nan"),
        "evaluations": n_eval[0],
        "status": status,
        "message": message,
        "weights": {"curve": w_curve, "field": w_field},
        "fit_cases": [ref.case for _, ref in fit],
        "held_out_cases": [ref.case for _, ref in held_out],
        "residuals": {},
        "held_out_errors": {},
        "initial_errors": {},
    }
    for group, pairs in (("residuals", fit), ("held_out_errors", held_out)):
        for cm, ref in pairs:
            d, U, ok, traj = _evaluate(cm, values, ref, hold)
            e = case_errors(d, U, ref)
            e["status"] = traj.status if ok else "failed"
            e["equilibrium"] = bool(traj.equilibrium)
            record[group][ref.case] = e
            d0, U0, ok0, _ = _evaluate(cm, None, ref, hold)
            record["initial_errors"][ref.case] = case_errors(d0, U0, ref)
    record["wall_time"] = time.perf_counter() - t0
    return record
