"""Skirts of block meshes (worldgen.mesh.blocks): no gap where levels of detail meet.

A LOD-1 chunk and the four LOD-0 chunks on its -x face are encoded as a client would ask for
them (the fine chunks with ``faces=+x``, the coarse one with ``faces=-x``), decoded with
trimesh and placed in the world by their nodes. Rays from the air, from above and from the
side, across the border between the levels, must meet a triangle where they first enter a
block of the voxels the two levels show (each side its own chunks'); without the skirts the
same rays pass through the gaps. A ray-triangle test written here (Moller-Trumbore) casts
them: trimesh's own needs rtree or embree.
"""

from __future__ import annotations

import io

import numpy as np
import numpy.typing as npt
import pytest
import trimesh
from test_block_mesh import DIRECTIONS, assert_outward, naive_faces, shifted, unit, unrolled

from worldgen import World
from worldgen.errors import InvalidArgumentValue
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.mesh.blocks import OPAQUE, block_mesh
from worldgen.terrain import Chunk, materials

SEED = 42
PRESET = "default@2"
COARSE = (2, 0, -1)
"""The LOD-1 chunk (x 128..192, y 0..64, z -64..0): land whose surface crosses its -x face."""
OPEN_AND_SOLID = (0, -1, 0)
"""A chunk with ground and air, and on each of its faces blocks beside the apron's blocks."""
N = 32
RAYS = 4000
TOLERANCE = 1e-4
"""Blocks a triangle hit may lie from where the ray enters a block: float rounding."""
FACE_OF = {(2, -1): "-x", (2, 1): "+x", (0, -1): "-y", (0, 1): "+y", (1, -1): "-z", (1, 1): "+z"}
"""Face names of the directions (array axis of [y, z, x], sign)."""


def world() -> World:
    return World(SEED, preset=PRESET)


def border_chunks() -> tuple[Chunk, list[Chunk]]:
    """The coarse chunk and the four fine chunks beside its -x face."""
    w = world()
    cx, cy, cz = COARSE
    fine = [w.chunk(2 * cx - 1, 2 * cy + dy, 2 * cz + dz) for dy in (0, 1) for dz in (0, 1)]
    return w.chunk(cx, cy, cz, lod=1), fine


def truth(coarse: Chunk, fine: list[Chunk]) -> tuple[npt.NDArray[np.bool_], npt.NDArray]:
    """Solid blocks of the region the five chunks cover, (64, 64, 96) bool [y, z, x], each
    side its own level's voxels (a coarse voxel is 2 x 2 x 2 blocks), and the region's low
    corner (x, y, z)."""
    low = np.array([coarse.origin[0] - N, coarse.origin[1], coarse.origin[2]])
    solid = np.zeros((2 * N, 2 * N, 3 * N), np.bool_)
    blocks = np.repeat(np.repeat(np.repeat(coarse.materials, 2, 0), 2, 1), 2, 2)
    solid[:, :, N:] = ~np.isin(blocks, (materials.AIR, materials.WATER))
    for chunk in fine:
        y, z = chunk.origin[1] - low[1], chunk.origin[2] - low[2]
        voxels = ~np.isin(chunk.materials, (materials.AIR, materials.WATER))
        solid[y : y + N, z : z + N, :N] = voxels
    return solid, low


def triangles(glb: bytes) -> npt.NDArray[np.float64]:
    """(F, 3, 3) world-space corners of the GLB's ground triangles (water left out: rays see
    through it, as the truth does)."""
    scene = trimesh.load_scene(io.BytesIO(glb), file_type="glb")
    found = []
    for node in scene.graph.nodes_geometry:
        transform, name = scene.graph[node]
        geometry = scene.geometry[name]
        if geometry.visual.material.name == "water":
            continue
        corners = trimesh.transform_points(geometry.vertices, transform)[geometry.faces]
        found.append(corners)
    return np.concatenate(found)


