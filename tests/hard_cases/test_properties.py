"""Property-based hard cases (hypothesis): random superquadrics, random node perturbations and
random parameters within their documented ranges never give NaN, never move a pinned node,
and either satisfy the invariants or raise the error expected for that kind of failure, whose
message names the offending item (checked against the data, not just for a word).

Expected failures: a perturbed net may be rejected with a ``MeshError`` naming a sliver or
degenerate face (its index and nodes) or two coincident nodes; a model with parameters in
their documented ranges may stop with a ``StabilityError`` (a runtime guard) naming the step
and the node (the free node that moved too far or went non-finite, or the inverted face and
its first node). Any other error, or one that names the wrong item, fails.

Randomness: hypothesis draws the values and an integer seed; node perturbations come from
``np.random.default_rng(seed)`` only.
"""

from __future__ import annotations

import re
import warnings
from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from heatsim.errors import MeshError, StabilityError
from heatsim.geometry import shapes
from heatsim.geometry.mesh import COINCIDENT_TOL, MIN_ANGLE_DEG, MIN_AREA_RATIO, SurfaceMesh
from heatsim.geometry.shapes import Superquadric, superquadric_trimesh, support_bottom, top_node
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.model.protocols import StepHold

SETTINGS = settings(max_examples=20, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


class RejectedNet(Exception):
    """The unperturbed net itself was rejected: the MeshError and the (points, faces) it names."""

    def __init__(self, error: MeshError, points: np.ndarray, faces: np.ndarray):
        super().__init__(str(error))
        self.error, self.points, self.faces = error, points, faces


def _net(eps, a, n_u, n_v, noise, seed):
    """(points, faces) of a superquadric triangle net with every node moved by noise * Lbar
    (seeded). Raises :class:`RejectedNet` when the shape's own net is already rejected."""
    built = []

    def spy(points, faces):  # keeps what superquadric_trimesh hands to SurfaceMesh
        built.append((np.array(points, float), np.array(faces)))
        return SurfaceMesh(points, faces)

    with mock.patch.object(shapes, "SurfaceMesh", spy):
        try:
            m = superquadric_trimesh(Superquadric(a=a, eps=eps), n_u=n_u, n_v=n_v)
        except MeshError as e:
            assert built, "superquadric_trimesh no longer builds through shapes.SurfaceMesh"
            raise RejectedNet(e, *built[-1]) from e
    rng = np.random.default_rng(seed)
    P = m.points + noise * m.mean_edge_length() * rng.standard_normal(m.points.shape)
    return P, np.asarray(m.faces)


def _mesh_or_named_error(shape):
    """(mesh, None) for a valid net, else (None, the kind of MeshError, checked)."""
    try:
        P, faces = _net(*shape)
    except RejectedNet as r:
        return None, "unperturbed " + assert_names_the_bad_mesh_item(r.error, r.points,
                                                                     r.faces)
    try:
        return SurfaceMesh(P, faces), None
    except Exception as e:  # any type: which one is checked
        return None, assert_names_the_bad_mesh_item(e, P, faces)


# -- what each kind of failure must name ------------------------------------------------------
_NUM = r"([-+0-9.e]+|inf|nan)"
_FACE = r"face (\d+) \[(\d+), (\d+), (\d+)\]"


def _face_geometry(P, faces, f):
    """(area, smallest angle in degrees) of face ``f``, and the mean edge length of the net."""
    x = P[faces[f]]
    e = np.stack([x[1] - x[0], x[2] - x[1], x[0] - x[2]])
    area = 0.5 * np.linalg.norm(np.cross(e[0], -e[2]))
    lengths = np.linalg.norm(e, axis=1)
    cos = [np.dot(-e[(k + 2) % 3], e[k]) / (lengths[k] * lengths[(k + 2) % 3]) for k in range(3)]
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))).min()
    edges = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]],
                                              faces[:, [2, 0]]]), axis=1), axis=0)
    lbar = np.linalg.norm(P[edges[:, 0]] - P[edges[:, 1]], axis=1).mean()
    return area, angle, lbar


