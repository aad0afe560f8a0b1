"""Observed convergence rates (manufactured solution) and the superquadric mesh study."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.geometry.shapes import superquadric_trimesh
from reference_fem.convergence import (
    REFERENCE,
    manufactured_errors,
    reference_solid,
    superquadric_study,
)


@pytest.mark.slow
@pytest.mark.parametrize(
    ("order", "cells", "rate_l2", "rate_h1", "bound_l2"),
    [(1, (4, 8, 16), 2.0, 1.0, 0.012), (2, (2, 4, 8), 3.0, 2.0, 0.01)],
)
def test_manufactured_solution_rates(order, cells, rate_l2, rate_h1, bound_l2):
    df = manufactured_errors(order, cells)
    last = df.iloc[-1]
    # the finest pair is within 0.15 of the asymptotic rate (pre-asymptotic from below)
    assert_allclose(last["rate_l2"], rate_l2, atol=0.15)
    assert_allclose(last["rate_h1"], rate_h1, atol=0.15)
    assert last["error_l2"] < bound_l2
    assert np.all(np.diff(df["error_h1"]) < 0)


def test_superquadric_study_small():
    df = superquadric_study(configs=[(0, 2, 1), (0, 3, 1)])
    assert list(df["n_layers"]) == [2, 3]
    assert (df["contact_stiffness"] > 0).all()
    assert df["contact_stiffness_rel_to_finest"].iloc[-1] == 0.0
    # more layers soften the P1 solid (less locking)
    assert df["contact_stiffness"].iloc[1] < df["contact_stiffness"].iloc[0]


def test_reference_solid_shares_the_surface():
    s = superquadric_trimesh()
    solid = reference_solid(s)
    assert_allclose(solid.points[: s.n_nodes], s.points, rtol=0, atol=0)
    assert REFERENCE["order"] in (1, 2)


def test_superquadric_contact_stiffness_regression():
    """Stored numbers of docs/FEM.md §4's study (level 0, 2 layers, P1, 0.1 N)."""
    df = superquadric_study(configs=[(0, 2, 1)])
    assert_allclose(df["contact_stiffness"].iloc[0], 117.72834921888301, rtol=1e-6)
    assert_allclose(df["rms_surface_displacement"].iloc[0], 0.00011506934011665002, rtol=1e-6)


def test_indentation_study_small():
    """The 30 % study's table on two cheap P1 rows at 5 % (columns, relative differences)."""
    from reference_fem.large_deformation import indentation_study

    df = indentation_study(configs=[("tetgen", 0, 1, {}), ("radial", 0, 1, {"n_layers": 2})],
                           fraction=0.05, n_steps=1, fractions=(0.05,))
    assert list(df["mesher"]) == ["tetgen", "radial"]
    assert (df["force_5"] > 0).all()
    assert df["force_5_rel_to_finest"].iloc[-1] == 0.0
    assert df["rms_u_rel_to_finest"].iloc[-1] == 0.0
    assert 0 < df["rms_u_rel_to_finest"].iloc[0] < 0.5
    assert df["max_tets_per_node"].iloc[1] == 800  # the radial core
    assert (df["stopped"] == "").all()
