"""Meshing: marching cubes over density grids, into a :class:`Mesh`."""

from worldgen.mesh.marching_cubes import GRID_CLEARANCE, marching_cubes, marching_cubes_with_halo
from worldgen.mesh.types import Mesh

__all__ = ["GRID_CLEARANCE", "Mesh", "marching_cubes", "marching_cubes_with_halo"]
