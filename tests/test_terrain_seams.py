"""Neighbouring chunks share their boundary planes bit for bit, on every axis and corner."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from worldgen import World
from worldgen.terrain import density as density_field

# Chunks around the surface, in caves, and across the sky boundary, negative included.
SURFACE_CHUNKS = [(3, 0, -2), (-5, 0, -7), (-1, -1, -1), (0, 1, 0), (-9, -3, 4), (2, -6, -3)]


@pytest.fixture(scope="module", params=["default", "default@2"])
def world(request: pytest.FixtureRequest) -> World:
    return World(1234, request.param)


@pytest.mark.parametrize("coords", SURFACE_CHUNKS)
@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_face_is_shared_bit_for_bit(world: World, coords: tuple[int, int, int], axis: str) -> None:
    cx, cy, cz = coords
    step = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}[axis]
    here = world.chunk(cx, cy, cz).density
    there = world.chunk(cx + step[0], cy + step[1], cz + step[2]).density
    # Arrays are [y, z, x].
    if axis == "x":
        mine, theirs = here[:, :, -1], there[:, :, 0]
    elif axis == "y":
        mine, theirs = here[-1, :, :], there[0, :, :]
    else:
        mine, theirs = here[:, -1, :], there[:, 0, :]
    assert mine.tobytes() == theirs.tobytes()


@pytest.mark.parametrize("coords", [(-1, -1, -1), (3, 0, -2), (-9, -3, 4)])
def test_eight_chunks_share_a_corner(world: World, coords: tuple[int, int, int]) -> None:
    cx, cy, cz = coords
    corners = set()
    for dx, dy, dz in itertools.product((0, 1), repeat=3):
        density = world.chunk(cx + dx, cy + dy, cz + dz).density
        # The point (c + 1) * N on each axis: the last sample of the lower chunk, the first
        # of the upper one.
        corners.add(
            density[-1 if dy == 0 else 0, -1 if dz == 0 else 0, -1 if dx == 0 else 0].tobytes()
        )
    assert len(corners) == 1


def test_halo_matches_the_neighbours_interior(world: World) -> None:
    # The mesh's normals use one sample beyond the chunk; it must be the neighbour's sample.
    here = world.chunk(3, 0, -2)
    east = world.chunk(4, 0, -2)
    # density_halo index 1 is the chunk origin; index N + 2 is origin + N + 1, which is the
    # neighbour's density index 1.
    n = here.size
    assert here.density_halo[1:-1, 1:-1, n + 2].tobytes() == east.density[:, :, 1].tobytes()


def _lowest_sky_chunk(world: World, cx: int, cz: int) -> int:
    """The cy of the uniform chunk just above the highest chunk computed in full."""
    for cy in range(world.config.max_y // 32 - 1, world.config.min_y // 32, -1):
        if world.chunk(cx, cy - 1, cz).uniform is None:
            return cy
    raise AssertionError("no computed chunk in this column")


@pytest.mark.parametrize(("cx", "cz"), [(0, 0), (-7, 5), (11, -13)])
def test_sky_boundary_is_seamless(world: World, cx: int, cz: int) -> None:
    # A chunk proved uniform (made without noise) sits on one computed in full.
    cy = _lowest_sky_chunk(world, cx, cz)
    below = world.chunk(cx, cy - 1, cz)
    above = world.chunk(cx, cy, cz)
    assert below.uniform is None
    assert above.uniform is not None
    assert below.density[-1].tobytes() == above.density[0].tobytes()


@pytest.mark.parametrize("coords", [(0, 6, 0), (5, 9, -3), (0, -7, 0), (-4, -8, 2), (2, 3, 1)])
def test_uniform_chunks_equal_their_full_computation(
    world: World, coords: tuple[int, int, int]
) -> None:
    chunk = world.chunk(*coords)
    density, materials, _ = world._generate(chunk.origin, skip_uniform=False)
    assert chunk.density_halo.tobytes() == density.tobytes()
    assert chunk.materials_halo.tobytes() == np.ascontiguousarray(materials).tobytes()


def _textbook_trilinear(lattice, lattice_origin, cell, cell_y, origin, shape):
    ny, nz, nx = shape
    out = np.empty(shape, dtype=np.float32)
    for j in range(ny):
        y = origin[1] + j
        cj = y // cell_y
        fy = (y - cj * cell_y) / cell_y
        jj = cj - lattice_origin[1] // cell_y
        for k in range(nz):
            z = origin[2] + k
            ck = z // cell
            fz = (z - ck * cell) / cell
            kk = ck - lattice_origin[2] // cell
            for i in range(nx):
                x = origin[0] + i
                ci = x // cell
                fx = (x - ci * cell) / cell
                ii = ci - lattice_origin[0] // cell
                v = lattice[jj : jj + 2, kk : kk + 2, ii : ii + 2]
                a00 = v[0, 0, 0] + fx * (v[0, 0, 1] - v[0, 0, 0])
                a01 = v[0, 1, 0] + fx * (v[0, 1, 1] - v[0, 1, 0])
                a10 = v[1, 0, 0] + fx * (v[1, 0, 1] - v[1, 0, 0])
                a11 = v[1, 1, 0] + fx * (v[1, 1, 1] - v[1, 1, 0])
                b0 = a00 + fz * (a01 - a00)
                b1 = a10 + fz * (a11 - a10)
                out[j, k, i] = b0 + fy * (b1 - b0)
    return out


@pytest.mark.parametrize(("cell", "cell_y"), [(4, 4), (2, 8), (8, 2)])
def test_separable_interpolation_equals_the_textbook_formula(cell: int, cell_y: int) -> None:
    rng = np.random.default_rng(7)
    origin = (-13, -29, 6)
    shape = (11, 9, 10)
    lattice_origin = (
        (origin[0] // cell) * cell,
        (origin[1] // cell_y) * cell_y,
        (origin[2] // cell) * cell,
    )
    lattice = rng.normal(size=(shape[0] // cell_y + 3, shape[1] // cell + 3, shape[2] // cell + 3))
    fast = density_field.interpolate(lattice, lattice_origin, cell, cell_y, origin, shape)
    slow = _textbook_trilinear(lattice, lattice_origin, cell, cell_y, origin, shape)
    assert fast.tobytes() == slow.tobytes()
