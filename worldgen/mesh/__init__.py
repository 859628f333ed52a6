"""Meshing: marching cubes over density grids and open water surfaces, into a :class:`Mesh`."""

from worldgen.mesh.marching_cubes import GRID_CLEARANCE, marching_cubes, marching_cubes_with_halo
from worldgen.mesh.types import Mesh
from worldgen.mesh.water import SURFACE_HEIGHT, water_surface

__all__ = [
    "GRID_CLEARANCE",
    "SURFACE_HEIGHT",
    "Mesh",
    "marching_cubes",
    "marching_cubes_with_halo",
    "water_surface",
]
