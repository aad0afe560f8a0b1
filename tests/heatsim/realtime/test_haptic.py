"""HapticSession: probe in, force out (heatsim.realtime.haptic). Never timed: counts are checked."""

import warnings

import numpy as np
import pytest
from numpy.testing import assert_allclose

from heatsim.errors import MeshQualityWarning, ParameterError
from heatsim.geometry.shapes import superquadric_trimesh, support_bottom, top_node
from heatsim.model import HeatAnalogyModel
from heatsim.model.parameters import ModelOptions, ModelParameters
from heatsim.realtime.haptic import HapticInterface, HapticSession

pytestmark = pytest.mark.filterwarnings("ignore::heatsim.errors.MeshQualityWarning")


def _model(heat="relaxation", closure="A", backend="numba"):
    mesh = superquadric_trimesh(n_u=16, n_v=12)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", MeshQualityWarning)
        return HeatAnalogyModel(mesh, support_bottom(mesh), top_node(mesh), ModelParameters(),
                                ModelOptions(closure=closure, heat=heat, backend=backend,
                                             heat_options=dict(refresh_tol=0.01)))


def _path(session, n=120, depth_frac=0.3):
    m = session.model
    n_c = m.rest_normals[m.contact]
    s = np.sin(0.5 * np.pi * np.minimum(np.arange(1, n + 1) / (0.6 * n), 1.0)) ** 2
    return session.X_c[None, :] - (depth_frac * m.L_min * s)[:, None] * n_c[None, :]


@pytest.mark.parametrize("heat", ["relaxation", "steady"])
def test_fused_session_equals_model_step_session(heat):
    """Same forces through the fused kernel and through model.step(probe=...)."""
    a = HapticSession(_model(heat), fused=True)
    b = HapticSession(_model(heat, backend="numpy"), fused=False)  # model.step, numpy path
    assert a.stepper is not None
    assert b.stepper is None
    assert a.dt == b.dt
    fa = np.array([a.update(p) for p in _path(a)])
    fb = np.array([b.update(p) for p in _path(b)])
    assert_allclose(fa, fb, rtol=0, atol=1e-12 * np.abs(fb).max())
    assert_allclose(a.model.P, b.model.P, rtol=0, atol=1e-12 * np.abs(b.model.P).max())


def test_pressing_in_gives_a_resisting_force_that_settles():
    """Compression: F_c points along the probe displacement; at a hold it settles."""
    s = HapticSession(_model())
    path = _path(s, n=300)
    F = np.array([s.update(p) for p in path])
    u = path - s.X_c
    along = np.einsum("ij,ij->i", F, u) / np.linalg.norm(u, axis=1)
    assert np.all(along[10:] > 0)
    hold = along[-60:]  # the last 40% of the path is a hold at full depth
    assert abs(hold[-1] - hold[-20]) < 0.05 * abs(hold[-1])
    assert s.update_times.shape == (300,)
    assert s.summary(skip=5)["n_updates"] == 295


def test_substeps_follow_the_speed_limit():
    s = HapticSession(_model())
    m = s.model
    jump = s.X_c - 2.5 * m.options.speed_fraction * m.L_min * m.rest_normals[m.contact]
    assert s.substeps_for(s.X_c, 1e-3) == max(1, int(np.ceil(1e-3 / s.dt - 1e-9)))
    assert s.substeps_for(jump, 1e-3) >= 3
    s.update(jump)
    assert s.substeps[-1] >= 3


def test_bad_inputs_are_named():
    s = HapticInterface(_model())
    with pytest.raises(ParameterError, match="probe_position"):
        s.update([np.nan, 0, 0])
    with pytest.raises(ParameterError, match="dt_frame"):
        s.update(s.X_c, dt_frame=0.0)
    with pytest.raises(ParameterError, match="summary"):
        s.summary()
    with pytest.raises(ParameterError, match="max_depth"):
        HapticSession(_model(), max_depth=-1.0)


@pytest.mark.parametrize("heat", ["relaxation", "explicit"])
def test_frame_in_one_call_equals_the_substep_loop(heat):
    """Frames of several sub-steps (one kernel call each) give the bits of the sub-steps
    driven one at a time (the probe interpolated linearly across them)."""
    from heatsim.realtime.fused import FusedStepper

    s = HapticSession(_model(heat), dt=2.7e-4)
    path = _path(s, n=40)
    fs = [s.update(p) for p in path]
    assert s.substeps.min() == 4
    m = _model(heat)
    st = FusedStepper(m)
    c, X_c, prev, ref = m.contact, m.X[m.contact].copy(), m.X[m.contact].copy(), []
    h = 1e-3 / 4
    for p in path:
        for k in range(4):
            target = prev + ((k + 1) / 4) * (p - prev)
            r = st.advance(m.K_H * (target - X_c), h, target=target,
                           target_velocity=(target - m.P[c]) / h)
        prev = p
        ref.append(r)
    np.testing.assert_array_equal(np.array(fs), np.array(ref))
    np.testing.assert_array_equal(s.model.P, m.P)
