"""Materials: the numba kernel that turns densities into palette ids by the surface rules.

The rules are those documented on ``SurfaceConfig``; this module applies them voxel by voxel.
Voxel (x, y, z) takes the density sampled at its minimum corner, the integer point (x, y, z):
solid exactly where that density is > 0. Air below sea level is water when it is open air
(the terrain density there is <= 0), and stays air when a cave carved it out of rock, so caves
stay dry and never flood.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import numpy.typing as npt

from worldgen.terrain import materials, params

Densities = npt.NDArray[np.float32]
"""Final or terrain density on integer points, (ny, nz, nx) float32, [y, z, x]."""
Scalars = npt.NDArray[np.float64]
"""The packed scalar parameters of a world (``params``), float64."""


@numba.njit(cache=True, nogil=True)
def _open_air_depth(
    density: Densities, terrain: Densities, j: int, k: int, i: int, dirt_depth: int
) -> int:
    """Solid voxels between (j, k, i) and open air above, or -1 if none within dirt_depth.

    Cave air (density <= 0 where the terrain density is > 0) ends the scan: it is not open air.
    """
    for step in range(1, dirt_depth + 1):
        if density[j + step, k, i] <= 0.0:
            return step - 1 if terrain[j + step, k, i] <= 0.0 else -1
    return -1


@numba.njit(cache=True, nogil=True)
def _normal_y(density: Densities, j: int, k: int, i: int) -> float:
    """Vertical component of the outward normal -grad(d)/|grad(d)| (1 where flat or undefined)."""
    gx = float(density[j, k, i + 1]) - float(density[j, k, i - 1])
    gy = float(density[j + 1, k, i]) - float(density[j - 1, k, i])
    gz = float(density[j, k + 1, i]) - float(density[j, k - 1, i])
    norm = math.sqrt(gx * gx + gy * gy + gz * gz)
    return -gy / norm if norm > 0.0 else 1.0


@numba.njit(cache=True, nogil=True)
def surface_material(depth: int, y: float, normal_y: float, scalars: Scalars) -> int:
    """Material of a solid voxel ``depth`` blocks below open air (the rules, in order).

    Height bands (snow, sea floor, beach) are judged at the top of the voxel's column of
    solid voxels, ``y + depth``, so a column is layered consistently (no sand under grass).
    """
    sea_level = scalars[params.SEA_LEVEL]
    top = y + depth
    if normal_y < scalars[params.CLIFF_NORMAL_Y]:
        return materials.STONE
    if top >= scalars[params.SNOW_LINE]:
        return materials.SNOW if depth == 0 else materials.STONE
    if top < sea_level:
        return (
            materials.GRAVEL if top < sea_level - scalars[params.GRAVEL_DEPTH] else materials.SAND
        )
    if top <= sea_level + scalars[params.BEACH_HEIGHT]:
        return materials.SAND
    return materials.GRASS if depth == 0 else materials.DIRT


@numba.njit(cache=True, nogil=True)
def assign_materials(
    density: Densities,
    terrain: Densities,
    fine_origin: tuple[int, int, int],
    voxel_origin: tuple[int, int, int],
    size: int,
    scalars: Scalars,
) -> npt.NDArray[np.uint8]:
    """Material ids of the voxels in a cube of ``size`` voxels per axis.

    density, terrain : (ny, nz, nx) float32 final and terrain density on integer points,
        [y, z, x], point [0, 0, 0] at world ``fine_origin``; they must cover one point beyond
        the cube on every side and ``dirt_depth`` points above it.
    voxel_origin : world (x, y, z) of the cube's minimum voxel.
    Returns (size, size, size) uint8, [y, z, x].
    """
    out = np.empty((size, size, size), dtype=np.uint8)  # every element written below
    di = voxel_origin[0] - fine_origin[0]
    dj = voxel_origin[1] - fine_origin[1]
    dk = voxel_origin[2] - fine_origin[2]
    sea_level = scalars[params.SEA_LEVEL]
    bedrock_top = scalars[params.MIN_Y] + scalars[params.BEDROCK_LAYERS]
    dirt_depth = int(scalars[params.DIRT_DEPTH])
    for vj in range(size):
        j = vj + dj
        y = float(voxel_origin[1] + vj)
        for vk in range(size):
            k = vk + dk
            for vi in range(size):
                i = vi + di
                material = materials.AIR
                if density[j, k, i] > 0.0:
                    depth = _open_air_depth(density, terrain, j, k, i, dirt_depth)
                    if y < bedrock_top:
                        material = materials.BEDROCK
                    elif depth < 0:
                        material = materials.STONE
                    else:
                        normal_y = _normal_y(density, j, k, i)
                        material = surface_material(depth, y, normal_y, scalars)
                elif y < sea_level and terrain[j, k, i] <= 0.0:
                    material = materials.WATER
                out[vj, vk, vi] = material
    return out
