"""Condensed linear FEM (precomputed surface compliance) against the full linear solve."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import ParameterError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from reference_fem import (
    CondensedLinear,
    DisplacementLoad,
    ForceLoad,
    PointLoad,
    contact_patch,
    radial_solid,
    solve_linear,
)
from reference_fem.errors import PointLoadWarning
from tests.conftest import MAT

#: round-off bound of the condensed update against the full direct solve, relative to the
#: largest value (both are direct solves of the same SPD system, condition ~1e6)
ROUND_OFF = 1e-10


@pytest.fixture(scope="module")
def surface():
    return superquadric_trimesh(n_u=12, n_v=12)


@pytest.fixture(scope="module")
def solid(surface):
    return radial_solid(surface, n_layers=3, grading=2.0)


@pytest.fixture(scope="module")
def models(surface, solid):
    """One prepared model per order (P1, P2) on a patch of more than the one-ring."""
    patch = contact_patch(surface, top_node(surface), radius=0.016)
    out = {}
    for order in (1, 2):
        m = CondensedLinear(solid, MAT, support_bottom(surface), order=order)
        m.prepare(patch)
        out[order] = m
    return patch, out


LOADS = [
    ("force", {"force": (0.01, -0.02, -0.05)}, ForceLoad((0.01, -0.02, -0.05))),
    ("displacement", {"displacement": (1e-3, 0.0, -4e-3)}, DisplacementLoad((1e-3, 0.0, -4e-3))),
    ("direction", {"displacement": (0.0, 0.0, -4e-3), "components": "direction"},
     DisplacementLoad((0.0, 0.0, -4e-3), "direction")),
]


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize(("name", "kwargs", "load"), LOADS, ids=[c[0] for c in LOADS])
def test_condensed_equals_full_linear_solve(surface, solid, models, order, name, kwargs, load):
    patch, ms = models
    U, force = ms[order].update(**kwargs)
    r = solve_linear(solid, MAT, support_bottom(surface), patch, load, order=order,
                     solver="direct")
    U_ref = r.surface_displacement[-1]
    assert U.shape == (surface.n_nodes, 3)
    assert_allclose(U, U_ref, rtol=0, atol=ROUND_OFF * np.abs(U_ref).max())
    expected = np.asarray(load.force) if name == "force" else r.contact_reaction[-1]
    assert_allclose(force, expected, rtol=0, atol=ROUND_OFF * np.abs(expected).max())
    if name != "force":  # the patch nodes follow the punch exactly
        d = np.asarray(load.displacement)
        moved = U[patch.nodes] if name == "displacement" else U[patch.nodes, 2]
        assert_allclose(moved, np.broadcast_to(d, moved.shape) if name == "displacement"
                        else d[2], rtol=0, atol=ROUND_OFF * np.abs(d).max())


def test_point_load_equals_full_solve(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    m = CondensedLinear(solid, MAT, sup, order=1)
    with pytest.warns(PointLoadWarning, match="singular"):
        m.prepare(top, point_load=True)
    U, _ = m.update(force=(0.0, 0.0, -0.02))
    with pytest.warns(PointLoadWarning):
        r = solve_linear(solid, MAT, sup, top, PointLoad((0.0, 0.0, -0.02)), solver="direct")
    U_ref = r.surface_displacement[-1]
    assert_allclose(U, U_ref, rtol=0, atol=ROUND_OFF * np.abs(U_ref).max())


def test_columns_are_cached_and_shared(surface, solid):
    sup, top = support_bottom(surface), top_node(surface)
    m = CondensedLinear(solid, MAT, sup, order=1)
    small = contact_patch(surface, top)
    m.prepare(small)
    n_small = m.stats.n_columns
    assert n_small == 3 * small.nodes.size
    assert m.model_name == "condensed_linear"
    m.prepare(small)  # cached: no new columns, no new patch
    assert (m.stats.n_columns, m.stats.n_patches) == (n_small, 1)
    big = contact_patch(surface, top, radius=0.016)
    m.prepare(big)  # only the columns of the new nodes are solved
    assert m.stats.n_columns == 3 * np.union1d(small.nodes, big.nodes).size
    s = m.stats
    assert s.seconds_factorisation > 0
    assert s.seconds_columns > 0
    assert s.seconds_precompute >= s.seconds_assembly + s.seconds_factorisation
    assert s.bytes_factor > 0
    assert s.bytes_columns >= 8 * m.rows.size * s.n_columns
    m.update(force=(0, 0, -0.01))
    m.update(displacement=(0, 0, -1e-3))
    assert m.stats.updates == 2
    assert m.stats.seconds_per_update > 0


def test_surface_compliance_is_symmetric(surface, solid):
    """Maxwell-Betti: the full surface compliance C_SS (Bro-Nielsen & Cotin) is symmetric."""
    m = CondensedLinear(solid, MAT, support_bottom(surface), order=1)
    m.precompute_surface()
    free = m.rows[m.row_is_free]
    C = m.columns(free)[m.row_is_free]
    assert C.shape == (free.size, free.size)
    assert_allclose(C, C.T, rtol=0, atol=1e-10 * np.abs(C).max())
    assert np.all(np.diag(C) > 0)
    n = m.stats.n_columns
    m.prepare(contact_patch(surface, top_node(surface), radius=0.016))
    assert m.stats.n_columns == n  # every surface column was there already


def test_errors_name_the_problem(surface, solid):
    sup = support_bottom(surface)
    m = CondensedLinear(solid, MAT, sup, order=1)
    with pytest.raises(ParameterError, match="no contact prepared"):
        m.update(force=(0, 0, -0.01))
    with pytest.raises(ParameterError, match=rf"contact: node {int(sup[0])} is a support"):
        m.prepare(int(sup[0]))
    m.prepare(top_node(surface))
    with pytest.raises(ParameterError, match="exactly one of force= and displacement="):
        m.update()
    with pytest.raises(ParameterError, match="exactly one"):
        m.update(force=(0, 0, -1), displacement=(0, 0, -1e-3))
    with pytest.raises(ParameterError, match="axis-aligned"):
        m.update(displacement=(1e-3, 0, -1e-3), components="direction")
    with pytest.raises(ParameterError, match="force must be a finite 3-vector"):
        m.update(force=(0, -1))
    with pytest.raises(ParameterError, match="components must be"):
        m.update(displacement=(0, 0, -1e-3), components="normal")
    with pytest.raises(ParameterError, match="support DOF"):
        m.columns(m.support_dofs[:1])
    with pytest.raises(ParameterError, match="supports: empty"):
        CondensedLinear(solid, MAT, [], order=1)
