"""Property-based hard cases (hypothesis): random superquadrics, random node perturbations and
random parameters within their documented ranges never give NaN, never move a pinned node,
and either satisfy the invariants or raise one of the toolkit's errors (heatsim.errors).

Randomness: hypothesis draws the values and an integer seed; node perturbations come from
``np.random.default_rng(seed)`` only.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from heatsim.errors import HeatsimError, MeshError
from heatsim.geometry.mesh import SurfaceMesh
from heatsim.geometry.shapes import Superquadric, superquadric_trimesh, support_bottom, top_node
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.model.protocols import StepHold

SETTINGS = settings(max_examples=20, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


def _mesh(eps, a, n_u, n_v, noise, seed):
    """A superquadric triangle net with every node moved by noise * Lbar (seeded)."""
    m = superquadric_trimesh(Superquadric(a=a, eps=eps), n_u=n_u, n_v=n_v)
    rng = np.random.default_rng(seed)
    P = m.points + noise * m.mean_edge_length() * rng.standard_normal(m.points.shape)
    return SurfaceMesh(P, m.faces)


shapes_st = st.tuples(
    st.tuples(st.floats(0.3, 2.0), st.floats(0.3, 2.0)),                     # eps
    st.tuples(*[st.floats(0.02, 0.08)] * 3),                                  # a (m)
    st.sampled_from([8, 10]), st.sampled_from([6, 8]),                         # n_u, n_v
    st.floats(0.0, 0.25),                                                     # noise / Lbar
    st.integers(0, 2**32 - 1),                                                # rng seed
)


@pytest.mark.slow
@SETTINGS
@given(shape=shapes_st)
def test_perturbed_superquadric_meshes_are_valid_or_a_named_mesh_error(shape):
    """A perturbed net is either a valid mesh (finite areas summing to the total, weights
    finite) or a MeshError naming a face or node."""
    try:
        m = _mesh(*shape)
    except MeshError as e:
        err = str(e)
    else:
        err = None
    if err is not None:  # a named mesh error is an allowed outcome
        assert any(w in err for w in ("face ", "node", "edge")), err
        event("MeshError")
        return
    event("valid mesh")
    A = m.control_areas()
    assert np.isfinite(A).all()
    assert (A > 0).all()
    np.testing.assert_allclose(A.sum(), m.face_areas().sum(), rtol=1e-10)
    assert np.isfinite(m.edge_weights()).all()


params_st = st.fixed_dictionaries({
    "closure": st.sampled_from(["A", "T", "E", "L"]),
    "mass": st.floats(1e-4, 1e-2),
    "damping": st.floats(0.05, 5.0),
    "conductivity": st.floats(0.01, 10.0),
    "young": st.floats(1e3, 1e5),
    "poisson": st.floats(0.0, 0.49),
    "force_fraction": st.floats(0.0, 0.3),        # of the snap-through force 0.76 K_c Lbar
    "tensile": st.booleans(),
})


@pytest.mark.slow
@SETTINGS
@given(shape=shapes_st, p=params_st)
def test_random_models_never_nan_and_never_move_a_support(shape, p):
    try:
        mesh = _mesh(*shape)
    except MeshError:
        event("MeshError")
        return
    sup, top = support_bottom(mesh), top_node(mesh)
    params = ModelParameters(mass=p["mass"], damping=p["damping"],
                             conductivity=p["conductivity"], young=p["young"],
                             poisson=p["poisson"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # MeshQualityWarning, DriftWarning are allowed here
        try:
            mdl = HeatAnalogyModel(mesh, sup, top, params,
                                   ModelOptions(closure=p["closure"], max_steps=3000))
            F = p["force_fraction"] * 0.76 * mdl.K_c * mdl.L_bar
            direction = (0.0, 0.0, 1.0 if p["tensile"] else -1.0)
            tr = mdl.simulate(StepHold(F, 0.02, direction=direction))
        except HeatsimError as e:  # one of the toolkit's errors, with a message
            err = e
        else:
            err = None
    if err is not None:
        assert str(err).strip()
        event(type(err).__name__)
        return
    event(f"status {tr.status}")
    assert tr.status in ("ok", "truncated")
    P = tr.final_positions
    assert np.isfinite(P).all()
    assert np.isfinite(tr.temperature).all()
    assert np.isfinite(tr.force).all()
    assert np.isfinite(tr.displacement).all()
    np.testing.assert_array_equal(P[sup], mesh.points[sup])  # pinned exactly
    np.testing.assert_allclose(tr.temperature[sup], 0.0, rtol=0, atol=0)  # T = T0 on B
    if F == 0.0:  # zero load gives zero motion (§9)
        np.testing.assert_array_equal(P, mesh.points)
