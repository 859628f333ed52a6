"""Marching cubes: against skimage, analytic shapes, manifoldness, normals, winding, seams."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
import skimage.measure
import trimesh
from scipy.spatial import cKDTree

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.mesh import (
    GRID_CLEARANCE,
    SURFACE_HEIGHT,
    Mesh,
    marching_cubes,
    marching_cubes_with_halo,
    water_surface,
)

CHUNK = 8  # voxels per chunk axis in the seam tests: small, and enough for several crossings
MAX_WAVENUMBER = 0.3  # radians per sample per axis: smooth enough that gradients agree locally


def sphere(size: int, radius: float, center: float | None = None) -> npt.NDArray[np.float32]:
    """(size,)*3 float32 density ``radius - distance`` around ``center`` (default: the middle)."""
    middle = (size - 1) / 2 if center is None else center
    axis = np.arange(size, dtype=np.float64) - middle
    distance = np.sqrt(axis[:, None, None] ** 2 + axis[None, :, None] ** 2 + axis**2)
    return (radius - distance).astype(np.float32)


def world_density(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> npt.NDArray[np.float32]:
    """A smooth synthetic world (a wavy ground with overhangs), float32, at world points."""
    value = 4.0 - 0.35 * y + 2.0 * np.sin(0.41 * x + 0.3) * np.cos(0.37 * z - 0.2)
    value += 1.5 * np.sin(0.29 * x + 0.53 * y + 0.17 * z)
    return value.astype(np.float32)


def smooth_field(shape: tuple[int, int, int], seed: int) -> npt.NDArray[np.float32]:
    """A smooth random field [y, z, x]: a few random plane waves, wavelengths >= 12 samples."""
    rng = np.random.default_rng(seed)
    y, z, x = np.indices(shape, dtype=np.float64)
    value = np.zeros(shape)
    for _ in range(4):
        kx, ky, kz = rng.uniform(-MAX_WAVENUMBER, MAX_WAVENUMBER, 3)
        value += np.sin(kx * x + ky * y + kz * z + rng.uniform(0, 6.3))
    return value.astype(np.float32)


def edge_use(mesh: Mesh) -> npt.NDArray[np.int64]:
    """How many triangles use each distinct undirected edge."""
    t = mesh.indices.astype(np.int64)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)[1]


def directed_edge_use(mesh: Mesh) -> npt.NDArray[np.int64]:
    """How many triangles traverse each directed edge (1 everywhere when consistently wound)."""
    t = mesh.indices.astype(np.int64)
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return np.unique(edges, axis=0, return_counts=True)[1]


def doubled_areas(mesh: Mesh) -> npt.NDArray[np.float64]:
    """Twice each triangle's area, from its float32 corners in float64."""
    p = mesh.positions.astype(np.float64)[mesh.indices]
    return np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def face_normals(mesh: Mesh) -> npt.NDArray[np.float64]:
    """(F, 3) cross-product normals, their direction given by the winding."""
    p = mesh.positions.astype(np.float64)[mesh.indices]
    return np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])


@pytest.mark.parametrize(
    "density",
    [
        pytest.param(np.random.default_rng(0).standard_normal((9, 10, 11)), id="noise"),
        pytest.param(smooth_field((17, 12, 14), seed=1), id="waves"),
        pytest.param(sphere(16, 5.3), id="sphere"),
    ],
)
def test_vertices_match_skimage(density: np.ndarray) -> None:
    density = density.astype(np.float32)
    mesh = marching_cubes(density, 0.1)
    verts, *_ = skimage.measure.marching_cubes(density, 0.1, method="lorensen")
    reference = verts[:, [2, 0, 1]]  # skimage's (axis 0, 1, 2) = (y, z, x) -> (x, y, z)
    assert mesh.vertex_count == len(reference)
    distance, _ = cKDTree(reference).query(mesh.positions)
    # Equal but where the clearance moved a vertex off a grid point (at most that far).
    assert np.median(distance) < 1e-6
    assert distance.max() <= GRID_CLEARANCE + 1e-6


