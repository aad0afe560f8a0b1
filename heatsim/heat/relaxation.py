"""Fixed-count relaxation sweeps for the steady heat system (docs/MODEL.md §8.5; the O(N)
update the paper names as future work, seed §V).

Both methods solve ``A x = b`` with ``A = K_II`` (free-node block of Eq. 9-12) approximately by
a fixed number of sweeps, warm-started from ``x``:

* Jacobi (vectorised): ``x <- x + omega D^{-1} (b - A x)``;
* Gauss-Seidel / SOR: ``(D/omega + L) x_new = b - (U + (1 - 1/omega) D) x_old``, one sparse
  lower-triangular solve per sweep (``backend="numpy"``, scipy ``spsolve_triangular``) or the
  equivalent in-place row sweep compiled with numba (``backend="numba"``, the default). Both
  backends give the same iterates (to rounding); the node order is the mesh order.

No Python loop over nodes: the numpy path is sparse algebra, the numba path is compiled.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve_triangular

from heatsim._compiled import heat as heat_kernels

__all__ = ["jacobi_sweeps", "sor_sweeps_numpy", "sor_sweeps_numba", "RELAXATION_METHODS"]

RELAXATION_METHODS = ("jacobi", "gauss_seidel")


def jacobi_sweeps(A, diag, b, x, sweeps, omega=1.0):
    """``sweeps`` damped-Jacobi sweeps on ``A x = b``; returns the new x ``(n,)``.

    A: CSR ``(n, n)``; diag: ``(n,)`` its diagonal; omega: damping in (0, 1].
    """
    x = np.array(x, dtype=np.float64, copy=True)
    g = omega / diag
    for _ in range(sweeps):
        x += g * (b - A @ x)
    return x


def sor_sweeps_numpy(A, diag_pos, b, x, sweeps, omega=1.0):
    """``sweeps`` Gauss-Seidel (omega = 1) or SOR sweeps by sparse triangular solves.

    A: CSR ``(n, n)`` with sorted indices; diag_pos: ``(n,)`` positions of the diagonal in
    ``A.data``. Returns the new x.
    """
    d = A.data[diag_pos]
    L = sp.tril(A, k=-1, format="csr") + sp.diags_array(d / omega, format="csr")
    L = sp.csr_matrix(L)
    U = sp.triu(A, k=1, format="csr")
    shift = (1.0 - 1.0 / omega) * d
    x = np.array(x, dtype=np.float64, copy=True)
    for _ in range(sweeps):
        x = spsolve_triangular(L, b - U @ x - shift * x, lower=True, overwrite_b=True)
    return x


def sor_sweeps_numba(A, diag_pos, b, x, sweeps, omega=1.0):
    """Same iterates as :func:`sor_sweeps_numpy`, by the in-place compiled row sweep
    ``heatsim._compiled.heat.sor_sweeps``."""
    if not heat_kernels.HAVE_NUMBA:  # pragma: no cover
        return sor_sweeps_numpy(A, diag_pos, b, x, sweeps, omega)
    x = np.array(x, dtype=np.float64, copy=True)
    return heat_kernels.sor_sweeps(A.indptr, A.indices, A.data, diag_pos,
                                   np.asarray(b, dtype=np.float64), x, int(sweeps), float(omega))
