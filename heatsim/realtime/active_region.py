"""Active region: step only the nodes a local load reaches (docs/MODEL.md §2 loop, §4, §5).

Under a load at the contact c, the transient heat solves spread the field a bounded number of
rings per step (Jacobi: ``sweeps`` rings, explicit: ``n_sub`` rings; both are one-ring
stencils), and a node feels a force only where T differs along one of its edges (Eq. 18) or it
has moved (tether, §4 A). Everywhere else the full model keeps ``T = T0, g = 0, V = 0,
P = X`` up to the field's tail. `ActiveRegion` steps only the region R (the nodes above the
tolerance plus a halo of rings); every other node is frozen at rest, i.e. treated as a support:
**Dirichlet T0 and pinned** at the frozen boundary. That is exact where the full model's frozen
nodes have T = T0 and zero force, and in error by the field's tail elsewhere, which the growth
rule bounds:

* after every chunk of steps, the *band* (the region's nodes within ``halo`` rings of the
  frozen nodes) and the ghost ring (the frozen nodes next to the region) are checked:
  ``|T - T0| > tol * max_R |T - T0|``, ``|g| > tol * max_R |g|`` or
  ``|V| > tol * max_R |V|`` on any of them grows the region by ``grow`` rings (at least the
  halo, and half the current radius: geometric growth amortises the rebuilds);
* chunks are short enough (``halo // rings_per_step`` steps) that the front cannot cross the
  halo between two checks;
* nodes are never removed, so a node that moves is never frozen again.

The steady heat solve is not supported: its point-source field is global (the logarithmic
Green's function of §4 T), so there is no local region to keep.

Stepping goes through `heatsim.realtime.fused.FusedStepper.set_region` (closures L and A, heat
relaxation / explicit); the state is the model's own `ModelState`, so the model's positions,
temperature and reaction read as for a full run.
"""

from __future__ import annotations

import math

import numpy as np

from heatsim.errors import ParameterError
from heatsim.realtime.fused import FusedStepper

__all__ = ["ActiveRegion", "ring_expand"]


def ring_expand(indptr: np.ndarray, indices: np.ndarray, mask: np.ndarray,
                frontier: np.ndarray, rings: int) -> tuple[np.ndarray, np.ndarray]:
    """Grow the boolean `mask` (n,) in place by `rings` edge rings from the node ids
    `frontier` (the outermost ring of the mask); returns (mask, new frontier). Cost is
    proportional to the nodes touched (CSR gathers, no loop over nodes)."""
    for _ in range(int(rings)):
        if frontier.size == 0:
            break
        starts, ends = indptr[frontier], indptr[frontier + 1]
        lens = ends - starts
        offs = np.repeat(starts - np.cumsum(np.r_[0, lens[:-1]]), lens) + np.arange(lens.sum())
        nb = indices[offs]
        nb = np.unique(nb[~mask[nb]])
        mask[nb] = True
        frontier = nb
    return mask, frontier


