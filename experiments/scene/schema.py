"""The scene schema: every key, its type, range, default, unit and MODEL_SPEC section.

A scene is a nested TOML table; inside the toolkit it is flattened to dotted keys
(``model.damping``). :data:`SCHEMA` lists every valid key. :func:`validate_value` checks one
value against its :class:`Field` and :func:`unknown_key_message` builds the "did you mean"
message (difflib). docs/SCENES.md is generated from this table by :func:`schema_markdown`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from experiments.errors import SceneError
from experiments.scene.units import DIMENSIONS, LOAD_DIMENSIONS

__all__ = ["Field", "SCHEMA", "SECTIONS", "STUDY_KINDS", "validate_value",
           "unknown_key_message", "flatten", "schema_markdown"]

AUTO = "auto"


@dataclass(frozen=True)
class Field:
    """One scene key.

    kind is one of ``float, int, bool, str, choice, floats, ints, strs, regions, cases``; ``floats``
    etc. are lists (``size`` fixes the length). ``auto`` allows the string "auto" besides a
    value. ``lo``/``hi`` bound numbers (``open_lo``/``open_hi`` exclude the bound).
    ``dim`` is the dimension name of experiments.scene.units (``"load"``: force or length, set by
    ``load.control``). ``hashed_at_default = False``: the key is left out of the run id while it
    has its default (keys added after results were stored keep those results' run ids).
    """

    key: str
    kind: str
    default: Any
    doc: str
    dim: str = "none"
    lo: float | None = None
    hi: float | None = None
    open_lo: bool = False
    open_hi: bool = False
    choices: tuple = ()
    size: int | None = None
    auto: bool = False
    spec: str = ""
    hashed_at_default: bool = True

    def range_text(self) -> str:
        """The allowed values, as the error messages and the docs state them."""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "strs" and self.choices:
            return "a list of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        if self.kind == "regions":
            return "a list of tables {shape = 'box'|'sphere', ..., factor > 0}"
        if self.kind == "cases":
            return "a list of tables {name = '...', set = {scene keys}}"
        parts = []
        if self.lo is not None or self.hi is not None:
            lo = "-inf" if self.lo is None else f"{self.lo:g}"
            hi = "inf" if self.hi is None else f"{self.hi:g}"
            lb = "(" if (self.open_lo or self.lo is None) else "["
            rb = ")" if (self.open_hi or self.hi is None) else "]"
            parts.append(f"{lb}{lo}, {hi}{rb}")
        base = {"float": "a finite number", "int": "an integer", "str": "a string",
                "floats": "a list of finite numbers", "ints": "a list of integers",
                "strs": "a list of strings"}[self.kind]
        if self.size is not None:
            base += f" of length {self.size}"
        txt = base + (" in " + parts[0] if parts else "")
        if self.auto:
            txt += ' or "auto"'
        if self.key == "model.mass":
            txt += ' or "lumped"'
        return txt


def _f(key, kind, default, doc, **kw) -> Field:
    return Field(key, kind, default, doc, **kw)


_CLOSURES = ("L", "A", "T", "E", "W", "M")
#: values of study.kind (experiments.studies.kinds.STUDIES has one Study for each)
STUDY_KINDS = ("scene", "pareto", "calibration")
_FIELDS = [
    # -- identity -------------------------------------------------------------------------
    _f("name", "str", "", "Scene name; default: the file stem. Names the output directory."),
    _f("description", "str", "", "Free text; not part of the run id."),
    # -- units ----------------------------------------------------------------------------
    _f("units.length", "choice", "m", "Length unit of every length-valued key.",
       choices=("m", "cm", "mm"), spec="§8.1"),
    _f("units.force", "choice", "N", "Force unit of every force-valued key (kgf = 9.80665 N).",
       choices=("N", "kgf"), spec="§8.1"),
    _f("units.preset", "choice", "none",
       "'seed': cm, kgf, m = 1, a = 1, T0 = 0, k = 0.4, damping = 10 as defaults.",
       choices=("none", "seed"), spec="§8.1-3"),
    # -- geometry -------------------------------------------------------------------------
    _f("geometry.shape", "choice", "superquadric", "Body shape.",
       choices=("superquadric", "plane", "sphere"), spec="§7"),
    _f("geometry.mesh", "choice", "triangle", "Surface net: rectangular u-v grid (Eq. 9/10) "
       "or triangle net (Eq. 11/12).", choices=("grid", "triangle"), spec="§2, §7"),
    _f("geometry.a", "floats", [0.05, 0.05, 0.04], "Superquadric semi-axes a1, a2, a3.",
       dim="length", size=3, lo=0.0, open_lo=True, spec="§7"),
    _f("geometry.eps", "floats", [0.7, 0.7], "Superquadric exponents eps1, eps2.",
       size=2, lo=0.0, hi=4.0, open_lo=True, spec="§7"),
    _f("geometry.n_u", "int", 20, "Nodes along u (superquadric rings: around; plane: x).",
       lo=3, hi=2000),
    _f("geometry.n_v", "int", 20, "Nodes along v (superquadric: rings; plane: y).",
       lo=3, hi=2000),
    _f("geometry.level", "int", 0, "Refinement level: n_u and n_v are doubled `level` times "
       "(about 4**level times the nodes); sphere: icosphere level.", lo=0, hi=6),
    _f("geometry.size", "floats", [0.1, 0.1], "Plane side lengths (x, y).", dim="length",
       size=2, lo=0.0, open_lo=True, spec="§7"),
    _f("geometry.radius", "float", 0.05, "Sphere radius.", dim="length", lo=0.0, open_lo=True),
    _f("geometry.split", "choice", "checkerboard", "Quad split of triangle nets "
       "(checkerboard removes the F2 orientation bias).",
       choices=("checkerboard", "short", "diagonal"), spec="§7, §8.15"),
    # -- material -------------------------------------------------------------------------
    _f("material.E", "float", 5000.0, "Young's modulus (Hooke source S_H, punch stiffness "
       "K_H, FEM).", dim="modulus", lo=0.0, open_lo=True, spec="§4 A"),
    _f("material.nu", "float", 0.45, "Poisson's ratio.", lo=-1.0, hi=0.5, open_lo=True,
       open_hi=True, spec="§4 A"),
    _f("material.density", "float", 1000.0, "Density (lumped mass m_i = density * "
       "model.thickness * A_i when model.mass = 'lumped').", dim="density", lo=0.0,
       open_lo=True, spec="§8.2"),
    # -- supports / contact ---------------------------------------------------------------
    _f("supports.kind", "choice", "bottom", "Dirichlet and pinned node set B: bottom rings, "
       "open border (plane), or explicit nodes.", choices=("bottom", "border", "nodes"),
       spec="§7, §8.18"),
    _f("supports.fraction", "float", 0.3, "'bottom': nodes with z <= zmin + fraction * height.",
       lo=0.0, hi=1.0, open_lo=True, open_hi=True, spec="§7"),
    _f("supports.nodes", "ints", [], "'nodes': the support node ids.", lo=0),
    _f("contact.kind", "choice", "top", "Contact node c: top pole, centre (plane), an explicit "
       "node, or the node nearest a point.", choices=("top", "centre", "node", "point"),
       spec="§7"),
    _f("contact.node", "int", 0, "'node': the contact node id.", lo=0),
    _f("contact.point", "floats", [0.0, 0.0, 0.0], "'point': the contact is the node nearest "
       "this point.", dim="length", size=3),
    _f("contact.radius", "float", AUTO, "Contact patch radius (A_s of Eq. 4, FEM patch); "
       "'auto' = the contact node's control area.", dim="length", lo=0.0, open_lo=True,
       auto=True, spec="§8.8"),
    # -- load protocol --------------------------------------------------------------------
    _f("load.control", "choice", "force", "Force control (ramp of F) or prescribed contact "
       "displacement.", choices=("force", "displacement"), spec="§8.17"),
    _f("load.direction", "choice", "compressive", "Compressive (-z) or tensile (+z) load.",
       choices=("compressive", "tensile"), spec="§7"),
    _f("load.rate", "float", 1.0, "Ramp rate (force or displacement per second).",
       dim="load_rate", lo=0.0, open_lo=True, spec="§3 F6, §8.21"),
    _f("load.peak", "float", 1.0, "Peak force or displacement magnitude.", dim="load",
       lo=0.0, open_lo=True),
    _f("load.hold", "float", 0.0, "Hold time at the peak (s).", dim="time", lo=0.0),
    _f("load.unload", "bool", False, "Ramp back to zero after the hold."),
    _f("load.protocol", "choice", "ramp", "'ramp' (ForceRamp / DisplacementControl) or 'step' "
       "(StepHold: the peak at once, held for load.hold).", choices=("ramp", "step")),
    # -- model ----------------------------------------------------------------------------
    _f("model.closure", "choice", "A", "How internal forces close the dynamics.",
       choices=_CLOSURES, spec="§4"),
    _f("model.saturation", "bool", False, "CNN saturation S (combine with A or T).",
       spec="§4 S"),
    _f("model.saturation_T", "float", AUTO, "Saturation temperature T_s ('auto': the model's "
       "default).", dim="temperature", lo=0.0, open_lo=True, auto=True, spec="§4 S"),
    _f("model.saturation_f", "float", AUTO, "Saturation of the edge force |f_ij| <= f_max "
       "('auto': none).", dim="force", lo=0.0, open_lo=True, auto=True, spec="§4 S"),
    _f("model.heat", "choice", "auto", "Heat solve; 'auto' = the closure's default (steady; "
       "implicit for W).", choices=("auto", "steady", "implicit", "explicit", "relaxation"),
       spec="§4 table, §8.5"),
    _f("model.relaxation_sweeps", "int", AUTO, "Relaxation heat solve: Jacobi sweeps per step "
       "('auto': the solve's default, 1); needs model.heat = 'relaxation'.", lo=1, hi=1000,
       auto=True, spec="§8.5", hashed_at_default=False),
    _f("model.anisotropy", "choice", "conservative", "Anisotropy form (matters only with a "
       "conductivity_map): conservative (harmonic-mean edge k, div(k grad T)) or literal "
       "laplacian(k T).", choices=("conservative", "literal"), spec="§4 table, §3 F5, §8.12"),
    _f("model.weights", "choice", "cotan", "Edge weights of triangle nets: cotan, or clamped "
       "w+.", choices=("cotan", "clamped"), spec="§6"),
    _f("model.source", "choice", "hooke", "Source law.",
       choices=("hooke", "self_consistent", "energy"), spec="§4 table, §8.7, §8.9"),
    _f("model.sign", "choice", "work", "Source sign: work (q >= 0) or literal (tension is a "
       "sink).", choices=("work", "literal"), spec="§3 F4, §8.10"),
    _f("model.edge_weighting", "choice", "unweighted", "Edge-force sum Eq. 19: literal "
       "unweighted, or w_ij-weighted.", choices=("unweighted", "weighted"), spec="§8.15"),
    _f("model.integrator", "choice", "forward_euler", "Time integrator (Eq. 22 or symplectic).",
       choices=("forward_euler", "symplectic_euler"), spec="§5, §8.19"),
    _f("model.geometry", "choice", "current", "Geometry of heat operator and forces.",
       choices=("current", "rest"), spec="§8.11"),
    _f("model.target_direction", "choice", "force", "Closure T: target direction F or -n.",
       choices=("force", "normal"), spec="§4 T"),
    _f("model.energy_map", "bool", False, "Closure T: energy map theta**0.5.", spec="§4 T"),
    _f("model.calibration", "str", "", "Name of a calibrated parameter set in "
       "results/calibration (`heatsim calibrate`), or a .json path; its fitted parameters "
       "override the scene's ('' = none). Its closure must be model.closure.", spec="§9"),
    _f("model.mass", "float", 0.01, "Mass per node, or 'lumped' (density * thickness * A_i).",
       dim="mass", lo=0.0, open_lo=True, spec="§8.2"),
    _f("model.damping", "float", 5.0, "Damping gamma per node (absolute).", dim="damping",
       lo=0.0, spec="§8.22, §5"),
    _f("model.conductivity", "float", 0.4, "Conductivity k (base value; see conductivity_map).",
       dim="conductivity", lo=0.0, open_lo=True, spec="§3 F1, §6"),
    _f("model.conductivity_map", "regions", [], "Low/high-conductivity regions: list of "
       "{shape='box', lo=[x,y,z], hi=[x,y,z], factor} or {shape='sphere', centre=[x,y,z], "
       "radius, factor}; k = factor * k inside (later regions win).", spec="§7 (Fig. 4), §6"),
    _f("model.capacity", "float", 1.0, "Thermal capacity a.", lo=0.0, open_lo=True,
       spec="§8.3"),
    _f("model.T0", "float", 0.0, "Boundary temperature T0 on B.", dim="temperature",
       spec="§8.3"),
    _f("model.tether_stiffness", "float", AUTO, "Tether K_c ('auto' = K_H, rigid punch).",
       dim="stiffness", lo=0.0, open_lo=True, auto=True, spec="§4 A"),
    _f("model.spring_stiffness", "float", AUTO, "Closure E: edge spring k_s ('auto': "
       "E * thickness).", dim="stiffness", lo=0.0, open_lo=True, auto=True, spec="§4 E"),
    _f("model.thickness", "float", 0.01, "Thickness h (Eq. 5 source; lumped mass).",
       dim="length", lo=0.0, open_lo=True, spec="§8.9"),
    _f("model.dt", "float", AUTO, "Time step (s), or 'auto' (MODEL_SPEC §5 with safety).",
       dim="time", lo=0.0, open_lo=True, auto=True, spec="§5, §8.4"),
    _f("model.safety", "float", 0.9, "Safety factor theta of the automatic time step.",
       lo=0.0, hi=1.0, open_lo=True, spec="§5"),
    _f("model.record_every", "int", 1, "Record the contact force/displacement every N steps.",
       lo=1),
    _f("model.snapshots", "int", 4, "Number of position snapshots kept in fields/*.npz.",
       lo=0, hi=100),
    # -- references -----------------------------------------------------------------------
    _f("references.models", "strs", [], "FEM references to run ([] = none).",
       choices=("linear", "svk"), spec="FEM_NOTES"),
    _f("references.mass_spring", "bool", False, "Also run the surface mass-spring baseline "
       "(heatsim closure M: edge springs k_s = model.spring_stiffness, no heat) on the same "
       "mesh, supports and protocol; curve model 'mass_spring'.", spec="§4 E"),
    _f("references.order", "int", 1, "FEM element order (P1 or P2 tetrahedra).", lo=1, hi=2),
    _f("references.level", "int", 0, "FEM surface refinement level (1-to-4 splits; the HCA "
       "nodes stay the first nodes).", lo=0, hi=4),
    _f("references.n_layers", "int", 3, "Radial layers (star-shaped bodies) or plate layers.",
       lo=1, hi=50),
    _f("references.grading", "float", 1.0, "Radial layer grading of closed bodies (1 = "
       "uniform; 2 = thinner layers near the surface, the reference of docs/FEM_REFERENCE.md).",
       lo=0.0, open_lo=True, spec="FEM_NOTES §3"),
    _f("references.plate_thickness", "float", 0.01, "Plate thickness of the plane's FEM solid.",
       dim="length", lo=0.0, open_lo=True),
    _f("references.svk_steps", "int", 10, "SVK load steps.", lo=1, hi=1000),
    # -- study: what a run computes (docs/CONTRACT.md "Studies") --------------------------
    _f("study.kind", "choice", "scene", "What a run computes: 'scene' the surface model and "
       "the references it asks for; 'pareto' one configuration of the speed-against-error "
       "study on one validation case (docs/SPEED_VS_ERROR.md); 'calibration' the free "
       "parameters of model.closure fitted to SVK FEM. With 'scene' the other study.* keys "
       "are unused.", choices=STUDY_KINDS, hashed_at_default=False),
    _f("study.config", "str", "", "pareto: the configuration's name (a row of summary.csv).",
       hashed_at_default=False),
    _f("study.case", "str", "", "pareto: the validation case's name (the scene column of "
       "pareto.csv).", hashed_at_default=False),
    _f("study.model", "choice", "surface", "pareto: the model measured: the surface model "
       "of model.* on geometry.*, or an FEM solve on references.* (fem_linear_prefactored: "
       "one back-substitution with the stiffness factorised in advance).",
       choices=("surface", "fem_linear", "fem_linear_prefactored", "fem_svk"),
       hashed_at_default=False),
    _f("study.repeats", "int", 3, "pareto: timed repeats of each update (the median is "
       "reported).", lo=1, hi=100, hashed_at_default=False),
    _f("study.hold", "float", 5.0, "pareto, calibration: longest hold of each level of the "
       "quasi-static force staircase (s); a level ends at the §4 equilibrium.", dim="time",
       lo=0.0, open_lo=True, spec="§4", hashed_at_default=False),
    _f("study.reference.model", "choice", "svk", "pareto: the FEM reference every "
       "configuration is measured against.", choices=("linear", "svk"),
       hashed_at_default=False),
    _f("study.reference.level", "int", 1, "pareto: FEM surface refinement level of the "
       "reference.", lo=0, hi=4, hashed_at_default=False),
    _f("study.reference.order", "int", 1, "pareto: element order of the reference.", lo=1,
       hi=2, hashed_at_default=False),
    _f("study.reference.n_layers", "int", 3, "pareto: radial layers of the reference.", lo=1,
       hi=50, hashed_at_default=False),
    _f("study.reference.grading", "float", 1.0, "pareto: radial layer grading of the "
       "reference.", lo=0.0, open_lo=True, hashed_at_default=False),
    _f("study.reference.surface_level", "int", 0, "pareto: geometry.level of the surface "
       "net the reference is read on; every error is taken at its nodes.", lo=0, hi=6,
       hashed_at_default=False),
    _f("study.fit", "cases", [], "calibration: the fitted load cases, each a name and a "
       "table of scene keys (scene units) applied to this scene.", spec="§9",
       hashed_at_default=False),
    _f("study.held_out", "cases", [], "calibration: load cases reported, not fitted.",
       spec="§9", hashed_at_default=False),
    _f("study.record", "str", "", "calibration: name of the calibration record written "
       "(results/calibration/<name>.json, the name model.calibration takes; '' = "
       "'<scene name>-<closure>').", hashed_at_default=False),
    _f("study.max_evaluations", "int", 40, "calibration: most residual evaluations of the "
       "fit (finite-difference Jacobian columns included).", lo=1, hi=100000,
       hashed_at_default=False),
    _f("study.levels", "choice", "last_four", "calibration: the SVK load steps fitted: "
       "every (references.svk_steps // 4)-th step, the last four of them, or the final "
       "load only.", choices=("last_four", "final"), hashed_at_default=False),
    _f("study.equilibrium_force_tol", "float", AUTO, "calibration: force tolerance of the §4 "
       "equilibrium that ends a staircase level ('auto': the model's default).", lo=0.0,
       open_lo=True, auto=True, spec="§4", hashed_at_default=False),
]

#: dotted key -> Field
SCHEMA: dict[str, Field] = {f.key: f for f in _FIELDS}
#: top-level tables of a scene
SECTIONS = tuple(sorted({k.split(".")[0] for k in SCHEMA if "." in k}))
#: keys whose "auto" is allowed in addition; mass also takes "lumped"
MASS_WORDS = ("lumped",)


def unknown_key_message(key: str, where: str = "") -> str:
    """``unknown key 'model.dampng' (did you mean 'model.damping'?)``."""
    prefixes = {k.rsplit(".", 1)[0] for k in SCHEMA if "." in k}
    candidates = list(SCHEMA) + sorted(prefixes) + ["quick"]
    close = difflib.get_close_matches(key, candidates, n=1, cutoff=0.6)
    if not close:  # try the last part alone within the same section
        leaf = key.split(".")[-1]
        leaves = {k.split(".")[-1]: k for k in SCHEMA}
        m = difflib.get_close_matches(leaf, list(leaves), n=1, cutoff=0.6)
        close = [leaves[m[0]]] if m else []
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    return f"{where}unknown key '{key}'{hint}"


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _check_number(field: Field, v, where: str, label: str):
    if not math.isfinite(v):
        raise SceneError(f"{where}{label} must be {field.range_text()}, got {v!r}")
    lo, hi = field.lo, field.hi
    bad = (lo is not None and (v < lo or (field.open_lo and v == lo))) or (
        hi is not None and (v > hi or (field.open_hi and v == hi)))
    if bad:
        raise SceneError(f"{where}{label} must be {field.range_text()}, got {v!r}")


def validate_value(field: Field, v: Any, where: str = "") -> Any:
    """Check ``v`` against ``field``; return it normalised (float for float keys, lists)."""
    key = field.key
    bad = f"{where}{key} must be {field.range_text()}, got {v!r}"
    if field.auto and v == AUTO:
        return AUTO
    if key == "model.mass" and v in MASS_WORDS:
        return v
    k = field.kind
    if k == "float":
        if not _is_number(v):
            raise SceneError(bad)
        _check_number(field, float(v), where, key)
        return float(v)
    if k == "int":
        if not isinstance(v, int) or isinstance(v, bool):
            raise SceneError(bad)
        _check_number(field, v, where, key)
        return int(v)
    if k == "bool":
        if not isinstance(v, bool):
            raise SceneError(bad)
        return v
    if k == "str":
        if not isinstance(v, str):
            raise SceneError(bad)
        return v
    if k == "choice":
        if v not in field.choices:
            close = difflib.get_close_matches(str(v), [str(c) for c in field.choices], n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise SceneError(bad + hint)
        return v
    if k in ("floats", "ints", "strs"):
        if not isinstance(v, (list, tuple)):
            raise SceneError(bad)
        if field.size is not None and len(v) != field.size:
            raise SceneError(bad)
        out = []
        for idx, x in enumerate(v):
            label = f"{key}[{idx}]"
            if k == "floats":
                if not _is_number(x):
                    raise SceneError(bad)
                _check_number(field, float(x), where, label)
                out.append(float(x))
            elif k == "ints":
                if not isinstance(x, int) or isinstance(x, bool):
                    raise SceneError(bad)
                _check_number(field, x, where, label)
                out.append(int(x))
            else:
                if not isinstance(x, str) or (field.choices and x not in field.choices):
                    raise SceneError(bad)
                out.append(x)
        return out
    if k == "regions":
        return _validate_regions(field, v, where)
    if k == "cases":
        return _validate_cases(field, v, where)
    raise AssertionError(k)  # pragma: no cover


_REGION_KEYS = {"box": {"shape", "lo", "hi", "factor"},
                "sphere": {"shape", "centre", "radius", "factor"}}


def _validate_regions(field: Field, v, where: str) -> list[dict]:
    key = field.key
    if not isinstance(v, (list, tuple)):
        raise SceneError(f"{where}{key} must be {field.range_text()}, got {v!r}")
    out = []
    for idx, reg in enumerate(v):
        label = f"{where}{key}[{idx}]"
        if not isinstance(reg, dict) or reg.get("shape") not in _REGION_KEYS:
            raise SceneError(f"{label} must be a table with shape = 'box' or 'sphere', "
                             f"got {reg!r}")
        allowed = _REGION_KEYS[reg["shape"]]
        for rk in reg:
            if rk not in allowed:
                close = difflib.get_close_matches(rk, sorted(allowed), n=1)
                hint = f" (did you mean '{close[0]}'?)" if close else ""
                raise SceneError(f"{label}: unknown key '{rk}'{hint}")
        for rk in sorted(allowed - {"shape"}):
            if rk not in reg:
                raise SceneError(f"{label}: missing key '{rk}'")
        r = {"shape": reg["shape"]}
        for rk in sorted(allowed - {"shape"}):
            x = reg[rk]
            if rk in ("lo", "hi", "centre"):
                ok = (isinstance(x, (list, tuple)) and len(x) == 3
                      and all(_is_number(c) and math.isfinite(c) for c in x))
                if not ok:
                    raise SceneError(f"{label}.{rk} must be 3 finite numbers, got {x!r}")
                r[rk] = [float(c) for c in x]
            else:
                if not (_is_number(x) and math.isfinite(x) and x > 0):
                    raise SceneError(f"{label}.{rk} must be a finite number > 0, got {x!r}")
                r[rk] = float(x)
        out.append(r)
    return out


def _validate_cases(field: Field, v, where: str) -> list[dict]:
    """A list of {name, set}: unique non-empty names, ``set`` a table of scene keys (not
    study.* or name); values are checked when the case's scene is loaded."""
    key = field.key
    if not isinstance(v, (list, tuple)):
        raise SceneError(f"{where}{key} must be {field.range_text()}, got {v!r}")
    out, names = [], set()
    for idx, case in enumerate(v):
        label = f"{where}{key}[{idx}]"
        if not isinstance(case, Mapping) or set(case) - {"name", "set"} or "name" not in case:
            raise SceneError(f"{label} must be a table {{name = '...', set = {{scene keys}}}}, "
                             f"got {case!r}")
        name = case["name"]
        if not isinstance(name, str) or not name or name in names:
            raise SceneError(f"{label}.name must be a non-empty string not used before, "
                             f"got {name!r}")
        names.add(name)
        table = case.get("set", {})
        if not isinstance(table, Mapping):
            raise SceneError(f"{label}.set must be a table of scene keys, got {table!r}")
        over = flatten(table, f"{label}.set: ")
        bad = sorted(k for k in over if k == "name" or k.startswith("study."))
        if bad:
            raise SceneError(f"{label}.set: {bad[0]} cannot be set by a case")
        out.append({"name": name, "set": over})
    return out


def _is_prefix(key: str) -> bool:
    pre = key + "."
    return any(k.startswith(pre) for k in SCHEMA)


def flatten(data, where: str = "", prefix: str = "") -> dict:
    """Nested tables -> dotted keys; an unknown key raises with a did-you-mean hint.

    A key may also be written dotted and quoted (``"model.damping" = 4``).
    """
    out: dict[str, Any] = {}
    for k, v in data.items():
        key = f"{prefix}{k}"
        if key in SCHEMA:
            out[key] = v
        elif isinstance(v, Mapping) and _is_prefix(key):
            out.update(flatten(v, where, key + "."))
        elif "." in k:
            parts = k.split(".")
            nested: Any = v
            for p in reversed(parts[1:]):
                nested = {p: nested}
            out.update(flatten({parts[0]: nested}, where, prefix))
        else:
            raise SceneError(unknown_key_message(key, where))
    return out


def schema_markdown() -> str:
    """The scene schema as a Markdown table (the body of docs/SCENES.md)."""
    lines = ["| key | type / allowed | default | unit | MODEL_SPEC | meaning |",
             "|---|---|---|---|---|---|"]
    for f in _FIELDS:
        default = f.default if not isinstance(f.default, str) else f'"{f.default}"'
        unit = (LOAD_DIMENSIONS[f.dim][2] if f.dim in LOAD_DIMENSIONS
                else DIMENSIONS[f.dim].symbol)
        lines.append(f"| `{f.key}` | {f.range_text()} | `{default}` | {unit} | {f.spec} | "
                     f"{f.doc} |")
    return "\n".join(lines) + "\n"
