"""The precomputed assembly paths of the nonlinear solves (docs/FEM.md §2 "Assembly cost"):
the block CSR pattern and its scatter map, the vectorised residual / tangent / energy against
scikit-fem's own forms (P1 and P2; linear, SVK, neo-Hookean), the condensation by index maps,
energy-only line-search trials, and a Newton path with and without the precomputed maps."""

from __future__ import annotations

import numpy as np
import pytest
import skfem
from skfem.helpers import grad

from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    ElasticityAssembler,
    ForceLoad,
    Material,
    boundary_conditions,
    get_law,
    radial_solid,
    solve_nonlinear,
    vector_basis,
)
from reference_fem import linesearch as ls
from reference_fem.newton import TangentSystem
from reference_fem.sparsity import BlockPattern, Condensation

MAT = Material(5.0e3, 0.45)
LAWS = ("linear", "svk", "neo_hookean")


@pytest.fixture(scope="module")
def small_solid():
    """A coarse cushion: 8 x 8 net, 2 radial layers (P1 ~ 100 nodes, P2 ~ 700)."""
    s = superquadric_trimesh(n_u=8, n_v=8)
    return s, radial_solid(s, n_layers=2)


def _displacement(basis, scale=0.04):
    """A smooth non-affine field (m), |grad u| ~ scale: det F > 0, far from F = I."""
    x = basis.doflocs  # (3, N) interleaved DOF locations
    comp = np.arange(basis.N) % 3
    L = 0.05
    return scale * L * np.where(comp == 0, np.sin(x[1] / L) * x[2] / L,
                                np.where(comp == 1, np.cos(x[0] / L) * x[2] / L,
                                         -(x[0] / L) ** 2 + 0.5 * x[1] / L))


def _old_pattern(sd: np.ndarray, n_dofs: int):
    """The DOF-level np.unique construction the assembler used before BlockPattern."""
    edofs = (3 * sd[:, :, None] + np.arange(3)).reshape(len(sd), -1)
    rows = np.broadcast_to(edofs[:, :, None], (len(sd), edofs.shape[1], edofs.shape[1]))
    cols = np.broadcast_to(edofs[:, None, :], rows.shape)
    ukeys, scatter = np.unique(rows.ravel() * n_dofs + cols.ravel(), return_inverse=True)
    indptr = np.searchsorted(ukeys // n_dofs, np.arange(n_dofs + 1))
    return indptr, ukeys % n_dofs, scatter


@pytest.mark.parametrize("order", [1, 2])
def test_block_pattern_equals_the_dof_level_construction(small_solid, order):
    _, solid = small_solid
    basis = vector_basis(solid, order)
    sb = skfem.Basis(basis.mesh, basis.elem.elem, intorder=1)
    sd = sb.element_dofs.T
    bp = BlockPattern.from_elements(sd, sb.N)
    indptr, indices, scatter = _old_pattern(sd.astype(np.int64), basis.N)
    assert np.array_equal(bp.indptr, indptr)
    assert np.array_equal(bp.indices, indices)
    assert np.array_equal(bp.scatter, scatter)
    # and it is the pattern of scikit-fem's own assembly
    K = skfem.asm(skfem.BilinearForm(lambda u, v, w: skfem.helpers.ddot(grad(u), grad(v))),
                  basis).tocsr()
    K.sort_indices()
    assert K.nnz <= bp.nnz
    assert bp.nnz == indices.size
    pat = bp.matrix(np.ones(bp.nnz))
    assert abs(pat.multiply(K != 0) - (K != 0)).max() == 0  # every skfem entry is in it


def _skfem_reference(law, qb, u):
    """R_int, K and Pi_int of ``law`` at ``u`` by scikit-fem forms on the quadrature basis
    ``qb`` (F from scikit-fem's interpolation; the moduli evaluated once, not per form call)."""
    G = grad(qb.interpolate(u))  # (3, 3, M, Q)
    F = np.moveaxis(G, (0, 1), (-2, -1)) + np.eye(3)  # (M, Q, 3, 3)
    P = np.moveaxis(law.first_pk(F), (-2, -1), (0, 1))  # (3, 3, M, Q)
    C = np.moveaxis(law.moduli(F), (2, 3, 4, 5), (0, 1, 2, 3))  # (3, 3, 3, 3, M, Q)
    W = law.energy_density(F)

    @skfem.LinearForm
    def residual(v, w):
        return np.einsum("iJmq,iJmq->mq", P, grad(v))

    @skfem.BilinearForm
    def tangent(du, v, w):
        return np.einsum("iJkLmq,kLmq,iJmq->mq", C, grad(du), grad(v))

    @skfem.Functional
    def energy(w):
        return W

    return residual.assemble(qb), tangent.assemble(qb).tocsr(), float(energy.assemble(qb))


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("law_name", LAWS)
def test_fast_assembly_equals_skfem_forms(small_solid, order, law_name):
    """R_int, K and Pi_int of the vectorised assembler against scikit-fem's forms to 1e-12
    (relative to the largest entry); a 1e-9 change of E is detected (the test can fail)."""
    _, solid = small_solid
    basis = vector_basis(solid, order)
    law = get_law(law_name, MAT)
    asm = ElasticityAssembler(basis, law)
    qb = skfem.Basis(basis.mesh, basis.elem, intorder=1 if order == 1 else 4)
    u = _displacement(basis)
    kin = asm.kinematics(u)
    assert kin.detF.min() > 0.5
    r_fast, K_fast, e_fast = asm.internal_force(kin), asm.tangent(kin), asm.energy(kin)

    def reference(material):
        return _skfem_reference(get_law(law_name, material), qb, u)

    r_ref, K_ref, e_ref = reference(MAT)
    kscale = abs(K_ref).max()
    assert abs(K_fast - K_ref).max() <= 1e-12 * kscale
    assert np.abs(r_fast - r_ref).max() <= 1e-12 * np.abs(r_ref).max()
    assert abs(e_fast - e_ref) <= 1e-12 * abs(e_ref)
    # the moduli path of the assembler agrees with the structured one too
    assert abs(asm.tangent(kin, method="moduli") - K_fast).max() <= 1e-12 * kscale
    # a perturbed material is seen: the comparison above is not vacuous
    r_p, K_p, e_p = reference(Material(MAT.E * (1 + 1e-9), MAT.nu))
    assert abs(K_fast - K_p).max() > 1e-11 * kscale
    assert np.abs(r_fast - r_p).max() > 1e-11 * np.abs(r_ref).max()
    assert abs(e_fast - e_p) > 1e-11 * abs(e_ref)


@pytest.mark.parametrize("order", [1, 2])
def test_condensation_gives_the_fancy_indexed_blocks(small_solid, order):
    s, solid = small_solid
    basis = vector_basis(solid, order)
    bc = boundary_conditions(solid, basis, support_bottom(s), top_node(s),
                             ForceLoad((0, 0, -0.05)))
    asm = ElasticityAssembler(basis, MAT, law="svk")
    free = np.ones(basis.N, bool)
    free[bc.dofs] = False
    cond = Condensation(asm.pattern.indptr, asm.pattern.indices, free)
    K = asm.tangent(asm.kinematics(_displacement(basis)))
    assert cond.fits(K)
    Kff, Kfd, Kdd = cond.split(K.data)
    for got, want in ((Kff, K[free][:, free].tocsc()), (Kfd, K[free][:, ~free]),
                      (Kdd, K[~free][:, ~free])):
        want.sort_indices()
        assert got.format == want.format
        assert got.shape == want.shape
        assert np.array_equal(got.indptr, want.indptr)
        assert np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data, want.data)
    # a TangentSystem with the maps solves as the one without, to round-off
    b = np.linspace(-1.0, 1.0, int(free.sum()))
    x0 = TangentSystem(K, free, "direct", basis).solve(b)
    x1 = TangentSystem(K, free, "direct", basis, cond).solve(b)
    assert np.abs(x1 - x0).max() <= 1e-12 * np.abs(x0).max()
    # a matrix of another pattern is not split by these maps
    K2 = K.copy()
    K2.data[0] = 0.0
    K2.eliminate_zeros()
    assert not cond.fits(K2)
    K3 = K.copy()  # same nnz, the last row's last entry (its diagonal, n - 1) moved to column 0
    K3.indices[-1] = 0
    assert not cond.fits(K3)
    assert cond.fits(K.copy())  # equal pattern arrays, other objects
    assert not cond.fits(K.tocsc())


