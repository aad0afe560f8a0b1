"""Condensed linear FEM: the precomputed surface compliance (Bro-Nielsen & Cotin 1996;
Cotin, Delingette & Ayache, IEEE TVCG 5(1), 1999), curves.csv model ``"condensed_linear"``.

With the supports removed, the free stiffness ``K_FF`` (linear elasticity, P1 or P2,
docs/FEM.md §1) is factorised once. The compliance columns of the DOFs a contact can load are
the unit responses

.. math::

    C_{:,j} = K_{FF}^{-1} e_j \\quad\\text{read at the surface DOFs } S,

computed lazily for each contact patch (one blocked solve with the one factorisation) and
cached by DOF, so patches that overlap share columns. ``C_SS`` restricted to a patch P is the
Schur complement of the interior onto the surface, so one update is exactly the linear FEM
equilibrium (docs/FEM.md §1, §4):

- force control, total force F (N, (3,)) as the uniform dead traction F / A_patch of
  :func:`reference_fem.loads.boundary_conditions` (or a nodal force at the contact node):
  ``f_P = T F`` (T the consistent load of a unit force, (n_P, 3)), ``u_S = C_SP f_P``;
- displacement control, patch displacement d (m): the patch forces solve the small system of
  the patch block, ``C_PP f_P = d_P``, then ``u_S = C_SP f_P``; the contact force is the sum of
  ``f_P`` per component (the reaction of :class:`reference_fem.FEMResult`).

An update is a dense (3 n_surface, n_P) product (and for displacement control a Cholesky
solve of size n_P): numpy BLAS, no loop over nodes. :attr:`CondensedLinear.stats` records the
precompute time (assembly, factorisation, columns), the memory of the factor and of the
columns, and the updates.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from reference_fem.errors import ParameterError, PointLoadWarning
from reference_fem.linear import direct_factor, linear_stiffness
from reference_fem.loads import (
    ContactPatch,
    ForceLoad,
    as_patch,
    boundary_conditions,
    node_set_dofs,
    vector_basis,
)
from reference_fem.supports import check_surface_ids

__all__ = ["MODEL_NAME", "CondensedStats", "CondensedPatch", "CondensedLinear"]

#: The model's name in curves.csv.
MODEL_NAME = "condensed_linear"
#: Columns solved per block (bounds the dense right-hand side to n_free x 256 doubles).
_BLOCK = 256


@dataclass(frozen=True)
class CondensedStats:
    """Cost record of a :class:`CondensedLinear` (a snapshot; SI units).

    seconds_assembly, seconds_factorisation : stiffness assembly and the K_FF factorisation
    seconds_columns : all compliance column solves so far (every patch)
    seconds_precompute : their sum plus the patch operators (the precompute a runner pays)
    bytes_factor : memory of the sparse LU factor (values and indices of L and U)
    bytes_columns : memory of the cached compliance columns and of the patch operators
    n_columns : cached compliance columns; n_patches : prepared patches
    updates, seconds_updates : number of updates and their total wall time
    """

    seconds_assembly: float
    seconds_factorisation: float
    seconds_columns: float
    seconds_precompute: float
    bytes_factor: int
    bytes_columns: int
    n_columns: int
    n_patches: int
    updates: int
    seconds_updates: float

    @property
    def seconds_per_update(self) -> float:
        return self.seconds_updates / self.updates if self.updates else float("nan")


@dataclass(frozen=True)
class CondensedPatch:
    """The precomputed operators of one contact (built by :meth:`CondensedLinear.prepare`).

    Attributes
    ----------
    patch : ContactPatch
    point_load : bool
        Force control is a nodal force at the contact node (singular in 3-D).
    dofs : (n_P,) int64
        Patch DOFs (every component of the patch nodes, and for P2 of the edges joining two).
    comp : (n_P,) int64
        Component (0, 1, 2) of each patch DOF.
    load_dofs : (n_L,) int64 and load : (n_L, 3)
        Consistent nodal load of a unit total force along x, y, z on the loaded DOFs (N/N).
    C_load : (3 n_surface, n_L)
        Compliance from the loaded DOFs to the surface nodes (m/N), rows (node, component).
    prescribed : dict
        For displacement control, ``"full"`` (every patch DOF) and the axes 0, 1, 2 (the patch
        DOFs of that component): ``(sel, C_sel, S_sel)`` with ``sel`` the prescribed DOFs
        (indices into ``dofs``), ``C_sel`` (3 n_surface, k) their compliance columns (m/N) and
        ``S_sel = C_PP[sel, sel]^-1`` (N/m, SPD; by Cholesky), the patch stiffness condensed
        onto those DOFs.
    seconds : float
        Time to prepare this patch (its new columns and operators).
    nbytes : int
        Memory of the operators (bytes).
    """

    patch: ContactPatch
    point_load: bool
    dofs: np.ndarray
    comp: np.ndarray
    load_dofs: np.ndarray
    load: np.ndarray
    C_load: np.ndarray
    prescribed: dict
    seconds: float
    nbytes: int


class CondensedLinear:
    """Linear FEM condensed onto the surface: one factorisation, cached compliance columns.

    Parameters
    ----------
    solid : SolidMesh
    material : Material
    supports : array_like of int
        Surface node ids fixed (u = 0), as :func:`reference_fem.solve_linear`.
    order : int
        1 (P1) or 2 (P2) tetrahedra.

    Attributes
    ----------
    rows : (n_rows,) int64
        The surface DOFs the compliance columns are read at: the surface vertices in
        (node, component) order (the first 3 n_surface), then for P2 the surface edge DOFs.
    row_is_free : (n_rows,) bool
        False on support DOFs (their rows are zero).
    support_dofs : int64
        DOFs fixed by the supports.

    The stiffness is assembled at construction; the factorisation happens at the first
    :meth:`prepare` (lazily). Usage::

        model = CondensedLinear(solid, material, supports, order=2)
        model.prepare(contact_patch(surface, node, radius=0.0095))
        U, force = model.update(force=(0, 0, -0.05))       # (n_surface, 3) m, (3,) N
        U, force = model.update(displacement=(0, 0, -6e-3))
    """

    #: the model's name in curves.csv
    model_name = MODEL_NAME

    def __init__(self, solid, material, supports, order: int = 1):
        t0 = time.perf_counter()
        self.solid = solid
        self.order = int(order)
        self.basis = vector_basis(solid, self.order)
        self.supports = check_surface_ids("supports", supports, len(solid.surface_to_fem))
        self.K = linear_stiffness(self.basis, material)
        n = self.basis.N
        sup = node_set_dofs(self.basis, solid.support_fem_nodes(self.supports)).ravel()
        free = np.ones(n, dtype=bool)
        free[sup] = False
        self.support_dofs = np.unique(sup)
        self._free_index = np.full(n, -1, dtype=np.int64)
        self._free_index[free] = np.arange(int(free.sum()))
        self._free = free
        # rows of the compliance: surface vertex DOFs in (node, component) order, then for P2
        # the DOFs of edges joining two surface nodes
        vert = self.basis.nodal_dofs[:, solid.surface_to_fem].T.ravel().astype(np.int64)
        edges = np.setdiff1d(node_set_dofs(self.basis, solid.surface_to_fem).ravel(), vert)
        self.rows = np.concatenate([vert, edges])
        self.n_surface = len(solid.surface_to_fem)
        self._row_free = self._free_index[self.rows]  # -1 on supports: zero rows
        self.row_is_free = self._row_free >= 0  # rows that are not support DOFs
        self._cols = np.zeros((self.rows.size, 0))
        self._col_of = np.full(n, -1, dtype=np.int64)
        self._lu = None
        self._patches: dict = {}
        self._active: CondensedPatch | None = None
        self._t = {"assembly": time.perf_counter() - t0, "factorisation": 0.0, "columns": 0.0,
                   "operators": 0.0, "updates": 0.0}
        self._updates = 0

    # -- precompute -------------------------------------------------------------------------

    def factorise(self) -> None:
        """Factorise K_FF (SuperLU, symmetric mode) if not done yet (timed)."""
        if self._lu is None:
            t0 = time.perf_counter()
            self._lu = direct_factor(self.K[self._free][:, self._free])
            self._t["factorisation"] += time.perf_counter() - t0

    def columns(self, dofs) -> np.ndarray:
        """Compliance columns ``(n_rows, k)`` (m/N) of free DOFs ``dofs``, solving the missing.

        Rows are :attr:`rows` (surface DOFs); a column is the surface response to a unit force
        on that DOF with the supports fixed.
        """
        dofs = np.asarray(dofs, dtype=np.int64)
        if (self._free_index[dofs] < 0).any():
            bad = int(dofs[self._free_index[dofs] < 0][0])
            raise ParameterError(f"DOF {bad} is a support DOF: it has no compliance column")
        need = np.unique(dofs[self._col_of[dofs] < 0])
        if need.size:
            self.factorise()
            t0 = time.perf_counter()
            n_free = self._lu.shape[0]
            new = np.zeros((self.rows.size, need.size))
            on = self._row_free >= 0
            for a in range(0, need.size, _BLOCK):
                blk = need[a:a + _BLOCK]
                E = np.zeros((n_free, blk.size))
                E[self._free_index[blk], np.arange(blk.size)] = 1.0
                X = self._lu.solve(E)
                new[on, a:a + blk.size] = X[self._row_free[on]]
            self._col_of[need] = self._cols.shape[1] + np.arange(need.size)
            self._cols = np.concatenate([self._cols, new], axis=1)
            self._t["columns"] += time.perf_counter() - t0
        return self._cols[:, self._col_of[dofs]]

    def precompute_surface(self) -> None:
        """Every surface column: the full surface compliance of Bro-Nielsen & Cotin (1996)."""
        self.columns(self.rows[self.row_is_free])

    def prepare(self, contact, point_load: bool = False) -> CondensedPatch:
        """Precompute (or fetch from the cache) the operators of a contact; it becomes active.

        ``contact`` is a ContactPatch, a surface node id (its default patch) or an array of
        patch node ids, as :func:`reference_fem.loads.boundary_conditions`. ``point_load=True``
        makes force control a nodal force at the contact node (PointLoadWarning: singular).
        """
        patch = as_patch(self.solid.surface, contact)
        key = (patch.node, patch.nodes.tobytes(), patch.faces.tobytes(), bool(point_load))
        if key in self._patches:
            self._active = self._patches[key]
            return self._active
        t0 = time.perf_counter()
        if np.isin(patch.node, self.supports):
            raise ParameterError(f"contact: node {patch.node} is a support (u = 0 there)")
        dofs = np.unique(node_set_dofs(self.basis, self.solid.surface_to_fem[patch.nodes]))
        overlap = np.intersect1d(dofs, self.support_dofs)
        if overlap.size:
            raise ParameterError(f"contact patch DOF {int(overlap[0])} is also a support DOF")
        if point_load:
            warnings.warn(
                f"nodal point load on FEM node {int(self.solid.surface_to_fem[patch.node])}: "
                "singular in 3-D, the loaded node's displacement grows without bound under "
                "refinement (docs/FEM.md §4)", PointLoadWarning, stacklevel=2)
            load_dofs = self.basis.nodal_dofs[:, self.solid.surface_to_fem[patch.node]]
            load_dofs = load_dofs.astype(np.int64)
            load = np.eye(3)
        else:
            load_dofs, load = self._unit_traction_loads(patch)
        t_cols = self._t["columns"] + self._t["factorisation"]
        C_patch = self.columns(dofs)
        C_load = np.ascontiguousarray(self.columns(load_dofs)[: 3 * self.n_surface])
        rows_of = np.full(self.basis.N, -1, dtype=np.int64)
        rows_of[self.rows] = np.arange(self.rows.size)
        C_PP = C_patch[rows_of[dofs]]
        C_PP = 0.5 * (C_PP + C_PP.T)
        prescribed = {}
        for mode in ("full", 0, 1, 2):
            sel = np.arange(dofs.size) if mode == "full" else np.flatnonzero(dofs % 3 == mode)
            cho = sla.cho_factor(C_PP[np.ix_(sel, sel)])
            S = sla.cho_solve(cho, np.eye(sel.size))
            prescribed[mode] = (sel, np.ascontiguousarray(C_patch[: 3 * self.n_surface, sel]),
                                np.ascontiguousarray(0.5 * (S + S.T)))
        solved = self._t["columns"] + self._t["factorisation"] - t_cols
        nbytes = C_load.nbytes + load.nbytes + sum(
            c.nbytes + S.nbytes for _, c, S in prescribed.values())
        entry = CondensedPatch(patch, bool(point_load), dofs, dofs % 3, load_dofs, load, C_load,
                               prescribed, time.perf_counter() - t0, int(nbytes))
        self._t["operators"] += entry.seconds - solved
        self._patches[key] = entry
        self._active = entry
        return entry

    def _unit_traction_loads(self, patch):
        """Loaded DOFs and the consistent load ``(n_L, 3)`` of a unit total force per axis."""
        f = np.stack([boundary_conditions(self.solid, self.basis, self.supports, patch,
                                          ForceLoad(tuple(e))).f_ext for e in np.eye(3)], axis=1)
        keep = np.abs(f).max(axis=1) > 1e-14 * np.abs(f).max()  # P2 vertices carry ~0
        return np.flatnonzero(keep).astype(np.int64), f[keep]

    # -- update -----------------------------------------------------------------------------

    def update(self, force=None, displacement=None, components: str = "full"):
        """The linear equilibrium of the active contact: ``(U, contact_force)``.

        Exactly one of ``force`` (N, (3,): total force, uniform traction on the patch) and
        ``displacement`` (m, (3,): the patch nodes move by it; ``components="direction"``
        prescribes only its axis component, lateral sliding free) is given. Returns the surface
        displacement ``U`` (n_surface, 3) in m and the contact force (3,) in N: the applied
        force, or the reaction on the patch (sum of the patch forces, per component).
        """
        t0 = time.perf_counter()
        p = self._active
        if p is None:
            raise ParameterError("update: no contact prepared (call prepare(contact) first)")
        if (force is None) == (displacement is None):
            raise ParameterError("update: give exactly one of force= and displacement=")
        vec = np.asarray(force if force is not None else displacement, dtype=np.float64)
        if vec.shape != (3,) or not np.isfinite(vec).all():
            name = "force" if force is not None else "displacement"
            raise ParameterError(f"update: {name} must be a finite 3-vector, got {vec!r}")
        if force is not None:
            F = vec
            u = p.C_load @ (p.load @ F)
            out = F.copy()
        else:
            d = vec
            if components == "full":
                sel, C, S = p.prescribed["full"]
                f = S @ d[p.comp]
                out = np.bincount(p.comp, weights=f, minlength=3)
            elif components == "direction":
                if np.count_nonzero(d) != 1:
                    raise ParameterError("update: components='direction' needs an axis-aligned "
                                         f"displacement, got {tuple(d)}")
                axis = int(np.flatnonzero(d)[0])
                sel, C, S = p.prescribed[axis]
                f = S @ np.full(sel.size, d[axis])
                out = np.zeros(3)
                out[axis] = f.sum()
            else:
                raise ParameterError(f"update: components must be 'full' or 'direction', "
                                     f"got {components!r}")
            u = C @ f
        self._updates += 1
        self._t["updates"] += time.perf_counter() - t0
        return u.reshape(self.n_surface, 3), out

    # -- cost record ------------------------------------------------------------------------

    @property
    def stats(self) -> CondensedStats:
        t = self._t
        lu = self._lu
        b_factor = 0 if lu is None else int(
            lu.L.data.nbytes + lu.L.indices.nbytes + lu.L.indptr.nbytes + lu.U.data.nbytes
            + lu.U.indices.nbytes + lu.U.indptr.nbytes + lu.perm_r.nbytes + lu.perm_c.nbytes)
        b_cols = int(self._cols.nbytes) + sum(p.nbytes for p in self._patches.values())
        return CondensedStats(
            seconds_assembly=t["assembly"], seconds_factorisation=t["factorisation"],
            seconds_columns=t["columns"],
            seconds_precompute=t["assembly"] + t["factorisation"] + t["columns"] + t["operators"],
            bytes_factor=b_factor, bytes_columns=b_cols, n_columns=int(self._cols.shape[1]),
            n_patches=len(self._patches), updates=self._updates, seconds_updates=t["updates"])
