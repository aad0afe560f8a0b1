"""Trajectory: the result of `HeatAnalogyModel.simulate`, with VTU/XDMF export through meshio.

Curves are sampled along the load direction (SI): contact force (applied, or the reaction
F_c = m a + gamma V + g_c under displacement control, docs/MODEL.md §8.17) and contact
displacement (P_c - X_c) . d. Node positions and temperatures are stored at the requested
output times plus the final state; exports carry the point fields ``temperature`` and
``displacement`` for ParaView.
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Trajectory"]


@dataclass(frozen=True)
class Trajectory:
    """Result of one simulate call.

    Attributes
    ----------
    times, force, displacement : (n_t,) s, N, m (contact, along the load direction)
    positions : {time: (n, 3)} at the output times plus the final state
    temperature : (n,) final temperature field
    n_steps : int; dt : float (initial/automatic step, s); wall_time_per_step : float (s)
    equilibrium : bool (the last hold phase ended at equilibrium, §4)
    drifting : bool (mean speed not decaying over the last hold phase, §4 L)
    status : "ok" | "unstable" | "truncated" (max_steps reached); message : str
    rest_points (n, 3), faces (m, 3) or None, temperatures {time: (n,)}, contact, supports,
    bookkeeping (dict of the §9 force sums), heat_stats (dict from the heat solve)
    """

    times: np.ndarray
    force: np.ndarray
    displacement: np.ndarray
    positions: dict
    temperature: np.ndarray
    n_steps: int
    dt: float
    wall_time_per_step: float
    equilibrium: bool = False
    drifting: bool = False
    status: str = "ok"
    message: str = ""
    rest_points: np.ndarray | None = None
    faces: np.ndarray | None = None
    temperatures: dict = field(default_factory=dict)
    contact: int = -1
    supports: np.ndarray | None = None
    bookkeeping: dict = field(default_factory=dict)
    heat_stats: dict = field(default_factory=dict)

    @property
    def final_time(self) -> float:
        return max(self.positions)

    @property
    def final_positions(self) -> np.ndarray:
        """(n, 3) positions at the end of the run."""
        return self.positions[self.final_time]

    @property
    def final_displacement(self) -> np.ndarray:
        """(n, 3) displacement P - X at the end of the run."""
        return self.final_positions - self.rest_points

    def _mesh(self, t: float):
        import meshio

        if self.faces is None or self.rest_points is None:
            raise ValueError("Trajectory has no faces/rest points to export")
        P = self.positions[t]
        T = self.temperatures.get(t, self.temperature if t == self.final_time else None)
        data = {"displacement": P - self.rest_points}
        if T is not None:
            data["temperature"] = np.asarray(T, float)
        return meshio.Mesh(self.rest_points, [("triangle", np.asarray(self.faces))],
                           point_data=data)

    def to_vtu(self, path, time: float | None = None) -> Path:
        """Write the state at `time` (default final) as VTU on the rest points, with point fields
        ``displacement`` (warp by vector in ParaView) and ``temperature``. Atomic write."""
        t = self.final_time if time is None else float(time)
        path = Path(path)
        mesh = self._mesh(t)
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(suffix=".vtu", dir=path.parent)
        os.close(fd)
        try:
            mesh.write(tmp, file_format="vtu")
            os.replace(tmp, path)
        finally:
            if os.path.exists(tmp):
                os.remove(tmp)
        return path

    def to_xdmf(self, path) -> Path:
        """Write all stored states as an XDMF time series (point fields displacement and
        temperature where stored) for ParaView."""
        import meshio

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with meshio.xdmf.TimeSeriesWriter(str(path), data_format="XML") as w:
            w.write_points_cells(self.rest_points, [("triangle", np.asarray(self.faces))])
            for t in sorted(self.positions):
                data = {"displacement": self.positions[t] - self.rest_points}
                T = self.temperatures.get(t)
                if T is not None:
                    data["temperature"] = np.asarray(T, float)
                w.write_data(float(t), point_data=data)
        return path