@pytest.mark.parametrize(
    ("radius", "size", "tolerance"),
    [(10.0, 26, 0.01), (6.5, 18, 0.02)],  # chords cut the curve: smaller spheres lose more
)
def test_sphere_area_and_volume(radius: float, size: int, tolerance: float) -> None:
    mesh = marching_cubes(sphere(size, radius))
    solid = trimesh.Trimesh(mesh.positions, mesh.indices, process=False)
    assert solid.is_watertight
    assert solid.area == pytest.approx(4 * np.pi * radius**2, rel=tolerance)
    assert solid.volume == pytest.approx(4 / 3 * np.pi * radius**3, rel=tolerance)


def test_plane_is_exact() -> None:
    """Solid below y = 4.25: a flat quad grid at that height, normals straight up."""
    y = np.arange(9, dtype=np.float32)[:, None, None]
    density = np.broadcast_to(4.25 - y, (9, 6, 7)).astype(np.float32)
    mesh = marching_cubes(density)
    assert np.all(mesh.positions[:, 1] == np.float32(4.25))
    assert doubled_areas(mesh).sum() / 2 == pytest.approx((6 - 1) * (7 - 1))
    np.testing.assert_array_equal(mesh.normals, np.tile([0, 1, 0], (mesh.vertex_count, 1)))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("kind", ["noise", "integers"])
def test_manifold_and_no_zero_area(seed: int, kind: str) -> None:
    rng = np.random.default_rng(seed)
    shape = (11, 12, 13)
    if kind == "noise":
        density = rng.standard_normal(shape).astype(np.float32)
    else:  # a third of the samples exactly at the level
        density = rng.integers(-1, 2, shape).astype(np.float32)
    open_mesh = marching_cubes(density)
    assert edge_use(open_mesh).max() <= 2
    assert directed_edge_use(open_mesh).max() == 1  # neighbours agree on orientation
    assert doubled_areas(open_mesh).min() > 0
    closed = marching_cubes(np.pad(density, 1, constant_values=-1.0))
    assert np.all(edge_use(closed) == 2)
    assert doubled_areas(closed).min() > 0


def test_samples_at_level_are_air() -> None:
    """One solid sample among samples exactly at the level: a closed octahedron around it.

    Its six vertices would land on the six air samples; each moves GRID_CLEARANCE into its
    edge (towards the solid sample at 1).
    """
    density = np.zeros((3, 3, 3), dtype=np.float32)
    density[1, 1, 1] = 1.0
    mesh = marching_cubes(density)
    assert (mesh.vertex_count, mesh.triangle_count) == (6, 8)
    moved = np.sort(mesh.positions[mesh.positions != 1])
    np.testing.assert_array_equal(moved, [GRID_CLEARANCE] * 3 + [2 - GRID_CLEARANCE] * 3)
    assert np.all(edge_use(mesh) == 2)
    assert marching_cubes(np.zeros((4, 4, 4), dtype=np.float32)).is_empty


def test_vertices_keep_the_clearance_from_grid_points() -> None:
    """Samples at and within float32 rounding of the level: every fraction stays in range."""
    rng = np.random.default_rng(11)
    density = rng.integers(-1, 2, (10, 10, 10)).astype(np.float32)
    density *= rng.choice(np.array([1, 1e-7, 1e-30], np.float32), density.shape)
    mesh = marching_cubes(density)
    fraction = mesh.positions.astype(np.float64) % 1.0
    inside = fraction[fraction != 0]
    assert len(inside) == mesh.vertex_count  # one coordinate strictly inside the edge
    assert inside.min() >= GRID_CLEARANCE
    assert inside.max() <= 1 - GRID_CLEARANCE


def test_no_vertex_on_a_grid_point() -> None:
    density = np.random.default_rng(5).integers(-1, 2, (10, 10, 10)).astype(np.float32)
    mesh = marching_cubes(density)
    whole = mesh.positions == np.round(mesh.positions)
    assert np.all(whole.sum(axis=1) == 2)  # two grid coordinates, one strictly inside the edge


def test_normals_unit_and_radial_on_sphere() -> None:
    size, radius = 24, 8.0
    mesh = marching_cubes(sphere(size, radius))
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-6)
    radial = mesh.positions - (size - 1) / 2
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", mesh.normals, radial).min() > 0.99


