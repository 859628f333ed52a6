"""Materials: the numba kernel that turns densities into palette ids by the surface rules.

The rules are those documented on ``SurfaceConfig``; this module applies them voxel by voxel.
Voxel (x, y, z) takes the density sampled at its minimum corner, the integer point (x, y, z):
solid exactly where that density is > 0. Air below sea level is water when it is open air
(the terrain density there is <= 0), and stays air when a cave carved it out of rock, so caves
stay dry and never flood.

Level-of-detail chunks (samples ``s = 2^k`` blocks apart) apply the same rules to their own
samples, each LOD voxel taking the sample at its minimum corner: depth below open air counted
in LOD voxels (a voxel ``d`` LOD voxels down lies ``d * s`` blocks down, so only depths with
``d * s < dirt_depth`` are surface depths), steepness from the gradient of the LOD samples,
height bands judged at the world height of the column's top block, and water and bedrock by
the world y of the voxel. That top block is ``top = y + depth * s + o``: the top solid
sample plus ``o = min(floor(s * d0 / (d0 - d1)), s - 1)`` blocks up to where the surface
crosses between it (density d0 > 0) and the open air sample above it (d1 <= 0), the crossing
the mesh shows. So the top LOD voxel of a column is grass where the LOD-0 top is, although
the LOD-0 voxel at its corner usually lies a few blocks under the surface (dirt), and a beach
or the sea floor's bands fall where LOD 0 has them.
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
    density: Densities, terrain: Densities, j: int, k: int, i: int, scan: int
) -> int:
    """Solid samples between (j, k, i) and open air above, or -1 if none within ``scan``.

    Cave air (density <= 0 where the terrain density is > 0) ends the scan: it is not open air.
    """
    for step in range(1, scan + 1):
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
    return surface_material_at(depth, y + depth, normal_y, scalars)


@numba.njit(cache=True, nogil=True)
def surface_material_at(depth: int, top: float, normal_y: float, scalars: Scalars) -> int:
    """Material of a solid voxel ``depth`` voxels below open air whose column tops at ``top``.

    ``top`` is the world height of the topmost solid voxel above it (``y + depth * s`` for
    voxels ``s`` blocks tall); only ``depth == 0`` (snow, grass) and the height bands at
    ``top`` matter, so the rules read the same at every level of detail.
    """
    sea_level = scalars[params.SEA_LEVEL]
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
def _surface_offset(density: Densities, j: int, k: int, i: int, spacing: int) -> int:
    """Blocks from solid sample (j, k, i) up to the top block under the surface above it.

    The sample above is open air; the surface crosses between them where the linear
    interpolation of the two densities is 0, as the mesh draws it. The top solid block lies
    below that crossing: ``floor(spacing * d0 / (d0 - d1))``, at most ``spacing - 1``, so 0
    at LOD 0 (where the sample itself is the top block).
    """
    if spacing == 1:
        return 0
    below = float(density[j, k, i])
    above = float(density[j + 1, k, i])
    # The ratio lies in (0, spacing]: truncation is the floor.
    return min(int(spacing * below / (below - above)), spacing - 1)


@numba.njit(cache=True, nogil=True)
def surface_scan(dirt_depth: int, spacing: int) -> int:
    """Samples above a voxel the rules look at: those with ``depth * spacing < dirt_depth``.

    ``dirt_depth`` at LOD 0; ``ceil(dirt_depth / spacing)`` in general (at least 1).
    """
    return -(-dirt_depth // spacing)


@numba.njit(cache=True, nogil=True)
def assign_materials(
    density: Densities,
    terrain: Densities,
    fine_origin: tuple[int, int, int],
    voxel_origin: tuple[int, int, int],
    size: int,
    scalars: Scalars,
    spacing: int,
) -> npt.NDArray[np.uint8]:
    """Material ids of the voxels in a cube of ``size`` voxels per axis, ``spacing`` blocks each.

    density, terrain : (ny, nz, nx) float32 final and terrain density on sample points
        ``spacing`` blocks apart, [y, z, x], point [0, 0, 0] at world ``fine_origin``; they
        must cover one point beyond the cube on every side and
        :func:`surface_scan` ``(dirt_depth, spacing)`` points above it.
    voxel_origin : world (x, y, z) of the cube's minimum voxel, on the sample grid.
    Returns (size, size, size) uint8, [y, z, x]. With ``spacing == 1`` these are the LOD-0
    rules exactly; coarser, the rules as the module docstring extends them.
    """
    out = np.empty((size, size, size), dtype=np.uint8)  # every element written below
    di = (voxel_origin[0] - fine_origin[0]) // spacing
    dj = (voxel_origin[1] - fine_origin[1]) // spacing
    dk = (voxel_origin[2] - fine_origin[2]) // spacing
    sea_level = scalars[params.SEA_LEVEL]
    bedrock_top = scalars[params.MIN_Y] + scalars[params.BEDROCK_LAYERS]
    scan = surface_scan(int(scalars[params.DIRT_DEPTH]), spacing)
    for vj in range(size):
        j = vj + dj
        y = float(voxel_origin[1] + vj * spacing)
        for vk in range(size):
            k = vk + dk
            for vi in range(size):
                i = vi + di
                material = materials.AIR
                if density[j, k, i] > 0.0:
                    depth = _open_air_depth(density, terrain, j, k, i, scan)
                    if y < bedrock_top:
                        material = materials.BEDROCK
                    elif depth < 0:
                        material = materials.STONE
                    else:
                        normal_y = _normal_y(density, j, k, i)
                        top = (
                            y + depth * spacing + _surface_offset(density, j + depth, k, i, spacing)
                        )
                        material = surface_material_at(depth, top, normal_y, scalars)
                elif y < sea_level and terrain[j, k, i] <= 0.0:
                    material = materials.WATER
                out[vj, vk, vi] = material
    return out
