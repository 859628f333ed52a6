"""The default texture set of block meshes: PNGs a reference decoder reads back pixel for pixel,
the same bytes for a generator version, a block game's grain in the palette's colours, and
the faces of block GLBs in the glTF materials of their face kind."""

from __future__ import annotations

import hashlib
import io
import zlib

import numpy as np
import pytest
from PIL import Image

from worldgen import World
from worldgen.errors import UnknownTexture
from worldgen.formats import block_textures, png
from worldgen.formats.block_glb import block_groups, chunk_block_mesh, texture_uri
from worldgen.formats.gltf import Part
from worldgen.terrain import materials
from worldgen.version import GENERATOR_VERSION

TEXTURES_DIGEST = ("6", "9d15748c1375924471aba13901bfbd15d7ac466872134b59c2942e82519ee65f")
"""(generator version, SHA-256 of every texture's PNG in name order): a change of the pixels
or of the PNG writer must bump GENERATOR_VERSION (the URLs name the bytes) and this."""
GRAIN_FLOOR = 3.0
"""Least standard deviation (sRGB levels, mean of the channels) of a texture: a flat colour has
0, the gentlest grain (snow, water) about 3.5."""
PALETTE_DISTANCE = 12.0
"""Most distance (Euclidean sRGB levels) of a plain texture's mean from its palette colour,
so that a block world and the map and smooth meshes agree on what colour the ground is."""


def decoded(data: bytes) -> np.ndarray:
    image = Image.open(io.BytesIO(data))
    image.load()
    assert (image.format, image.mode) == ("PNG", "RGBA")
    return np.asarray(image)


@pytest.mark.parametrize("shape", [(1, 1), (16, 16), (3, 70), (300, 250)])
def test_png_writer_round_trips_through_pillow(shape: tuple[int, int]) -> None:
    # 300 x 250 RGBA is 300,300 scanline bytes: five stored blocks.
    pixels = np.random.default_rng(7).integers(0, 256, (*shape, 4), dtype=np.uint8)
    assert np.array_equal(decoded(png.encode_rgba(pixels)), pixels)


def test_png_layout_is_the_documented_one() -> None:
    data = png.encode_rgba(np.zeros((16, 16, 4), np.uint8))
    assert len(data) == 1108
    assert data[33:51].hex(" ") == "00 00 04 1b 49 44 41 54 78 01 01 10 04 ef fb 00 00 00"
    assert data[-12:].hex(" ") == "00 00 00 00 49 45 4e 44 ae 42 60 82"
    assert zlib.decompress(data[41:-16]) == bytes(16 * 65)


@pytest.mark.parametrize(
    "pixels", [np.zeros((0, 4, 4), np.uint8), np.zeros((4, 4, 3), np.uint8), np.zeros((4, 4, 4))]
)
def test_png_writer_refuses_what_is_not_rgba_bytes(pixels: np.ndarray) -> None:
    with pytest.raises(ValueError, match="pixels"):
        png.encode_rgba(pixels)


def test_the_set_is_the_same_bytes_for_this_generator_version() -> None:
    names = block_textures.texture_names()
    digest = hashlib.sha256(b"".join(block_textures.texture_png(n) for n in names)).hexdigest()
    assert (GENERATOR_VERSION, digest) == TEXTURES_DIGEST


def test_every_material_but_air_has_a_texture_for_each_face() -> None:
    names = set(block_textures.texture_names())
    for entry in materials.PALETTE:
        if entry.id == materials.AIR:
            continue
        faces = block_textures.face_textures(entry.id)
        assert set(faces) <= names
        assert (faces[0] != faces[1]) == (entry.id in block_textures.SPLIT_FACES)


@pytest.mark.parametrize("name", block_textures.texture_names())
def test_a_texture_is_16_px_of_grain_and_reads_back(name: str) -> None:
    pixels = block_textures.texture_pixels(name)
    assert pixels.shape == (16, 16, 4)
    assert (pixels[..., 3] == 255).all()
    assert np.array_equal(decoded(block_textures.texture_png(name)), pixels)
    rgb = pixels[..., :3].reshape(-1, 3).astype(np.float64)
    assert rgb.std(axis=0).mean() > GRAIN_FLOOR, "not a flat colour"
    assert len(np.unique(rgb, axis=0)) >= 16


PALETTE_IDS = {entry.name: entry.id for entry in materials.PALETTE}
PLAIN = [n for n in block_textures.texture_names() if n in PALETTE_IDS and not n.endswith("_ore")]
"""Textures named as their material, but ores (host stone speckled with the ore's colour)."""


