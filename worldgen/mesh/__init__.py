"""Meshing: marching cubes over density grids, LOD transitions, open water, block faces; into
a Mesh."""

from worldgen.mesh.blocks import BlockMesh, block_mesh
from worldgen.mesh.faces import FACES
from worldgen.mesh.marching_cubes import GRID_CLEARANCE, marching_cubes, marching_cubes_with_halo
from worldgen.mesh.transvoxel import TRANSITION_WIDTH, LodMesh, lod_mesh
from worldgen.mesh.types import Mesh
from worldgen.mesh.water import SURFACE_HEIGHT, water_surface

__all__ = [
    "FACES",
    "GRID_CLEARANCE",
    "SURFACE_HEIGHT",
    "TRANSITION_WIDTH",
    "BlockMesh",
    "LodMesh",
    "Mesh",
    "block_mesh",
    "lod_mesh",
    "marching_cubes",
    "marching_cubes_with_halo",
    "water_surface",
]