def first_hits(
    origins: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], corners: npt.NDArray
) -> npt.NDArray[np.float64]:
    """(R,) the distance along each ray to its first triangle, either side (inf: none)."""
    a, b, c = corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]
    hits = np.full(len(origins), np.inf)
    for start in range(0, len(origins), 64):
        o = origins[start : start + 64, None, :]
        d = directions[start : start + 64, None, :]
        p = np.cross(d, c[None])
        det = np.einsum("rfi,fi->rf", p, b)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = o - a[None]
            u = np.einsum("rfi,rfi->rf", s, p) / det
            q = np.cross(s, b[None])
            v = np.einsum("rfi,rfi->rf", d, q) / det
            t = np.einsum("rfi,fi->rf", q, c) / det
        inside = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
        hits[start : start + 64] = np.where(inside, t, np.inf).min(axis=1)
    return hits


def entries(
    solid: npt.NDArray[np.bool_],
    low: npt.NDArray,
    origins: npt.NDArray[np.float64],
    directions: npt.NDArray[np.float64],
) -> npt.NDArray[np.float64]:
    """(R,) the distance at which each ray enters a solid block of the region (inf: it leaves
    the region first), exactly: the ray is cut where it crosses a block plane, and the block
    of each piece is looked up at the piece's middle."""
    shape = np.array(solid.shape)[[2, 0, 1]]  # x, y, z
    planes = np.arange(shape.max() + 1, dtype=np.float64)
    with np.errstate(divide="ignore"):
        cuts = (low[None, :, None] + planes[None, None, :] - origins[:, :, None]) / directions[
            :, :, None
        ]
    cuts = np.where(cuts > 0, cuts, np.inf).reshape(len(origins), -1)
    cuts = np.sort(np.concatenate([np.zeros((len(origins), 1)), cuts], axis=1), axis=1)
    middles = (cuts[:, :-1] + cuts[:, 1:]) / 2
    finite = np.isfinite(middles)
    points = origins[:, None, :] + np.where(finite, middles, 0)[..., None] * directions[:, None]
    cells = np.floor(points - low).astype(np.int64)
    inside = finite & ((cells >= 0) & (cells < shape)).all(axis=2)
    x, y, z = np.where(inside, cells.transpose(2, 0, 1), 0)
    entering = solid[y, z, x] & inside  # the region is a box: a ray leaves it once
    first = entering.argmax(axis=1)
    return np.where(entering.any(axis=1), cuts[np.arange(len(origins)), first], np.inf)


def rays(solid: npt.NDArray[np.bool_], low: npt.NDArray) -> tuple[npt.NDArray, npt.NDArray]:
    """:data:`RAYS` rays from the air toward the border plane, each aimed at a point of it:
    half at blocks where the two levels differ (where a gap could be), half anywhere; half
    from above (down and across), half from the side (across, slightly up or down); each
    starts 0.5 to 8 blocks before its target, in the air."""
    rng = np.random.default_rng(SEED)
    differ = np.argwhere(solid[:, :, N - 1] != solid[:, :, N])  # (y, z) of the plane's cells
    origins: list[npt.NDArray[np.float64]] = []
    directions: list[npt.NDArray[np.float64]] = []
    while len(origins) < RAYS:
        if len(origins) % 4 < 2:
            cell = differ[rng.integers(len(differ))] + rng.uniform(0, 1, 2)
        else:
            cell = rng.uniform(0, 2 * N, 2)
        target = np.array([low[0] + N, low[1] + cell[0], low[2] + cell[1]])
        side = rng.choice((-1.0, 1.0))  # the side the ray comes from
        down = rng.uniform(-1, -0.3) if len(origins) % 2 == 0 else rng.uniform(-0.3, 0.3)
        direction = np.array([-side * rng.uniform(0.3, 1), down, rng.uniform(-0.5, 0.5)])
        direction /= np.linalg.norm(direction)
        start = target - rng.uniform(0.5, 8) * direction
        x, y, z = np.floor(start - low).astype(int)
        if not (0 <= y < 2 * N and 0 <= z < 2 * N) or solid[y, z, x]:
            continue
        origins.append(start)
        directions.append(direction)
    return np.array(origins), np.array(directions)


