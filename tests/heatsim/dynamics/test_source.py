"""Heat source from the external force (Eq. 4-8, docs/MODEL.md §4 A, §8.7-10)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.dynamics.source import contact_area, punch_stiffness, signed_source, source_magnitude
from heatsim.errors import ParameterError
from heatsim.geometry.shapes import centre_node, plane_trimesh
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters


def test_punch_stiffness():
    """K_H = 2 r_c E / (1 - nu^2), r_c = sqrt(A_c / pi)."""
    A, E, nu = 1e-4, 2e4, 0.3
    assert_allclose(punch_stiffness(E, nu, A), 2 * np.sqrt(A / np.pi) * E / (1 - nu**2),
                    rtol=1e-14)
    with pytest.raises(ParameterError, match="A_c"):
        punch_stiffness(E, nu, 0.0)


def test_source_laws():
    F, A, K, E, h = 2.0, 1e-4, 50.0, 1e4, 0.01
    assert_allclose(source_magnitude("hooke", F, A, K), F * (F / K) / A, rtol=1e-14)
    assert_allclose(source_magnitude("self_consistent", F, A, K, S_contact=-0.003),
                    F * 0.003 / A, rtol=1e-14)
    assert_allclose(source_magnitude("energy", F, A, K, young=E, thickness=h),
                    h * F**2 / (2 * E * A**2), rtol=1e-14)
    with pytest.raises(ParameterError, match="source"):
        source_magnitude("bogus", F, A, K)


def test_sign_conventions():
    """work: q >= 0 always; literal: tension is a sink (§3 F4, §8.10)."""
    assert signed_source(3.0, "work", compressive=False) == 3.0
    assert signed_source(3.0, "literal", compressive=True) == 3.0
    assert signed_source(3.0, "literal", compressive=False) == -3.0


def test_contact_area_radius():
    mesh = plane_trimesh(n_x=11, n_y=11)
    A = mesh.control_areas()
    c = centre_node(mesh)
    assert contact_area(A, mesh.points, c) == A[c]
    h = 0.01
    assert_allclose(contact_area(A, mesh.points, c, 1.01 * h), 5 * A[c], rtol=1e-12)


@pytest.mark.parametrize(("sign", "direction", "expected"),
                         [("work", (0, 0, -1), 1), ("work", (0, 0, 1), 1),
                          ("literal", (0, 0, -1), 1), ("literal", (0, 0, 1), -1)])
def test_model_source_sign_on_plane(sign, direction, expected):
    """On the z = 0 plane (normal +z) a force along -z is compressive."""
    mesh = plane_trimesh(n_x=7, n_y=7)
    mdl = HeatAnalogyModel(mesh, mesh.boundary_nodes, centre_node(mesh), ModelParameters(),
                           ModelOptions(sign=sign))
    n = mdl.rest_normals[mdl.contact]
    F = 0.3 * np.asarray(direction, float) * np.sign(n[2])
    q = mdl.source_q(F, 0.3, mdl.X)
    assert_allclose(q, expected * 0.3**2 / (mdl.K_H * mdl.A_c), rtol=1e-14)
