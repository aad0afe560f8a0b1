"""Calibration of the surface models' free parameters against a St Venant-Kirchhoff reference
(MODEL_SPEC §9 "calibrate K_c from a small-load FEM run", generalised to every closure).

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
for accuracy. Results are stored as ``results/calibration/<name>.json``;
:func:`load_calibration` reads them back and :func:`calibrated_parameters` applies them.

Not fitted: the damping gamma and the isotropic conductivity k, because the quasi-static
(equilibrium) response does not depend on them (MODEL_SPEC §3 F1, §4 A "gamma changes only the
transient"); a conductivity contrast only matters with ``model.conductivity_map``, which the
validation scenes do not use.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from experiments.errors import SceneError
from heatsim.errors import ParameterError
from heatsim.model.protocols import Protocol, Segment, _unit

__all__ = [
    "FreeParameter",
    "FREE_PARAMETERS",
    "Staircase",
    "kinematic_ramp",
    "Reference",
    "LoadCase",
    "CaseModel",
    "reference_from_fem",
    "svk_reference",
    "case_scene",
    "standard_cases",
    "quasi_static_response",
    "case_residuals",
    "case_errors",
    "calibrate",
    "save_calibration",
    "load_calibration",
    "calibrated_parameters",
    "calibrate_command",
    "CALIBRATION_DIR",
]

CALIBRATION_DIR = Path("results") / "calibration"
#: heat options that only some heat solves accept (heatsim.heat.solves)
_KIND_ONLY = ("sweeps", "method", "omega", "safety", "on_large_dt")


# ------------------------------------------------------------------------------- parameters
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


def _initial_value(key: str, model) -> float:
    p = model.params
    if key == "K_c":
        return float(model.K_c)
    if key == "spring_stiffness":
        return float(p.spring_stiffness if p.spring_stiffness is not None
                     else p.young * p.thickness)
    return float(getattr(p, key))


# ------------------------------------------------------------------------------- protocol
@dataclass(frozen=True)
class Staircase(Protocol):
    """Force levels ``forces`` (N, increasing magnitudes), each applied and held for ``hold`` s;
    a hold ends early at the §4 equilibrium, so the curve is quasi-static."""

    forces: tuple
    hold: float
    direction: np.ndarray = field(default=(0.0, 0.0, -1.0))
    ramp: float = 0.0
    kind = "force"

    def __post_init__(self):
        f = tuple(float(x) for x in self.forces)
        if not f or any(not (math.isfinite(x) and x > 0) for x in f):
            raise ParameterError(f"forces: expected positive finite levels; got {self.forces!r}")
        if not (math.isfinite(self.hold) and self.hold > 0):
            raise ParameterError(f"hold: allowed range (0, inf); got {self.hold!r}")
        object.__setattr__(self, "forces", f)
        object.__setattr__(self, "direction", _unit(self.direction))
        if not (math.isfinite(self.ramp) and self.ramp >= 0):
            raise ParameterError(f"ramp: allowed range [0, inf); got {self.ramp!r}")
        segs, prev = [], 0.0
        for x in f:
            if self.ramp > 0:
                segs.append(Segment("ramp", float(self.ramp), prev, x))
            segs.append(Segment("hold", float(self.hold), x, x))
            prev = x
        object.__setattr__(self, "segments", tuple(segs))

    @property
    def level_ends(self) -> np.ndarray:
        """End time of each level (s)."""
        return (self.hold + self.ramp) * np.arange(1, len(self.forces) + 1)


def kinematic_ramp(model, forces, fraction: float = 0.5) -> float:
    """Ramp time (s) into each level for a kinematic contact (closure T), so that the contact
    moves at most ``fraction`` of the shortest edge per step (the §5 motion guard rejects a
    jump of more than one edge length); 0 for force-driven contacts."""
    if not model.closure.kinematic_contact:
        return 0.0
    f = np.abs(np.diff(np.r_[0.0, np.asarray(forces, float)]))
    jump = float(f.max()) / model.K_H
    dt = model.time_step_bound(float(np.max(np.abs(forces))))[0]
    if model.options.dt is not None:
        dt = model.options.dt
    n = math.ceil(jump / (fraction * model.L_min))
    return 0.0 if n <= 1 else n * dt


# ------------------------------------------------------------------------------- references
@dataclass(frozen=True)
class Reference:
    """An FEM target: load levels, contact displacements and the final surface field.

    forces, displacement : (k,) contact force magnitude (N) and displacement along the load
    direction (m) at the matched load levels (the zero state excluded); field : (n, 3) surface
    displacement at the last level, on the surface model's nodes; direction : (3,) unit load
    direction; meta : solver details (model, level, dofs, wall time).
    """

    case: str
    forces: np.ndarray
    displacement: np.ndarray
    field: np.ndarray
    direction: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def scale(self) -> float:
        """|contact displacement| at the final load (m): the normalisation of every error."""
        return abs(float(self.displacement[-1]))

    def save(self, path) -> None:
        from experiments.sweep.store import atomic_save_npz

        atomic_save_npz(path, forces=self.forces, displacement=self.displacement,
                        field=self.field, direction=self.direction,
                        meta=np.array(json.dumps(dict(self.meta, case=self.case))))

    @classmethod
    def load(cls, path) -> Reference:
        with np.load(path) as z:
            meta = json.loads(str(z["meta"]))
            return cls(meta.pop("case"), z["forces"], z["displacement"], z["field"],
                       z["direction"], meta)


def reference_from_fem(case: str, res, n_nodes: int, direction, levels=None,
                       field_nodes: np.ndarray | None = None) -> Reference:
    """A :class:`Reference` from an ``FEMResult``: its load steps ``levels`` (indices into the
    path, default every step but 0) and the final surface displacement of the first ``n_nodes``
    surface nodes (or ``field_nodes`` (n, 3), already interpolated)."""
    f = np.abs(np.asarray(res.force, float))
    d = np.asarray(res.displacement, float)
    idx = np.arange(1, len(f)) if levels is None else np.asarray(levels, dtype=np.int64)
    U = (np.asarray(res.surface_displacement[-1])[:n_nodes] if field_nodes is None
         else np.asarray(field_nodes, float))
    meta = {"model": res.model, "n_dofs": int(res.n_dofs), "n_tets": int(res.n_tets),
            "wall_time": float(res.wall_time), "order": int(res.order)}
    return Reference(case, f[idx], d[idx], np.ascontiguousarray(U),
                     _unit(direction), meta)


def svk_reference(scene, kind: str = "svk", cache_dir=None, levels=None) -> Reference:
    """Solve (or read from ``cache_dir``) the FEM reference of ``scene`` on its HCA mesh nodes.

    The cache file is ``<cache_dir>/<kind>_<scene.run_id>.npz``.
    """
    from experiments.run.build import build_contact, build_mesh, load_direction
    from experiments.run.simulate import run_reference

    path = None
    if cache_dir is not None:
        path = Path(cache_dir) / f"{kind}_{scene.run_id}.npz"
        if path.exists():
            return Reference.load(path)
    mesh = build_mesh(scene)
    contact = build_contact(scene, mesh)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res, _, u_ref = run_reference(scene, kind, mesh, contact)
    ref = reference_from_fem(scene.name, res, mesh.n_nodes, load_direction(scene), levels,
                             field_nodes=u_ref)
    ref.meta["references.level"] = int(scene["references.level"])
    ref.meta["references.n_layers"] = int(scene["references.n_layers"])
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        ref.save(path)
    return ref


# ------------------------------------------------------------------------------- load cases
@dataclass(frozen=True)
class LoadCase:
    """A named variant of the base scene: dotted scene overrides (scene units)."""

    name: str
    overrides: dict
    role: str = "fit"  # "fit" or "held_out"


def case_scene(base, case: LoadCase):
    """The Scene of ``case``: the base scene's given keys with the case's overrides."""
    from experiments.scene.scene import load_scene

    given = dict(base.given)
    given.update(case.overrides)
    given.pop("name", None)
    return load_scene(given, name=f"{base.name}-{case.name}")


def standard_cases(base) -> list[LoadCase]:
    """Fit on the base load (compressive) at two magnitudes; hold out the other direction,
    a third magnitude, an off-axis contact point and the ellipsoid (eps = 1, 1)."""
    peak = float(base.given.get("load.peak", base["load.peak"]))
    direction = base["load.direction"]
    other = "tensile" if direction == "compressive" else "compressive"
    a = base["geometry.a"]
    off = [0.5 * a[0], 0.0, a[2]]
    return [
        LoadCase("small", {"load.peak": peak}, "fit"),
        LoadCase("large", {"load.peak": 4.0 * peak}, "fit"),
        LoadCase("other_direction", {"load.peak": 4.0 * peak, "load.direction": other},
                 "held_out"),
        LoadCase("other_magnitude", {"load.peak": 2.5 * peak}, "held_out"),
        LoadCase("other_contact", {"load.peak": 2.0 * peak, "contact.kind": "point",
                                   "contact.point": off}, "held_out"),
        LoadCase("other_shape", {"load.peak": 2.0 * peak, "geometry.eps": [1.0, 1.0]},
                 "held_out"),
    ]


# ------------------------------------------------------------------------------- the model
class CaseModel:
    """Builds the surface model of one scene for parameter sets (mesh, supports, contact built
    once); ``closure`` may differ from the scene's (e.g. "M", the mass-spring baseline)."""

    def __init__(self, scene, closure: str | None = None, option_changes: dict | None = None):
        from experiments.run.build import (
            build_contact,
            build_mesh,
            build_options,
            build_parameters,
            build_supports,
        )

        self.scene = scene
        self.mesh = build_mesh(scene)
        self.supports = build_supports(scene, self.mesh)
        self.contact = build_contact(scene, self.mesh)
        self.params = build_parameters(scene, self.mesh)
        opts = build_options(scene)
        self.closure = closure or opts.closure
        # energy_growth: a new staircase level after an equilibrium multiplies the kinetic
        # energy by ~1e11, which the blow-up guard would take for an instability
        changes = {"closure": self.closure, "energy_growth": STAIRCASE_ENERGY_GROWTH}
        if self.closure == "M":
            changes.update(saturation=False, heat="steady")
        changes.update(option_changes or {})
        self.options = opts.with_values(**changes)
        # kind-specific heat options (relaxation sweeps, ...) go to an explicitly built heat
        # solve: the model passes options.heat_options to its steady probe solve as well,
        # which rejects them
        ho = dict(self.options.heat_options)
        self._kind_options = {k: ho.pop(k) for k in list(ho) if k in _KIND_ONLY}
        if self._kind_options:
            self.options = self.options.with_values(heat_options=ho)
        self._default = None

    def model(self, values: dict | None = None):
        """A fresh HeatAnalogyModel with ``ModelParameters`` fields ``values`` changed."""
        from heatsim.model import HeatAnalogyModel

        p = self.params.with_values(**values) if values else self.params
        if self.closure == "M":
            from heatsim.model.mass_spring import mass_spring_model

            if "K_c" not in (values or {}) and p.K_c is None:
                p = p.with_values(K_c=self.default_model().K_H)
            return mass_spring_model(self.mesh, self.supports, self.contact, p, self.options)
        heat = None
        if self._kind_options:
            from heatsim.heat.solves import make_heat_solve

            aniso = ("isotropic" if self.options.anisotropy == "conservative"
                     and not isinstance(p.conductivity, np.ndarray) else self.options.anisotropy)
            heat = make_heat_solve(self.options.heat_kind, self.mesh, p.conductivity,
                                   p.capacity, self.supports, T0=p.T0, anisotropy=aniso,
                                   geometry=("rest" if self.options.geometry == "rest"
                                             or self.closure == "T" else "current"),
                                   **dict(self.options.heat_options), **self._kind_options)
        return HeatAnalogyModel(self.mesh, self.supports, self.contact, p, self.options,
                                heat_solve=heat)

    def default_model(self):
        if self._default is None:
            from heatsim.model import HeatAnalogyModel

            opts = self.options if self.closure != "M" else self.options.with_values(closure="A")
            self._default = HeatAnalogyModel(self.mesh, self.supports, self.contact,
                                             self.params, opts)
        return self._default

    def initial(self, keys) -> dict:
        m = self.default_model()
        return {k: _initial_value(k, m) for k in keys}