@pytest.mark.parametrize("name", PLAIN)
def test_a_plain_texture_is_its_palette_colour_on_average(name: str) -> None:
    mean = block_textures.texture_pixels(name)[..., :3].reshape(-1, 3).mean(axis=0)
    palette = materials.PALETTE[PALETTE_IDS[name]].color
    assert np.linalg.norm(mean - np.array(palette)) < PALETTE_DISTANCE


def test_a_grass_side_is_dirt_under_a_fringe_of_grass() -> None:
    side = block_textures.texture_pixels("grass_side")[..., :3].astype(np.int64)
    top = block_textures.texture_pixels("grass_top")[..., :3].reshape(-1, 3).mean(axis=0)
    dirt = block_textures.texture_pixels("dirt")[..., :3].reshape(-1, 3).mean(axis=0)
    low, high = block_textures.GRASS_FRINGE

    def nearer_grass(rows: np.ndarray) -> np.ndarray:
        return np.linalg.norm(rows - top, axis=-1) < np.linalg.norm(rows - dirt, axis=-1)

    assert nearer_grass(side[:low]).all()  # the top rows (image top is up) are grass
    assert not nearer_grass(side[high:]).any()  # below the fringe, dirt
    reach = nearer_grass(side).sum(axis=0)
    assert len(set(reach.tolist())) > 1, "a ragged fringe, not a straight line"


@pytest.mark.parametrize("name", ["", "grass", "Stone", "stone.png", "../dirt", 3])
def test_an_unknown_texture_is_refused_by_name(name: object) -> None:
    with pytest.raises(UnknownTexture, match="textures are: stone, dirt"):
        block_textures.check_texture(name)


def face_kind(normal_y: float) -> str:
    return "top" if normal_y > 0 else "bottom" if normal_y < 0 else "side"


def triangle_keys(positions: np.ndarray, triangles: np.ndarray) -> list[tuple]:
    """Each triangle as its corners in ascending order and the sign of its normal: alike in
    any vertex order (no two faces of a block mesh share a place and a direction)."""
    corners = positions[triangles]
    normals = np.sign(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]))
    return [
        (*sorted(map(tuple, c.tolist())), tuple(n.tolist()))
        for c, n in zip(corners, normals, strict=True)
    ]


def test_block_glb_parts_are_one_per_material_and_face_kind() -> None:
    # default@2 surface chunks with grass, dirt and trees (a log's ends are under its leaves).
    world = World(42, preset="default@2")
    seen: set[str] = set()
    for coords in [(3, 0, -7), (-2, 0, -2), (0, 0, -2), (2, 0, 0)]:
        chunk = world.chunk(*coords)
        blocks = chunk_block_mesh(chunk)
        (group,) = block_groups(blocks, "embedded")
        # the palette material of each triangle, from the mesher's quads
        quad_of = np.repeat(blocks.quad_materials, 2)
        keys = triangle_keys(blocks.mesh.positions, blocks.mesh.indices)
        assert len(set(keys)) == len(keys)
        material_of = dict(
            zip(
                keys,
                quad_of.tolist(),
                strict=True,
            )
        )
        mesh = group.mesh
        start = 0
        names = []
        for part in group.parts:
            assert isinstance(part, Part)
            assert part.material is not None
            triangles = mesh.indices[start : start + part.triangles]
            start += part.triangles
            ids = {material_of[key] for key in triangle_keys(mesh.positions, triangles)}
            assert len(ids) == 1
            (material_id,) = ids
            kinds = {face_kind(y) for y in mesh.normals[triangles[:, 0], 1]}
            name = materials.PALETTE[material_id].name
            faces = block_textures.face_textures(material_id)
            if material_id in block_textures.SPLIT_FACES:
                (kind,) = kinds
                assert part.material.name == f"{name}_{kind}"
                image = faces[block_textures.FACE_KINDS.index(kind)]
            else:
                assert part.material.name == name
                image = faces[0]
            texture = part.material.texture
            assert texture is not None
            assert texture.png == block_textures.texture_png(image)
            names.append(part.material.name)
        assert len(names) == len(set(names))
        seen.update(names)
    assert {"grass_top", "grass_side", "dirt", "stone", "wood_side"} <= seen


@pytest.mark.parametrize(("lod", "ups"), [(0, 6), (2, 8)])
def test_referenced_textures_climb_to_the_generators_prefix(lod: int, ups: int) -> None:
    assert texture_uri("grass_top", lod) == "../" * ups + "textures/grass_top.png"
