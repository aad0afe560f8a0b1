"""Sparsity patterns built once per mesh, so that an assembly only fills ``data`` (docs/FEM.md §2).

:class:`BlockPattern` is the CSR pattern of a vector field with 3 interleaved components per
scalar DOF (DOF 3s + k is component k of scalar DOF s) on elements with N scalar DOFs each,
and the scatter map from the element matrices ``Ke (M, N, 3, N, 3)`` (row (a, i), column
(b, k)) to the CSR ``data``:

.. math::

    K_{\\mathrm{data}}[p] = \\sum_{(m, a, i, b, k) \\to p} K^e_{m, a i, b k}.

It is built at the scalar level (M N² keys instead of 9 M N²) and expanded: the row of DOF
3s + i holds the columns 3t + k of every scalar neighbour t of s (sorted), so it starts at
9 ptr[s] + 3 i deg(s), and entry (t, k) sits 3 pos(t) + k after that. The arrays equal those
of ``np.unique`` over the DOF-level keys (the construction before), test
``tests/reference_fem/test_sparsity.py``.

:class:`Condensation` splits a matrix on such a pattern into the free block K_FF (CSC, as
SuperLU takes it), K_FD and K_DD (CSR) by index maps computed once for a Dirichlet set: each
split is three gathers of ``data``, and the blocks equal ``K[free][:, free].tocsc()``,
``K[free][:, ~free]`` and ``K[~free][:, ~free]`` entry for entry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["BlockPattern", "Condensation"]


@dataclass(frozen=True, eq=False)
class BlockPattern:
    """CSR pattern (``indptr``, ``indices``: int32) of ``n`` vector DOFs and ``scatter``
    (int64, ``(M * 3N * 3N,)``): the data index of each element-matrix entry in C order of
    ``Ke (M, N, 3, N, 3)``."""

    n: int
    indptr: np.ndarray
    indices: np.ndarray
    scatter: np.ndarray

    @property
    def nnz(self) -> int:
        return int(self.indices.size)

    @classmethod
    def from_elements(cls, scalar_dofs: np.ndarray, n_scalar: int) -> BlockPattern:
        """The pattern of elements with scalar DOFs ``scalar_dofs (M, N)`` in [0, n_scalar)."""
        sd = np.asarray(scalar_dofs, dtype=np.int64)
        M, N = sd.shape
        keys = (sd[:, :, None] * n_scalar + sd[:, None, :]).ravel()  # (M N N,)
        ukeys, inv = np.unique(keys, return_inverse=True)
        rows, cols = ukeys // n_scalar, ukeys % n_scalar
        ptr = np.searchsorted(rows, np.arange(n_scalar + 1)).astype(np.int64)
        deg = np.diff(ptr)
        pos = (np.arange(ukeys.size) - ptr[rows])[inv].reshape(M, N, N)  # t's place in row s
        s = sd[:, :, None, None, None]
        i = np.arange(3)[None, None, :, None, None]
        k = np.arange(3)[None, None, None, None, :]
        scatter = (9 * ptr[sd][:, :, None, None, None] + 3 * i * deg[s]
                   + 3 * pos[:, :, None, :, None] + k)  # (M, N, 3, N, 3)
        n = 3 * n_scalar
        row_ptr = (9 * ptr[:-1, None] + 3 * np.arange(3)[None, :] * deg[:, None]).ravel()
        indptr = np.concatenate([row_ptr, [9 * ptr[-1]]]).astype(np.int32)
        c3 = (3 * cols[:, None] + np.arange(3)).ravel()  # columns 3t + k of each scalar row
        seg = np.repeat(np.arange(n_scalar), 9 * deg)  # scalar row of each DOF-level entry
        within = np.arange(9 * ukeys.size) - 9 * ptr[seg]  # (i, t, k) offset in that block
        indices = c3[3 * ptr[seg] + within % (3 * deg[seg])].astype(np.int32)
        return cls(n, indptr, indices, scatter.reshape(-1))

    def matrix(self, data: np.ndarray) -> sp.csr_matrix:
        """The CSR matrix with this pattern and ``data`` (no copy of the pattern arrays)."""
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))

    def assemble(self, Ke: np.ndarray) -> np.ndarray:
        """``data`` of the sum of the element matrices ``Ke`` (any shape with M 9N² entries)."""
        return np.bincount(self.scatter, weights=Ke.reshape(-1), minlength=self.nnz)


def _rows(indptr: np.ndarray) -> np.ndarray:
    return np.repeat(np.arange(indptr.size - 1), np.diff(indptr))


def _block(data_rows, data_cols, keep, col_new, n_rows, n_cols, row_new, csc: bool):
    """Index map and pattern of the entries ``keep`` (renumbered rows/cols) in CSR or CSC."""
    r, c = row_new[data_rows[keep]], col_new[data_cols[keep]]
    src = np.flatnonzero(keep)
    major, minor, n_major = (c, r, n_cols) if csc else (r, c, n_rows)
    order = np.lexsort((minor, major))
    ptr = np.searchsorted(major[order], np.arange(n_major + 1)).astype(np.int32)
    return src[order], minor[order].astype(np.int32), ptr


class Condensation:
    """Index maps of K_FF (CSC), K_FD and K_DD (CSR) for a pattern ``(indptr, indices)`` of
    an ``n x n`` matrix and a boolean ``free (n,)`` (module docstring)."""

    def __init__(self, indptr: np.ndarray, indices: np.ndarray, free: np.ndarray):
        free = np.asarray(free, dtype=bool)
        n = free.size
        self.free = free
        self.nnz = int(indices.size)
        self.n = n
        self._indptr, self._indices = np.asarray(indptr), np.asarray(indices)
        rows, cols = _rows(self._indptr), self._indices
        nf, nd = int(free.sum()), int(n - free.sum())
        new = np.empty(n, dtype=np.int64)
        new[free] = np.arange(nf)
        new[~free] = np.arange(nd)
        fr, fc = free[rows], free[cols]
        self._ff = _block(rows, cols, fr & fc, new, nf, nf, new, csc=True)
        self._fd = _block(rows, cols, fr & ~fc, new, nf, nd, new, csc=False)
        self._dd = _block(rows, cols, ~fr & ~fc, new, nd, nd, new, csc=False)
        self._shapes = {"ff": (nf, nf), "fd": (nf, nd), "dd": (nd, nd)}

    def fits(self, K) -> bool:
        """Whether ``K`` is CSR with the pattern these maps were built for."""
        if not (sp.isspmatrix_csr(K) and K.shape == (self.n, self.n) and K.nnz == self.nnz):
            return False
        same = K.indices is self._indices and K.indptr is self._indptr
        return same or (np.array_equal(K.indptr, self._indptr)
                        and np.array_equal(K.indices, self._indices))

    def split(self, data: np.ndarray):
        """(K_FF as CSC, K_FD as CSR, K_DD as CSR) of the matrix with this pattern and ``data``."""
        src, ind, ptr = self._ff
        Kff = sp.csc_matrix((data[src], ind, ptr), shape=self._shapes["ff"])
        src, ind, ptr = self._fd
        Kfd = sp.csr_matrix((data[src], ind, ptr), shape=self._shapes["fd"])
        src, ind, ptr = self._dd
        Kdd = sp.csr_matrix((data[src], ind, ptr), shape=self._shapes["dd"])
        return Kff, Kfd, Kdd