def quasi_static_response(model, forces, direction, hold: float = 5.0):
    """Run a :class:`Staircase` through ``model``: (contact displacement (k,), final surface
    displacement (n, 3), trajectory). Levels that did not reach equilibrium are flagged in
    ``trajectory.equilibrium`` (last level) and ``status``."""
    prot = Staircase(tuple(forces), hold, direction, kinematic_ramp(model, forces))
    ends = prot.level_ends
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = model.simulate(prot, output_times=list(ends), record_every=10 ** 9,
                              on_instability="return")
    keys = np.asarray(sorted(traj.positions))
    c = model.contact
    d_hat = prot.direction
    d = np.empty(len(ends))
    for k, t in enumerate(ends):
        key = float(keys[np.argmin(np.abs(keys - t))])
        d[k] = float((traj.positions[key][c] - model.X[c]) @ d_hat)
    U = np.asarray(traj.final_positions) - model.X
    return d, U, traj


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


STAIRCASE_ENERGY_GROWTH = 1e30
_FAILED = 10.0  # residual entry of a run that went unstable or did not settle


def _evaluate(cm: CaseModel, values: dict, ref: Reference, hold: float):
    model = cm.model(values)
    d, U, traj = quasi_static_response(model, ref.forces, ref.direction, hold)
    ok = traj.status == "ok" and np.all(np.isfinite(U))
    return d, U, ok, traj


