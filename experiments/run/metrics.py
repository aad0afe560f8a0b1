"""Error metrics of a surface model against an FEM reference (DESIGN "Results").

All metrics are dimensionless:

- :func:`field_errors`: relative RMS and maximum error of the surface displacement field,
  node by node (triangle nets share the FEM's surface nodes) or through the closest point on
  the FEM surface (grid nets), normalised by the FEM's contact displacement magnitude.
- :func:`curve_l2_error`: relative L2 error of the load-displacement curve at matched contact
  displacement, ``||F_m(d) - F_ref(d)||_2 / ||F_ref(d)||_2`` on a uniform grid of d over the
  range both curves cover.
- :func:`stiffness_ratio`: secant contact stiffness F/d of the model at its peak over that of
  the reference.
- :func:`nonlinearity_index`: ``max |F(d) - F_end d / d_end| / |F_end|`` over the loading
  branch; 0 for a straight line through the origin.

Along a load path (a quasi-static staircase or an FEM path, one state per level; the
large-deformation study, docs/LARGE_DEFORMATION.md):

- :func:`states_at`: a model's surface field at a contact displacement between its states
  (linear in the contact displacement, the zero state first).
- :func:`level_errors`: per state k of a reference, the model's relative field RMS error and
  contact-force error at matched displacement d_k, and its contact-displacement error at
  matched force F_k.
- :func:`secant_ratio`: the secant stiffness F/d at the last state over that at the first
  (1 for a linear curve, < 1 softening, > 1 stiffening).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "closest_points_on_triangles",
    "interpolate_on_surface",
    "field_errors",
    "loading_branch",
    "curve_l2_error",
    "stiffness_ratio",
    "nonlinearity_index",
    "states_at",
    "level_errors",
    "secant_ratio",
]


def closest_points_on_triangles(x: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Closest point of each point x[k] on triangle (a[k], b[k], c[k]); vectorised.

    Returns barycentric weights ``(k, 3)`` and the squared distances ``(k,)`` (Ericson,
    Real-Time Collision Detection, §5.1.5, region by region).
    """
    ab, ac, ap = b - a, c - a, x - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = x - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = x - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    k = len(x)
    bary = np.empty((k, 3))
    done = np.zeros(k, dtype=bool)

    def assign(mask, b0, b1, b2):
        m = mask & ~done
        bary[m, 0], bary[m, 1], bary[m, 2] = b0[m], b1[m], b2[m]
        done[m] = True

    one, zero = np.ones(k), np.zeros(k)
    with np.errstate(divide="ignore", invalid="ignore"):
        assign((d1 <= 0) & (d2 <= 0), one, zero, zero)                     # vertex a
        assign((d3 >= 0) & (d4 <= d3), zero, one, zero)                    # vertex b
        t = d1 / (d1 - d3)
        assign((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - t, t, zero)         # edge ab
        assign((d6 >= 0) & (d5 <= d6), zero, zero, one)                    # vertex c
        t = d2 / (d2 - d6)
        assign((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - t, zero, t)         # edge ac
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        assign((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), zero, 1 - t, t)  # edge bc
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        assign(np.ones(k, dtype=bool), 1 - v - w, v, w)                    # interior
    q = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return bary, np.einsum("ij,ij->i", x - q, x - q)


def interpolate_on_surface(x: np.ndarray, points: np.ndarray, faces: np.ndarray,
                           values: np.ndarray, n_candidates: int = 12) -> np.ndarray:
    """Values ``(n_v, d)`` at the nodes of a triangle surface, read at the closest surface
    point of each query point ``x (k, 3)`` (barycentric interpolation on that triangle).

    Candidate triangles are the ``n_candidates`` nearest by centroid (cKDTree).
    """
    x = np.asarray(x, float)
    cen = points[faces].mean(axis=1)
    kk = min(n_candidates, len(faces))
    _, cand = cKDTree(cen).query(x, k=kk)
    cand = cand.reshape(len(x), kk)
    xr = np.repeat(x, kk, axis=0)
    f = faces[cand.reshape(-1)]
    bary, d2 = closest_points_on_triangles(xr, points[f[:, 0]], points[f[:, 1]],
                                           points[f[:, 2]])
    best = np.argmin(d2.reshape(len(x), kk), axis=1)
    idx = np.arange(len(x)) * kk + best
    fb, bb = f[idx], bary[idx]
    return np.einsum("kj,kjd->kd", bb, values[fb])


def field_errors(u_model: np.ndarray, u_ref: np.ndarray, ref_contact_displacement: float
                 ) -> tuple[float, float]:
    """(relative RMS, relative max) of ``|u_model - u_ref|`` over nodes, both ``(n, 3)``."""
    scale = abs(float(ref_contact_displacement))
    err = np.linalg.norm(np.asarray(u_model) - np.asarray(u_ref), axis=1)
    if not scale > 0:
        return float("nan"), float("nan")
    return float(np.sqrt(np.mean(err**2)) / scale), float(err.max() / scale)


def loading_branch(d: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The part of a curve up to its peak |force|, with |d| made non-decreasing."""
    d, f = np.abs(np.asarray(d, float)), np.abs(np.asarray(f, float))
    if len(f) == 0:
        return d, f
    k = int(np.argmax(f)) + 1
    d, f = d[:k], f[:k]
    return np.maximum.accumulate(d), f


def curve_l2_error(d_model, f_model, d_ref, f_ref, n: int = 64) -> float:
    """Relative L2 error of force at matched displacement on the common displacement range."""
    dm, fm = loading_branch(d_model, f_model)
    dr, fr = loading_branch(d_ref, f_ref)
    if len(dm) < 2 or len(dr) < 2:
        return float("nan")
    hi = min(dm[-1], dr[-1])
    if not hi > 0:
        return float("nan")
    grid = np.linspace(0.0, hi, n)
    um, im = np.unique(dm, return_index=True)
    ur, ir = np.unique(dr, return_index=True)
    if len(um) < 2 or len(ur) < 2:
        return float("nan")
    a = np.interp(grid, um, fm[im])
    b = np.interp(grid, ur, fr[ir])
    nb = np.linalg.norm(b)
    return float(np.linalg.norm(a - b) / nb) if nb > 0 else float("nan")


def stiffness_ratio(d_model, f_model, d_ref, f_ref) -> float:
    """(F/d at the model's peak force) / (F/d at the reference's peak force)."""
    def secant(d, f):
        d, f = np.abs(np.asarray(d, float)), np.abs(np.asarray(f, float))
        if len(f) == 0:
            return float("nan")
        k = int(np.argmax(f))
        return float(f[k] / d[k]) if d[k] > 0 else float("nan")
    return secant(d_model, f_model) / secant(d_ref, f_ref)


def nonlinearity_index(d, f) -> float:
    """``max |F(d) - F_end d / d_end| / F_end`` on the loading branch (0: linear)."""
    dd, ff = loading_branch(d, f)
    if len(dd) < 2 or not (dd[-1] > 0 and ff[-1] > 0):
        return float("nan")
    chord = ff[-1] * dd / dd[-1]
    return float(np.max(np.abs(ff - chord)) / ff[-1])


def _with_zero(d, *arrays):
    """The reached states (finite d) with the zero state first, sorted by |d|."""
    d = np.abs(np.asarray(d, float))
    ok = np.isfinite(d)
    out = [np.r_[0.0, d[ok]]]
    for a in arrays:
        a = np.asarray(a, float)[ok]
        out.append(np.concatenate([np.zeros((1,) + a.shape[1:]), a]))
    order = np.argsort(out[0], kind="stable")
    return [x[order] for x in out]


def states_at(d_states, U_states, d_query) -> np.ndarray:
    """Fields ``(q, n, 3)`` at contact displacements ``d_query (q,)`` (magnitudes), linear in
    |d| between the states ``U_states (k, n, 3)`` at ``d_states (k,)`` (the zero state
    prepended; unreached states are NaN and ignored); NaN outside the states' range."""
    d, U = _with_zero(d_states, U_states)
    q = np.abs(np.asarray(d_query, float))
    out = np.full((len(q),) + U.shape[1:], np.nan)
    for i, x in enumerate(q):
        if not (np.isfinite(x) and x <= d[-1] * (1 + 1e-12)):
            continue
        j = int(np.clip(np.searchsorted(d, x), 1, len(d) - 1))
        w = (x - d[j - 1]) / (d[j] - d[j - 1]) if d[j] > d[j - 1] else 1.0
        out[i] = (1 - w) * U[j - 1] + w * U[j]
    return out


def _interp_within(x, xp, fp) -> np.ndarray:
    """np.interp on increasing ``xp``, NaN outside [xp[0], xp[-1]]."""
    x = np.asarray(x, float)
    y = np.interp(x, xp, fp)
    y[~(np.isfinite(x) & (x >= xp[0]) & (x <= xp[-1] * (1 + 1e-12)))] = np.nan
    return y


def level_errors(model: dict, ref: dict) -> dict:
    """Errors of ``model`` against ``ref`` at every state of ``ref``.

    Both are dicts of ``displacement (k,)``, ``force (k,)`` (contact, along the load, m and
    N; NaN for states not reached) and ``field (k, n, 3)``. Returns ``(k_ref,)`` arrays:

    - ``field_rms``: RMS_n |U_m(d_k) - U_ref,k| / |d_k|, U_m between the model's states
      (:func:`states_at`) at the reference's contact displacement d_k;
    - ``force_error``: F_m(d_k) / F_ref,k - 1 (F_m interpolated in |d| on the model's
      loading branch, the zero state first);
    - ``displacement_error``: d_m(F_k) / d_ref,k - 1 (d_m interpolated in |F| up to the
      model's force peak).

    NaN where the model's states do not cover d_k (or F_k): no extrapolation.
    """
    d_ref = np.abs(np.asarray(ref["displacement"], float))
    f_ref = np.abs(np.asarray(ref["force"], float))
    dm, fm = _with_zero(model["displacement"], np.abs(np.asarray(model["force"], float)))
    dm = np.maximum.accumulate(dm)
    with np.errstate(divide="ignore", invalid="ignore"):
        force_error = _interp_within(d_ref, dm, fm) / f_ref - 1.0
        k = int(np.argmax(fm)) + 1  # the loading branch: up to the force peak
        disp_error = _interp_within(f_ref, np.maximum.accumulate(fm[:k]), dm[:k]) / d_ref - 1.0
        U = states_at(model["displacement"], model["field"], d_ref)
        err = np.linalg.norm(U - np.asarray(ref["field"], float), axis=2)
        field_rms = np.sqrt(np.mean(err ** 2, axis=1)) / d_ref
    return {"field_rms": field_rms, "force_error": force_error,
            "displacement_error": disp_error}


def secant_ratio(d, f) -> float:
    """(F/d at the last reached state) / (F/d at the first), magnitudes; NaN with fewer than
    two reached states or no force at the first (a curve without stiffness)."""
    d, f = np.abs(np.asarray(d, float)), np.abs(np.asarray(f, float))
    ok = np.flatnonzero(np.isfinite(d) & np.isfinite(f) & (d > 0))
    if ok.size < 2 or not f[ok[0]] > 0:
        return float("nan")
    return float((f[ok[-1]] / d[ok[-1]]) / (f[ok[0]] / d[ok[0]]))