@pytest.mark.parametrize(
    "density",
    [
        sphere(20, 7.0),
        -sphere(20, 7.0),
        smooth_field((20, 20, 20), seed=3),
        -smooth_field((15, 18, 16), seed=4),
    ],
    ids=["sphere", "bubble", "waves", "inverted waves"],
)
def test_winding_is_counter_clockwise_from_air(density: np.ndarray) -> None:
    mesh = marching_cubes(density)
    vertex_normals = mesh.normals[mesh.indices].sum(axis=1)
    agreement = np.einsum("ij,ij->i", face_normals(mesh), vertex_normals)
    assert agreement.min() > 0


def test_cavity_encloses_box_minus_sphere() -> None:
    """A solid box with a spherical bubble: positive volume, so both shells face the air."""
    radius = 6.0
    inside = np.minimum(-sphere(18, radius), 1.0)  # solid at 1 outside the bubble
    solid = trimesh.Trimesh(*_arrays(marching_cubes(np.pad(inside, 1, constant_values=-1.0))))
    box = 18.0**3  # the walls sit halfway between the solid samples 1..18 and the air pad
    assert solid.is_watertight
    expected = box - 4 / 3 * np.pi * radius**3
    assert solid.volume == pytest.approx(expected, rel=0.01)


def _arrays(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces, as trimesh takes them."""
    return mesh.positions, mesh.indices


@pytest.mark.parametrize(
    "density",
    [
        np.zeros((0, 0, 0)),
        np.zeros((1, 5, 5)),
        np.full((6, 6, 6), -1.0),
        np.full((6, 6, 6), 2.5),
        np.zeros((2, 2, 2)),
    ],
    ids=["no samples", "one layer", "all air", "all solid", "all at level"],
)
def test_empty_and_uniform_give_empty_meshes(density: np.ndarray) -> None:
    mesh = marching_cubes(density.astype(np.float32))
    assert (mesh.vertex_count, mesh.triangle_count) == (0, 0)
    assert mesh.positions.shape == (0, 3)
    assert mesh.indices.dtype == np.uint32


def test_materials_come_from_the_solid_sample() -> None:
    rng = np.random.default_rng(7)
    density = rng.standard_normal((8, 9, 10)).astype(np.float32)
    materials = rng.integers(1, 255, density.shape, dtype=np.uint8)
    mesh = marching_cubes(density, materials=materials)
    assert mesh.materials is not None
    lower = np.floor(mesh.positions).astype(np.int64)
    upper = np.ceil(mesh.positions).astype(np.int64)
    lower_solid = density[lower[:, 1], lower[:, 2], lower[:, 0]] > 0
    solid = np.where(lower_solid[:, None], lower, upper)
    np.testing.assert_array_equal(mesh.materials, materials[solid[:, 1], solid[:, 2], solid[:, 0]])


def test_halo_meshes_the_interior() -> None:
    density = smooth_field((12, 11, 13), seed=8)
    counter = np.arange(np.prod(np.subtract(density.shape, 1)))
    materials = (counter % 251).astype(np.uint8).reshape(np.subtract(density.shape, 1))
    halo = marching_cubes_with_halo(density, materials=materials)
    inner = marching_cubes(density[1:-1, 1:-1, 1:-1], materials=materials[1:, 1:, 1:])
    np.testing.assert_array_equal(halo.positions, inner.positions)
    np.testing.assert_array_equal(halo.indices, inner.indices)
    assert halo.materials is not None
    np.testing.assert_array_equal(halo.materials, inner.materials)
    # Normals differ only where the plain call had to use one-sided differences.
    upper = np.array(density.shape)[[2, 0, 1]] - 3
    inside = np.all((halo.positions > 1) & (halo.positions < upper - 1), axis=1)
    np.testing.assert_array_equal(halo.normals[inside], inner.normals[inside])


def chunk_mesh(chunk: tuple[int, int, int]) -> Mesh:
    """Mesh of chunk (cx, cy, cz) of :func:`world_density`, with a material per world point."""
    cx, cy, cz = chunk
    span = np.arange(-1, CHUNK + 2)
    y, z, x = np.meshgrid(cy * CHUNK + span, cz * CHUNK + span, cx * CHUNK + span, indexing="ij")
    materials = ((x * 7 + y * 13 + z * 31) % 256).astype(np.uint8)[:-1, :-1, :-1]
    return marching_cubes_with_halo(world_density(x, y, z), materials=materials)


def boundary_vertices(chunk: tuple[int, int, int]) -> dict[tuple[float, ...], bytes]:
    """World position -> normal and material bytes, for each vertex on a face of the chunk."""
    mesh = chunk_mesh(chunk)
    assert mesh.materials is not None
    on_face = np.any((mesh.positions == 0) | (mesh.positions == CHUNK), axis=1)
    world = mesh.positions.astype(np.float64) + np.array(chunk) * CHUNK
    return {
        tuple(world[v]): mesh.normals[v].tobytes() + mesh.materials[v].tobytes()
        for v in np.flatnonzero(on_face)
    }


def shared(a: tuple[int, int, int], b: tuple[int, int, int], point: tuple[float, ...]) -> bool:
    """Whether ``point`` lies in both chunks' closed boxes."""
    return all(
        max(p, q) * CHUNK <= c <= (min(p, q) + 1) * CHUNK
        for p, q, c in zip(a, b, point, strict=True)
    )


@pytest.mark.parametrize(
    "chunks",
    [
        [(0, 0, 0), (1, 0, 0)],
        [(0, 0, 0), (0, 1, 0)],
        [(2, 1, 3), (2, 1, 4)],
        [(-1, 1, -1), (0, 1, -1)],
        [(x, y, z) for x in (-1, 0) for y in (0, 1) for z in (-1, 0)],
    ],
    ids=["x", "y", "z (offset)", "negative x", "eight at a corner"],
)
def test_seams_are_bit_exact(chunks: list[tuple[int, int, int]]) -> None:
    vertices = {chunk: boundary_vertices(chunk) for chunk in chunks}
    checked = 0
    for a in chunks:
        for b in chunks:
            if a == b:
                continue
            ours = {p: v for p, v in vertices[a].items() if shared(a, b, p)}
            theirs = {p: v for p, v in vertices[b].items() if shared(a, b, p)}
            assert ours == theirs
            checked += len(ours)
    assert checked > 0


@pytest.mark.parametrize(
    ("density", "error"),
    [
        (np.zeros((4, 4)), InvalidArgumentValue),
        (np.full((3, 3, 3), np.nan), InvalidArgumentValue),
        (np.zeros((3, 3, 3), dtype=bool), InvalidArgumentType),
    ],
    ids=["2-D", "NaN", "bool"],
)
def test_bad_density_raises(density: np.ndarray, error: type[Exception]) -> None:
    with pytest.raises(error):
        marching_cubes(density)


def test_materials_shape_is_checked() -> None:
    with pytest.raises(InvalidArgumentValue, match="materials"):
        marching_cubes_with_halo(np.zeros((5, 5, 5)), materials=np.zeros((5, 5, 5), np.uint8))


def test_water_cell_is_the_documented_example() -> None:
    liquid = np.zeros((2, 2, 2), dtype=bool)
    liquid[0, 0, 0] = True
    mesh = water_surface(liquid, ~liquid, 7)
    np.testing.assert_array_equal(mesh.positions, [[0, 0, 0], [1, 0, 0], [0, 0, 1], [1, 0, 1]])
    np.testing.assert_array_equal(mesh.indices, [[0, 2, 1], [1, 2, 3]])
    assert np.all(face_normals(mesh) == [0, 1, 0])  # counter-clockwise seen from above
    assert np.all(mesh.materials == 7)


def test_water_under_a_roof_or_below_water_has_no_surface() -> None:
    level = np.zeros((4, 5, 5), dtype=bool)
    level[:2] = True  # water in levels 0 and 1
    air = ~level
    roofed = air.copy()
    roofed[2] = False  # rock right above the water
    assert water_surface(level, roofed, 7).is_empty
    mesh = water_surface(level, air, 7)
    assert np.all(mesh.positions[:, 1] == 1 + SURFACE_HEIGHT)  # only the top level
    assert mesh.triangle_count == 2 * 4 * 4
    assert edge_use(mesh).max() == 2


def test_water_shapes_are_checked() -> None:
    with pytest.raises(InvalidArgumentValue, match="shape"):
        water_surface(np.zeros((3, 3, 3), bool), np.zeros((3, 3, 2), bool), 7)
