"""Surface nets of the heat analogy: triangle nets (Eq. 11/12) and rectangular u-v nets (Eq. 9/10).

The classes live in one module each (``heatsim.geometry.surface.SurfaceMesh``,
``heatsim.geometry.grid.GridMesh``, on the shared base ``heatsim.geometry.edge_net.EdgeNet``);
this module keeps the historical import path ``heatsim.geometry.mesh``.

Both classes are frozen and validated on construction. Topology (edges, incidence,
neighbours) is computed once and cached; geometry (lengths, cotangent weights, control areas,
normals) is a vectorised function of the current positions ``P`` ``(n_nodes, 3)``, so the same
mesh serves the rest and the deformed configuration (docs/MODEL.md §8.11).
"""

from heatsim.geometry.edge_net import COINCIDENT_TOL, EdgeNet
from heatsim.geometry.grid import GridMesh
from heatsim.geometry.surface import MIN_ANGLE_DEG, MIN_AREA_RATIO, SurfaceMesh

__all__ = ["SurfaceMesh", "GridMesh", "EdgeNet", "MIN_ANGLE_DEG", "MIN_AREA_RATIO",
           "COINCIDENT_TOL"]
