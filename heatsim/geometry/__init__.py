"""Surface nets and the seed paper's shapes: the only wing of heatsim that reference_fem uses."""

from heatsim.geometry.bodies import kidney_surface, torus_surface
from heatsim.geometry.files import read_surface
from heatsim.geometry.grid import GridMesh
from heatsim.geometry.shapes import (
    Superquadric,
    centre_node,
    plane_grid,
    plane_trimesh,
    refinement_level,
    resolution_for_nodes,
    sphere_trimesh,
    superquadric_grid,
    superquadric_trimesh,
    support_bottom,
    top_node,
)
from heatsim.geometry.surface import SurfaceMesh

__all__ = [
    "SurfaceMesh",
    "GridMesh",
    "Superquadric",
    "superquadric_grid",
    "superquadric_trimesh",
    "refinement_level",
    "resolution_for_nodes",
    "plane_grid",
    "plane_trimesh",
    "sphere_trimesh",
    "support_bottom",
    "top_node",
    "centre_node",
    "read_surface",
    "kidney_surface",
    "torus_surface",
]