def test_energy_only_trial_completes_to_the_full_trial(small_solid):
    _, solid = small_solid
    basis = vector_basis(solid, 2)
    asm = ElasticityAssembler(basis, MAT, law="neo_hookean")
    u = _displacement(basis)
    free = np.ones(basis.N, bool)
    free[:30] = False
    f = np.full(basis.N, 1e-3)
    full = ls.evaluate(asm, u, f, free, True)
    lazy = ls.evaluate(asm, u, f, free, True, with_force=False)
    assert lazy.r_int is None
    assert np.isnan(lazy.norm)
    assert lazy.energy == full.energy
    done = ls.complete(asm, lazy, f, free)
    assert np.array_equal(done.r_int, full.r_int)
    assert done.norm == full.norm
    assert ls.complete(asm, done, f, free) is done
    assert ls.evaluate(asm, -30 * u, f, free, True, with_force=False) == (
        "det F <= 0 at a quadrature point")


@pytest.mark.parametrize("law_name", ["svk", "neo_hookean"])
def test_newton_path_with_and_without_the_precomputed_maps(small_solid, monkeypatch, law_name):
    """The condensation by index maps changes no decision: same iterations, factorisations
    and states (to 1e-12) as the fancy-indexed blocks."""
    s, solid = small_solid
    args = (solid, MAT, support_bottom(s), top_node(s), ForceLoad((0, 0, -0.2)))
    kw = {"order": 2, "n_steps": 3, "material_model": law_name}
    fast = solve_nonlinear(*args, **kw)
    monkeypatch.setattr(Condensation, "fits", lambda self, K: False)
    slow = solve_nonlinear(*args, **kw)
    assert fast.newton_iterations.tolist() == slow.newton_iterations.tolist()
    assert fast.info["factorisations"] == slow.info["factorisations"]
    assert fast.info["cutbacks"] == slow.info["cutbacks"]
    scale = np.abs(slow.solution).max()
    assert scale > 1e-4  # a real deformation (m)
    assert np.abs(fast.solution - slow.solution).max() <= 1e-12 * scale