# ------------------------------------------------------------------------------- the fit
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
                                 f"(L and W have no static equilibrium, MODEL_SPEC §3 F3, §4); "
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

    class _Budget(Exception):
        pass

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
        best = min(cache.items(), key=lambda kv: float(kv[1] @ kv[1]))
        state["best"] = best
        return out

    state: dict = {}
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


# ------------------------------------------------------------------------------- storage
def save_calibration(record: dict, root=None) -> Path:
    """Write ``<root>/<record['name']>.json`` atomically (root default results/calibration)."""
    from experiments.sweep.store import atomic_write_json

    root = Path(root) if root is not None else CALIBRATION_DIR
    root.mkdir(parents=True, exist_ok=True)
    path = root / f"{record['name']}.json"
    atomic_write_json(path, record)
    return path


def load_calibration(name: str, root=None) -> dict:
    """The stored calibration ``name`` (a name in results/calibration, or a .json path)."""
    p = Path(name)
    if p.suffix != ".json":
        p = (Path(root) if root is not None else CALIBRATION_DIR) / f"{name}.json"
    if not p.exists():
        raise SceneError(f"calibration {name!r} not found (looked for {p}); run "
                         f"`heatsim calibrate` first")
    with open(p) as fh:
        return json.load(fh)


def calibrated_parameters(params, record: dict):
    """``ModelParameters`` with the calibrated values of ``record`` applied."""
    return params.with_values(**{k: float(v) for k, v in record["parameters"].items()})