def gaps(skirts: bool) -> tuple[int, int]:
    """Rays that pass a block's face without meeting a triangle, and rays that enter a
    block, through the plain GLBs of the five chunks."""
    coarse, fine = border_chunks()
    glb = get_format("glb")
    w = world()

    def encoded(chunk: Chunk, faces: tuple[str, ...]) -> bytes:
        return encode_chunk(
            w, chunk, glb, mesh="blocks", textures="embedded", faces=faces if skirts else ()
        ).data

    corners = np.concatenate(
        [triangles(encoded(coarse, ("-x",)))] + [triangles(encoded(c, ("+x",))) for c in fine]
    )
    solid, low = truth(coarse, fine)
    origins, directions = rays(solid, low)
    entry = entries(solid, low, origins, directions)
    hit = first_hits(origins, directions, corners)
    entering = np.isfinite(entry)
    missed = entering & (hit > entry + TOLERANCE)
    assert (hit[entering] > entry[entering] - TOLERANCE).all(), "a face in the air"
    return int(missed.sum()), int(entering.sum())


def test_the_levels_differ_on_both_sides_of_the_border() -> None:
    # Each side's blocks stand out of the other's somewhere on the border plane: a gap of
    # either kind (a fine step over coarse ground, a coarse step over fine) can show there.
    solid, _ = truth(*border_chunks())
    fine_side, coarse_side = solid[:, :, N - 1], solid[:, :, N]
    assert (fine_side & ~coarse_side).sum() > 20
    assert (coarse_side & ~fine_side).sum() > 20


def test_rays_across_the_border_meet_the_skirts() -> None:
    missed, entering = gaps(skirts=True)
    assert entering > RAYS // 4
    assert missed == 0, (missed, entering)


def test_without_skirts_rays_pass_through_gaps() -> None:
    missed, entering = gaps(skirts=False)
    assert missed > RAYS // 100, (missed, entering)


@pytest.mark.parametrize("face", list(FACE_OF.values()))
def test_a_skirt_is_every_border_face_the_apron_hid(face: str) -> None:
    # The naive faces, and on the skirted face's border layer a face of every solid voxel
    # whose apron neighbour is solid, of its material, open AO; nothing else.
    halo = world().chunk(*OPEN_AND_SOLID).materials_halo
    kinds, face_materials, corner_ao = naive_faces(halo)
    counts, got_kinds, got_materials, got_ao = unrolled(block_mesh(halo, 1, (face,)), N)
    solid = (halo != materials.AIR) & (halo != materials.WATER)
    for axis, sign in DIRECTIONS:
        expected = kinds[axis, sign].copy()
        ao = corner_ao[axis, sign].copy()
        if FACE_OF[axis, sign] == face:
            layer = [slice(None)] * 3
            layer[axis] = slice(0, 1) if sign < 0 else slice(N - 1, N)
            hidden = np.zeros_like(expected, np.bool_)
            hidden[tuple(layer)] = True
            hidden &= shifted(solid, (0, 0, 0)) & shifted(solid, unit(axis, sign))
            assert hidden.sum() > 0
            expected[hidden] = OPAQUE
            ao[:, hidden] = 3
        has_face = expected >= 0
        np.testing.assert_array_equal(counts[axis, sign], has_face.astype(np.int64))
        np.testing.assert_array_equal(got_kinds[axis, sign], expected)
        np.testing.assert_array_equal(
            got_materials[axis, sign][has_face], face_materials[axis, sign][has_face]
        )
        np.testing.assert_array_equal(got_ao[axis, sign][:, has_face], ao[:, has_face])
    assert_outward(block_mesh(halo, 1, (face,)))


def test_skirts_name_faces() -> None:
    halo = np.ones((5, 5, 5), np.uint8)
    with pytest.raises(InvalidArgumentValue, match="faces"):
        block_mesh(halo, 1, ("+x", "-x"))
    with pytest.raises(InvalidArgumentValue, match="faces"):
        block_mesh(halo, 1, ("x",))
    assert block_mesh(halo, 1).quad_count == 0
    assert block_mesh(halo, 1, ("-x", "+x", "-y", "+y", "-z", "+z")).quad_count == 6