def assert_names_the_bad_mesh_item(err: Exception, P: np.ndarray, faces: np.ndarray) -> str:
    """``err`` is a MeshError naming a face or node pair of (P, faces) that really is bad.

    Returns the kind (for the statistics).
    """
    assert type(err) is MeshError, f"{type(err).__name__}: {err}"
    msg = str(err)
    if m := re.match(_FACE + rf" is a sliver: smallest angle {_NUM} deg", msg):
        f, nodes, stated = int(m[1]), [int(m[k]) for k in (2, 3, 4)], float(m[5])
        assert faces[f].tolist() == nodes, msg
        _, angle, _ = _face_geometry(P, faces, f)
        assert angle < MIN_ANGLE_DEG, msg
        np.testing.assert_allclose(stated, angle, rtol=5e-3, err_msg=msg)
        return "sliver"
    if m := re.match(_FACE + rf" is degenerate: area {_NUM}", msg):
        f, nodes, stated = int(m[1]), [int(m[k]) for k in (2, 3, 4)], float(m[5])
        assert faces[f].tolist() == nodes, msg
        area, _, lbar = _face_geometry(P, faces, f)
        assert area < MIN_AREA_RATIO * lbar**2, msg
        np.testing.assert_allclose(stated, area, rtol=5e-3, atol=1e-300, err_msg=msg)
        return "degenerate face"
    if m := re.match(rf"nodes (\d+) and (\d+) are coincident \(distance {_NUM}", msg):
        i, j = int(m[1]), int(m[2])
        assert i != j, msg
        diag = np.linalg.norm(P.max(axis=0) - P.min(axis=0))
        assert np.linalg.norm(P[i] - P[j]) <= COINCIDENT_TOL * diag, msg
        return "coincident nodes"
    raise AssertionError(f"a perturbed net (same faces, moved nodes) may fail only by a sliver, "
                         f"a degenerate face or coincident nodes; got: {msg}")


def assert_names_the_unstable_step(err: Exception, mesh: SurfaceMesh, supports) -> str:
    """``err`` is a StabilityError whose step and node are set, named in the message, and
    consistent with the mesh (a named face is the mesh's face; a moving node is free)."""
    assert type(err) is StabilityError, f"{type(err).__name__}: {err}"
    msg = str(err)
    assert isinstance(err.step, int), msg
    assert err.step >= 0, msg
    assert isinstance(err.node, int), msg
    assert 0 <= err.node < len(mesh.points), msg
    assert re.search(rf"\bstep {err.step}\b", msg), msg
    if m := re.match(r"face (\d+) \(nodes \[(\d+), (\d+), (\d+)\]\) inverted", msg):
        f, nodes = int(m[1]), [int(m[k]) for k in (2, 3, 4)]
        assert mesh.faces[f].tolist() == nodes, msg
        assert err.node == nodes[0], msg  # the face's first node, pinned or not
        return "inverted face"
    # the other guards name the moving node: never a pinned one
    assert err.node not in set(np.asarray(supports).tolist()), f"a pinned node is named: {msg}"
    if m := re.match(rf"node (\d+) moves {_NUM} m in one step .* more than the edge length "
                     rf"{_NUM} m", msg):
        assert int(m[1]) == err.node, msg
        np.testing.assert_allclose(float(m[3]), mesh.min_edge_length(), rtol=5e-3, err_msg=msg)
        return "node jumps an edge"
    if m := re.match(r"non-finite (velocity|position) at node (\d+), step", msg):
        assert int(m[2]) == err.node, msg
        return f"non-finite {m[1]}"
    if m := re.match(r"kinetic energy grew by .* fastest node (\d+)", msg):
        assert int(m[1]) == err.node, msg
        return "energy growth"
    raise AssertionError(f"unknown kind of StabilityError: {msg}")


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
    finite) or a MeshError naming the sliver or degenerate face, or the coincident nodes."""
    m, kind = _mesh_or_named_error(shape)
    if m is None:
        event(f"MeshError: {kind}")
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
    mesh, kind = _mesh_or_named_error(shape)
    if mesh is None:
        event(f"MeshError: {kind}")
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
        except Exception as e:  # any type: which one is checked
            err = e
        else:
            err = None
    if err is not None:  # parameters in range on a valid net: only a runtime guard may stop
        event(f"StabilityError: {assert_names_the_unstable_step(err, mesh, sup)}")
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