# ------------------------------------------------------------------------------- command
def calibrate_command(path, quick: bool = False, out=None, closures=None,
                      progress: bool = True, reference_level: int | None = None) -> list[dict]:
    """``heatsim calibrate SCENE_OR_SWEEP``: calibrate each closure against SVK.

    A scene gives the base case of :func:`standard_cases`; a sweep's scenes are all fitted (the
    held-out cases are derived from its first scene). ``closures`` default: the scene's closure.
    Writes ``<out>/<scene>-<closure>.json`` (out default results/calibration) and returns the
    records. ``quick``: one load level per case, two held-out cases, 12 evaluations.
    """
    from experiments.scene.scene import load_scene, read_toml

    data = read_toml(path)
    if "scene" in data and ("grid" in data or "set" in data):
        from experiments.sweep.sweep import load_sweep

        scenes = list(load_sweep(path, quick=quick).scenes)
        base = scenes[0]
        fit_scenes = scenes
    else:
        base = load_scene(path, quick=quick)
        fit_scenes = None
    if reference_level is not None:
        base = load_scene(dict(base.given, **{"references.level": reference_level}),
                          name=base.name)
    cases = standard_cases(base)
    if quick:
        cases = [c for c in cases if c.name in ("small", "large", "other_direction")]
    fit_cases = [c for c in cases if c.role == "fit"]
    held = [c for c in cases if c.role == "held_out"]
    fit_sc = fit_scenes if fit_scenes is not None else [case_scene(base, c) for c in fit_cases]
    held_sc = [case_scene(base, c) for c in held]
    cache = Path(out or CALIBRATION_DIR) / "references"
    levels = [-1] if quick else None

    def refs(scs):
        return [svk_reference(s, cache_dir=cache, levels=_levels(s, levels)) for s in scs]

    fit_refs, held_refs = refs(fit_sc), refs(held_sc)
    records = []
    for cl in closures or [base["model.closure"]]:
        fit = [(CaseModel(s, cl), r) for s, r in zip(fit_sc, fit_refs, strict=True)]
        ho = [(CaseModel(s, cl), r) for s, r in zip(held_sc, held_refs, strict=True)]
        rec = calibrate(cl, fit, ho, max_evaluations=12 if quick else 40, progress=progress,
                        name=f"{base.name}-{cl}")
        rec["scene"] = str(path)
        save_calibration(rec, out)
        records.append(rec)
    return records


def _levels(scene, levels):
    if levels is not None:
        return levels
    n = int(scene["references.svk_steps"])
    return list(range(max(1, n // 4), n + 1, max(1, n // 4)))[-4:]
