"""Compiled kernels of heatsim._compiled against their numpy twins (1e-12 relative).

The other pairs are compared where they are used: the thermal pass in
tests/heatsim/dynamics/test_forces.py, the node update in test_integrate.py, the whole step in
tests/heatsim/realtime/test_fused.py, the inverted-face check in test_fused.py and
test_integrate.py, the SOR sweeps in tests/heatsim/heat/test_solves.py.
"""

import numpy as np
import scipy.sparse as sp
from numpy.testing import assert_allclose

from heatsim._compiled import heat


def test_max_disp2_twins():
    rng = np.random.default_rng(4)
    P, R = rng.random((50, 3)), rng.random((50, 3))
    d = P - R
    ref = float(np.max(np.sum(d * d, axis=1)))
    assert_allclose(heat.max_disp2(P, R), ref, rtol=1e-12)
    assert_allclose(heat.max_disp2_numpy(P, R), ref, rtol=1e-12)


def test_explicit_substeps_twins():
    rng = np.random.default_rng(5)
    n = 40
    A = sp.random(n, n, density=0.1, random_state=6, format="csr") + sp.eye(n, format="csr")
    A = sp.csr_matrix(A)
    A.sort_indices()
    g = 0.05 * rng.random(n)
    g[:3] = 0.0  # supports keep theta
    Q, theta = rng.random(n), rng.random(n)
    a = heat.explicit_substeps(A.indptr, A.indices, A.data, g, Q, theta, 7)
    b = heat.explicit_substeps_numpy(A, g, Q, theta, 7)
    assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    assert_allclose(a[:3], theta[:3], rtol=0)
    assert np.abs(a - theta).max() > 1e-3  # the sub-steps moved the free nodes


def test_the_kernel_cache_is_keyed_by_every_compiled_source(tmp_path, monkeypatch):
    """A change to any source of heatsim/_compiled gives a new cache folder (numba alone would
    keep a driver compiled against a callee's old signature), and the kernels use that folder."""
    from heatsim._compiled import _jit

    for name, text in (("a.py", "x = 1\n"), ("b.py", "y = 2\n")):
        (tmp_path / name).write_text(text)
    before = _jit.sources_key(tmp_path)
    (tmp_path / "b.py").write_text("y = 3\n")  # the callee changes, the caller does not
    after = _jit.sources_key(tmp_path)
    (tmp_path / "c.txt").write_text("not a source")
    assert before != after
    assert len(after) == 16
    assert _jit.sources_key(tmp_path) == after
    if _jit.HAVE_NUMBA and not __import__("os").environ.get("NUMBA_CACHE_DIR"):
        import numba

        assert numba.config.CACHE_DIR.endswith(f"numba-{_jit.sources_key()}")
