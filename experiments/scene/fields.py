"""The scene keys: every key's type, range, default, unit and docs/MODEL.md section (the table
behind :data:`experiments.scene.schema.SCHEMA` and docs/SCENES.md).

A scene is a nested TOML table; inside the toolkit it is flattened to dotted keys
(``model.damping``). :data:`FIELDS` lists every valid key, in the order of docs/SCENES.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

__all__ = ["AUTO", "Field", "FIELDS", "STUDY_KINDS"]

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
STUDY_KINDS = ("scene", "pareto", "calibration", "invalidation")
#: every scene key, in the order of docs/SCENES.md
FIELDS = [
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
    _f("geometry.shape", "choice", "superquadric", "Body shape ('file': a closed surface "
       "read from geometry.file).", choices=("superquadric", "plane", "sphere", "file"),
       spec="§7"),
    _f("geometry.file", "str", "", "'file': the surface file (STL, OBJ, PLY, VTK, VTU; "
       "triangles only), relative to the scene file.", spec="§7", hashed_at_default=False),
    _f("geometry.scale", "float", 1.0, "'file': factor from the file's units to metres "
       "(whatever units.length is).", lo=0.0, open_lo=True, spec="§7",
       hashed_at_default=False),
    _f("geometry.repair", "strs", [], "'file': explicit repairs, applied in this order: "
       "merge_duplicates (nodes closer than geometry.merge_tolerance), orient (consistent, "
       "outward); [] = refuse a defective file, naming the defect.",
       choices=("merge_duplicates", "orient"), spec="§6", hashed_at_default=False),
    _f("geometry.merge_tolerance", "float", 1e-6, "'file': merge distance of the "
       "merge_duplicates repair, as a fraction of the bounding-box diagonal.", lo=0.0,
       hi=0.01, spec="§6", hashed_at_default=False),
    _f("geometry.remesh", "float", 0.0, "'file': target edge length of an isotropic "
       "remeshing (gpytoolbox remesh_botsch, the optional extra heatsim[remesh]); 0 = keep "
       "the file's triangles.", dim="length", lo=0.0, spec="§7", hashed_at_default=False),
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
    _f("geometry.split", "choice", "delaunay", "Quad split of triangle nets: delaunay (the "
       "checkerboard net made Delaunay by edge flips: no negative weight at rest), "
       "checkerboard (paper-literal; removes the F2 orientation bias), short, diagonal "
       "(planes).", choices=("delaunay", "checkerboard", "short", "diagonal"),
       spec="§7, §8.15"),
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
       "open border (plane), explicit nodes, or the nodes in an axis-aligned box.",
       choices=("bottom", "border", "nodes", "box"), spec="§7, §8.18"),
    _f("supports.fraction", "float", 0.3, "'bottom': nodes with z <= zmin + fraction * height.",
       lo=0.0, hi=1.0, open_lo=True, open_hi=True, spec="§7"),
    _f("supports.nodes", "ints", [], "'nodes': the support node ids.", lo=0),
    _f("supports.box.lo", "floats", [0.0, 0.0, 0.0], "'box': lower corner (x, y, z) of the "
       "box; the supports are the nodes with lo <= x <= hi.", dim="length", size=3,
       spec="§7", hashed_at_default=False),
    _f("supports.box.hi", "floats", [0.0, 0.0, 0.0], "'box': upper corner (x, y, z) of the "
       "box.", dim="length", size=3, spec="§7", hashed_at_default=False),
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
    _f("model.weights", "choice", "cotan", "Edge weights of triangle nets: cotan, clamped "
       "w+, or intrinsic_delaunay (the cotangent weights of the intrinsic Delaunay "
       "triangulation: >= 0 on every geometry, cotan on a Delaunay net).",
       choices=("cotan", "clamped", "intrinsic_delaunay"), spec="§6"),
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
    _f("model.dt", "float", AUTO, "Time step (s), or 'auto' (docs/MODEL.md §5 with safety).",
       dim="time", lo=0.0, open_lo=True, auto=True, spec="§5, §8.4"),
    _f("model.safety", "float", 0.9, "Safety factor theta of the automatic time step.",
       lo=0.0, hi=1.0, open_lo=True, spec="§5"),
    _f("model.record_every", "int", 1, "Record the contact force/displacement every N steps.",
       lo=1),
    _f("model.snapshots", "int", 4, "Number of position snapshots kept in fields/*.npz.",
       lo=0, hi=100),
    # -- references -----------------------------------------------------------------------
    _f("references.models", "strs", [], "FEM references to run ([] = none); curves.csv model "
       "fem_<entry>, except 'condensed_linear' (the precomputed surface compliance, curve "
       "condensed_linear) and 'corotational' (co-rotational linear FEM, curve "
       "fem_corotational), the peers of docs/FEM.md.",
       choices=("linear", "svk", "neo_hookean", "condensed_linear", "corotational"),
       spec="docs/FEM.md"),
    _f("references.mass_spring", "bool", False, "Also run the surface mass-spring baseline "
       "(heatsim closure M: edge springs k_s = model.spring_stiffness, no heat) on the same "
       "mesh, supports and protocol; curve model 'mass_spring'.", spec="§4 E"),
    _f("references.order", "int", 1, "FEM element order (P1 or P2 tetrahedra).", lo=1, hi=2),
    _f("references.level", "int", 0, "FEM surface refinement level (1-to-4 splits; the HCA "
       "nodes stay the first nodes).", lo=0, hi=4),
    _f("references.mesher", "choice", "auto", "Tetrahedral filler of closed bodies: radial "
       "layers (star-shaped bodies only) or TetGen (any closed surface, its nodes kept); "
       "'auto' = tetgen for geometry.shape = 'file', radial otherwise (planes are extruded).",
       choices=("auto", "radial", "tetgen"), spec="docs/FEM.md §3", hashed_at_default=False),
    _f("references.tet_size", "float", 1.0, "TetGen: largest tetrahedron volume = that of a "
       "regular tetrahedron with this edge length relative to the surface's mean edge "
       "length.", lo=0.0, open_lo=True, spec="docs/FEM.md §3", hashed_at_default=False),
    _f("references.min_ratio", "float", 1.5, "TetGen: radius-edge ratio bound of its "
       "quality refinement (switch q).", lo=1.0, spec="docs/FEM.md §3",
       hashed_at_default=False),
    _f("references.min_dihedral", "float", 0.0, "TetGen: minimum dihedral angle bound "
       "(degrees) of its quality refinement (0 = none).", lo=0.0, hi=70.0, open_hi=True,
       spec="docs/FEM.md §3", hashed_at_default=False),
    _f("references.n_layers", "int", 3, "Radial layers (star-shaped bodies) or plate layers.",
       lo=1, hi=50),
    _f("references.grading", "float", 1.0, "Radial layer grading of closed bodies (1 = "
       "uniform; 2 = thinner layers near the surface, the reference of docs/FEM.md §4).",
       lo=0.0, open_lo=True, spec="docs/FEM.md §3"),
    _f("references.plate_thickness", "float", 0.01, "Plate thickness of the plane's FEM solid.",
       dim="length", lo=0.0, open_lo=True),
    _f("references.svk_steps", "int", 10, "SVK load steps.", lo=1, hi=1000),
    _f("references.corotational_steps", "int", 4, "Load steps of the co-rotational peer "
       "('corotational' in references.models).", lo=1, hi=1000, spec="docs/FEM.md",
       hashed_at_default=False),
    # -- study: what a run computes (docs/CONTRACT.md "Studies") --------------------------
    _f("study.kind", "choice", "scene", "What a run computes: 'scene' the surface model and "
       "the references it asks for; 'pareto' one configuration of the speed-against-error "
       "study on one validation case (docs/SPEED_VS_ERROR.md); 'calibration' the free "
       "parameters of model.closure fitted to SVK FEM; 'invalidation' the time to the first "
       "accurate update after a change that invalidates a precomputation. With 'scene' the "
       "other study.* keys are unused.", choices=STUDY_KINDS, hashed_at_default=False),
    _f("study.config", "str", "", "pareto: the configuration's name (a row of summary.csv).",
       hashed_at_default=False),
    _f("study.case", "str", "", "pareto: the validation case's name (the scene column of "
       "pareto.csv).", hashed_at_default=False),
    _f("study.model", "choice", "surface", "pareto, invalidation: the model measured: the "
       "surface model of model.* on geometry.*, or an FEM model on references.* "
       "(fem_linear: assembly, factorisation and solve per update; fem_linear_prefactored: "
       "one back-substitution with the stiffness factorised in advance; condensed_linear: "
       "the precomputed surface compliance; fem_corotational: co-rotational FEM, "
       "quasi-static update and implicit dynamic step; fem_svk, fem_neo_hookean: the "
       "nonlinear load path).",
       choices=("surface", "fem_linear", "fem_linear_prefactored", "condensed_linear",
                "fem_corotational", "fem_svk", "fem_neo_hookean"),
       hashed_at_default=False),
    _f("study.repeats", "int", 3, "pareto: timed repeats of each update (the median is "
       "reported).", lo=1, hi=100, hashed_at_default=False),
    _f("study.hold", "float", 5.0, "pareto, calibration: longest hold of each level of the "
       "quasi-static force staircase (s); a level ends at the §4 equilibrium.", dim="time",
       lo=0.0, open_lo=True, spec="§4", hashed_at_default=False),
    _f("study.reference.model", "choice", "svk", "pareto, invalidation: the FEM reference "
       "every configuration is measured against (svk: small strain; neo_hookean: large "
       "deformation).", choices=("linear", "svk", "neo_hookean"), hashed_at_default=False),
    _f("study.reference.level", "int", 0, "pareto, invalidation: FEM surface refinement "
       "level of the reference (default: reference_fem.REFERENCE).", lo=0, hi=4,
       hashed_at_default=False),
    _f("study.reference.order", "int", 2, "pareto, invalidation: element order of the "
       "reference.", lo=1, hi=2, hashed_at_default=False),
    _f("study.reference.n_layers", "int", 3, "pareto, invalidation: radial layers of the "
       "reference.", lo=1, hi=50, hashed_at_default=False),
    _f("study.reference.grading", "float", 2.0, "pareto, invalidation: radial layer grading "
       "of the reference.", lo=0.0, open_lo=True, hashed_at_default=False),
    _f("study.reference.surface_level", "int", 0, "pareto: geometry.level of the surface "
       "net the reference is read on; every error is taken at its nodes.", lo=0, hi=6,
       hashed_at_default=False),
    _f("study.fem_dt", "float", 0.01, "pareto: time step of the co-rotational implicit "
       "dynamic step (the per-step time of fem_corotational).", dim="time", lo=0.0,
       open_lo=True, hashed_at_default=False),
    _f("study.fem_rayleigh", "floats", [0.0, 0.0], "pareto: Rayleigh damping (alpha in 1/s, "
       "beta in s) of the co-rotational dynamic step.", size=2, lo=0.0,
       hashed_at_default=False),
    _f("study.fem_curve", "bool", True, "pareto: measure the co-rotational load curve (a "
       "staircase of equilibria through the reference's levels); false: not measured "
       "(curve error NaN), for the costly P2 runs.", hashed_at_default=False),
    _f("study.change", "choice", "stiffness", "invalidation: the change made mid-run "
       "(docs/SPEED_VS_ERROR.md): 'stiffness' (E and nu everywhere), 'cut' (faces and the "
       "prisms under them removed), 'contact' (the contact moves).",
       choices=("stiffness", "cut", "contact"), hashed_at_default=False),
    _f("study.change_E", "float", 7500.0, "invalidation, 'stiffness': Young's modulus after "
       "the change.", dim="modulus", lo=0.0, open_lo=True, hashed_at_default=False),
    _f("study.change_nu", "float", 0.4, "invalidation, 'stiffness': Poisson's ratio after the "
       "change.", lo=-1.0, hi=0.5, open_lo=True, open_hi=True, hashed_at_default=False),
    _f("study.change_contact", "floats", [0.025, 0.0, 0.04], "invalidation, 'contact': the "
       "new contact is the node nearest this point.", dim="length", size=3,
       hashed_at_default=False),
    _f("study.change_cut_point", "floats", [-0.02, 0.0, 0.04], "invalidation, 'cut': the cut "
       "is centred at the node nearest this point.", dim="length", size=3,
       hashed_at_default=False),
    _f("study.change_cut_radius", "float", 0.01, "invalidation, 'cut': faces whose centroid "
       "is within this distance of the centre are removed.", dim="length", lo=0.0,
       open_lo=True, hashed_at_default=False),
    _f("study.change_cut_layers", "int", 2, "invalidation, 'cut': prism layers of the radial "
       "FEM solid removed under the cut faces (its depth).", lo=1, hi=50,
       hashed_at_default=False),
    _f("study.accurate_band", "float", 0.1, "invalidation: an update is accurate when it and "
       "every later one are within band * e_inf of the model's converged post-change answer "
       "(e_inf: its error against the post-change reference).", lo=0.0, open_lo=True,
       hashed_at_default=False),
    _f("study.accurate_error", "float", 0.05, "invalidation: the absolute reading, the first "
       "update from which the error stays below this.", lo=0.0, open_lo=True,
       hashed_at_default=False),
    _f("study.max_steps", "int", 20000, "invalidation: most steps of a surface model after "
       "the change.", lo=1, hi=10 ** 7, hashed_at_default=False),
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