class ActiveRegion:
    """Active-set stepping of a `HeatAnalogyModel` under a local load.

    Parameters
    ----------
    model : HeatAnalogyModel, closure L or A, heat "relaxation" or "explicit"
    tol : relative tolerance of the growth test (of max |T - T0|, max |g|, max |V| over the
        region), e.g. 1e-4
    halo : rings kept beyond the part above the tolerance (>= 2)
    grow : rings added per growth (None: max(halo, radius / 2))
    backend : "numba" | "numpy" (the kernels' twins)

    Attributes
    ----------
    region : (n,) bool, the stepped nodes; radius : rings from the contact;
    history : list of (step, n_active) at each growth; stats : growths, checks
    """

    def __init__(self, model, tol: float = 1e-4, halo: int = 6, grow: int | None = None,
                 backend: str = "numba"):
        if model.heat_kind not in ("relaxation", "explicit"):
            raise ParameterError(
                f"heat: the active region needs a local (transient) heat solve, allowed "
                f"['relaxation', 'explicit']; got {model.heat_kind!r} (the steady point-source "
                f"field is global)")
        if not (tol > 0 and math.isfinite(tol)):
            raise ParameterError(f"tol: allowed range (0, inf); got {tol!r}")
        if int(halo) != halo or halo < 2:
            raise ParameterError(f"halo: allowed range integer >= 2; got {halo!r}")
        self.model = model
        self.stepper = FusedStepper(model, backend=backend)
        self.tol = float(tol)
        self.halo = int(halo)
        self._grow = None if grow is None else int(grow)
        self.indptr, self.indices = (np.asarray(a, dtype=np.int64) for a in model.mesh.neighbours)
        self.stats = dict(growths=0, checks=0)
        self.history: list[tuple[int, int]] = []
        self.reset()

    def reset(self):
        """Model back to rest; the region back to the contact plus `halo` rings."""
        self.model.reset()
        n = self.model.n
        self.region = np.zeros(n, dtype=bool)
        c = self.model.contact
        self.region[c] = True
        self._frontier = np.array([c], dtype=np.int64)
        self.radius = 0
        self.stats = dict(growths=0, checks=0)
        self.history = []
        self._since = 0
        self._expand(self.halo)

    # ---------------------------------------------------------------------------- region
    def _expand(self, rings: int):
        self.region, self._frontier = ring_expand(self.indptr, self.indices, self.region,
                                                  self._frontier, rings)
        self.radius += int(rings)
        # band: region nodes within `halo` rings of the frozen set, found from the frozen side
        frozen_ring = self._ghost_ring()
        band = np.zeros_like(self.region)
        band[frozen_ring] = True
        ring_expand(self.indptr, self.indices, band, frozen_ring, self.halo)
        band &= self.region
        self.band = np.flatnonzero(band)
        self.stepper.set_region(self.region)
        self.ghost = self.stepper.ghost
        self.history.append((self.model.n_steps, int(self.region.sum())))

    def _ghost_ring(self) -> np.ndarray:
        f = self._frontier
        if f.size == 0:
            return f
        starts, ends = self.indptr[f], self.indptr[f + 1]
        lens = ends - starts
        offs = np.repeat(starts - np.cumsum(np.r_[0, lens[:-1]]), lens) + np.arange(lens.sum())
        nb = self.indices[offs]
        return np.unique(nb[~self.region[nb]])

    @property
    def n_active(self) -> int:
        return int(self.region.sum())

    def rings_per_step(self, dt: float) -> int:
        """Rings the heat front can cross in one step (Jacobi sweeps / explicit sub-steps);
        Gauss-Seidel sweeps in node order reach any distance: the halo (check every step)."""
        return self.stepper.rings_per_step(dt) or self.halo

    def needs_growth(self) -> bool:
        """The growth test on the band and the ghost ring (see the module docstring)."""
        m = self.model
        st = m.state
        self.stats["checks"] += 1
        r = np.flatnonzero(self.region)
        dT = np.abs(st.T[r] - m.params.T0)
        g2 = np.einsum("ij,ij->i", st.g[r], st.g[r])
        v2 = st.v2[r]
        tT, tg, tv = (self.tol * float(dT.max()), self.tol * math.sqrt(float(g2.max())),
                      self.tol * math.sqrt(float(v2.max())))
        b, gh = self.band, self.ghost
        if b.size and (np.abs(st.T[b] - m.params.T0).max() > tT
                       or math.sqrt(float(np.einsum("ij,ij->i", st.g[b], st.g[b]).max())) > tg
                       or math.sqrt(float(st.v2[b].max())) > tv):
            return True
        if gh.size and math.sqrt(float(np.einsum("ij,ij->i", st.g[gh], st.g[gh]).max())) > tg:
            return True
        return False

    def grow(self) -> None:
        """Add `grow` rings (default max(halo, radius // 2))."""
        if self._frontier.size == 0:
            return
        k = self._grow if self._grow is not None else max(self.halo, self.radius // 2)
        self._expand(k)
        self.stats["growths"] += 1

    # ---------------------------------------------------------------------------- stepping
    def advance(self, force, dt: float, n_steps: int = 1, target=None, target_velocity=None):
        """As `FusedStepper.advance`, growing the region between chunks of steps.

        Returns the contact force vector (applied, or the reaction under displacement control).
        """
        chunk = max(1, self.halo // max(1, self.rings_per_step(dt)))
        done = 0
        out = None
        while done < n_steps:
            k = 1 if target is not None else min(chunk - self._since, n_steps - done)
            out = self.stepper.advance(force, dt, k, target=target,
                                       target_velocity=target_velocity)
            done += k
            self._since += k
            if self._since >= chunk:
                self._since = 0
                if self.needs_growth():
                    self.grow()
        return out
