"""The default texture set of block meshes: a 16 x 16 px procedural texture per material face.

Each texture is drawn from its palette colour (:mod:`worldgen.terrain.materials`) with the
grain of a block game: per-pixel and per-clump brightness jitter, pebbles, speckles of ore,
bark stripes, growth rings, a grass fringe. Pixels come from an integer hash of (texture,
x, y) only (:func:`_hash`, 64-bit wrap-around), never from an RNG, so the same generator
version draws the same pixels, and :mod:`worldgen.formats.png` writes the same bytes.

Faces. Most materials look alike on every face: one texture, named as the material. Those
of :data:`SPLIT_FACES` have three glTF materials, one per face kind (``<name>_top``,
``<name>_side``, ``<name>_bottom``: faces whose normal is +y, horizontal, -y), each with
its texture (the bottom of grass is dirt, the ends of a log its rings)::

    material      top                side               bottom
    grass         grass_top          grass_side         dirt
    wood          wood_top           wood_side          wood_top
    stone         stone              stone              stone

Textures are sRGB RGBA, opaque (water's transparency is its material's alpha factor), row
0 at the top; a block face shows the whole image once, its top up on side faces (see
:mod:`worldgen.formats.block_glb`), and neighbouring blocks repeat it (wrap REPEAT,
nearest filtering: :data:`SAMPLER`).
"""

from __future__ import annotations

import functools
import hashlib

import numpy as np
import numpy.typing as npt

from worldgen.errors import UnknownTexture
from worldgen.formats import png
from worldgen.terrain import materials

SIZE = 16
"""Pixels per side: a block game's classic texel density, one texel 1/16 of a block."""
FACE_KINDS = ("top", "side", "bottom")
"""Face kinds of a split material, in the order of its parts in a GLB."""
SAMPLER = {"magFilter": 9728, "minFilter": 9986, "wrapS": 10497, "wrapT": 10497}
"""The glTF sampler of every texture: NEAREST magnification (crisp texels, as block games
draw them), NEAREST_MIPMAP_LINEAR minification (no shimmer far away), REPEAT both ways."""

GRASS_FRINGE = (2, 5)
"""Rows (from the top) the grass of a grass side reaches down, least and most per column."""
BARK_CLUMP = 2  # bark stripes are two texels wide
CLUMP = 2  # a clump of grain is 2 x 2 texels
PEBBLE = 4  # gravel's stones are about 4 x 4 texels
RING_SPACING = 1.6  # texels between a log end's growth rings

_GRAIN = {  # brightness jitter (fraction of the colour, +-) of each material's plain texture
    "stone": 0.14,
    "dirt": 0.22,
    "sand": 0.07,
    "snow": 0.04,
    "water": 0.08,
    "bedrock": 0.55,
    "red_sand": 0.09,
    "mud": 0.16,
    "deepslate": 0.16,
    "grass_top": 0.2,
    "dry_grass_top": 0.18,
    "jungle_grass_top": 0.22,
    "podzol_top": 0.26,
    "leaves": 0.35,
    "conifer_leaves": 0.3,
    "palm_leaves": 0.3,
}
_ORES = {
    "coal_ore": materials.COAL_ORE,
    "iron_ore": materials.IRON_ORE,
    "copper_ore": materials.COPPER_ORE,
    "gold_ore": materials.GOLD_ORE,
}
ORE_SHARE = 0.3
"""About this share of an ore texture's texels show the ore, the rest its host stone."""
LEAF_HOLES = 0.18
"""Share of a leaves texture's texels that are dark gaps between leaves."""

SPLIT_FACES: dict[int, tuple[str, str, str]] = {
    materials.GRASS: ("grass_top", "grass_side", "dirt"),
    materials.DRY_GRASS: ("dry_grass_top", "dry_grass_side", "dirt"),
    materials.JUNGLE_GRASS: ("jungle_grass_top", "jungle_grass_side", "dirt"),
    materials.PODZOL: ("podzol_top", "podzol_side", "dirt"),
    materials.WOOD: ("wood_top", "wood_side", "wood_top"),
    materials.CONIFER_WOOD: ("conifer_wood_top", "conifer_wood_side", "conifer_wood_top"),
    materials.CACTUS: ("cactus_top", "cactus_side", "cactus_top"),
}
"""The textures of the top, side and bottom faces of materials whose faces differ."""

_HASH_MULTIPLIERS = (0x9E3779B97F4A7C15, 0xBF58476D1CE4E5B9, 0x94D049BB133111EB)
"""SplitMix64's golden-ratio increment and finaliser multipliers."""


def face_textures(material_id: int) -> tuple[str, str, str]:
    """The texture names of a material's top, side and bottom faces."""
    name = materials.PALETTE[material_id].name
    return SPLIT_FACES.get(material_id, (name, name, name))


def texture_names() -> tuple[str, ...]:
    """Every texture of the set, in palette order (a split material's top, side)."""
    names: dict[str, None] = {}
    for entry in materials.PALETTE:
        if entry.id != materials.AIR:
            names.update(dict.fromkeys(face_textures(entry.id)))
    return tuple(names)


def texture_png(name: str) -> bytes:
    """The PNG bytes of texture ``name``; ``UnknownTexture`` (a LookupError) names them."""
    return _png(check_texture(name))


def check_texture(name: object) -> str:
    """``name`` if it is a texture of the set, else ``UnknownTexture``."""
    if not isinstance(name, str) or name not in texture_names():
        raise UnknownTexture(
            f"unknown texture {name!r}; textures are: {', '.join(texture_names())}",
            parameter="name",
        )
    return name


@functools.cache
def _png(name: str) -> bytes:
    return png.encode_rgba(texture_pixels(name))


def texture_pixels(name: str) -> npt.NDArray[np.uint8]:
    """(SIZE, SIZE, 4) uint8 sRGB RGBA of texture ``name`` (checked), row 0 at the top."""
    check_texture(name)
    rgb = _draw(name)
    pixels = np.full((SIZE, SIZE, 4), 255, dtype=np.uint8)
    pixels[..., :3] = np.clip(np.rint(rgb), 0, 255).astype(np.uint8)
    return pixels


def _draw(name: str) -> npt.NDArray[np.float64]:
    """(SIZE, SIZE, 3) float64 sRGB levels (0..255, unclipped) of texture ``name``."""
    tone = _tone(name)
    if name in _ORES:
        host = _grained(_color("stone"), 0.14, _tone("stone"))
        ore = _grained(_color(name), 0.12, tone)
        return np.where((_share(name, "ore") < ORE_SHARE)[..., None], ore, host)
    if name == "gravel":
        pebbles = _clumped(name, PEBBLE)
        return _color(name) * (1 + 0.35 * pebbles + 0.1 * tone)[..., None]
    if name in ("wood_side", "conifer_wood_side"):
        return _bark(name)
    if name in ("wood_top", "conifer_wood_top", "cactus_top"):
        return _rings(name)
    if name == "cactus_side":
        return _cactus_side(name)
    if name.endswith("_side"):  # a grass side: dirt below a fringe of the top's grass
        material = name.removesuffix("_side")
        fringe = GRASS_FRINGE[0] + np.floor(
            _unit(_hash(name, np.arange(SIZE), 0)) * (GRASS_FRINGE[1] - GRASS_FRINGE[0] + 1)
        )
        top = _grained(_color(material + "_top"), _GRAIN[material + "_top"], tone)
        dirt = _grained(_color("dirt"), _GRAIN["dirt"], _tone("dirt"))
        grassy = np.arange(SIZE)[:, None] < fringe[None, :]
        return np.where(grassy[..., None], top, dirt)
    color = _grained(_color(name), _GRAIN[name], tone)
    if name.endswith("leaves"):
        holes = _share(name, "holes") < LEAF_HOLES
        color = np.where(holes[..., None], color * 0.45, color)
    return color


def _color(name: str) -> npt.NDArray[np.float64]:
    """The palette colour (3,) of the material a texture is drawn from."""
    material = name.removesuffix("_top").removesuffix("_side")
    for entry in materials.PALETTE:
        if entry.name == material:
            return np.array(entry.color, dtype=np.float64)
    raise UnknownTexture(f"no palette colour for texture {name!r}", parameter="name")


def _grained(
    color: npt.NDArray[np.float64], amount: float, tone: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """(SIZE, SIZE, 3): ``color`` brightened or darkened by ``amount * tone`` per texel."""
    return color * (1 + amount * tone)[..., None]


def _tone(name: str, layer: str = "") -> npt.NDArray[np.float64]:
    """(SIZE, SIZE) grain in [-1, 1): 60 % per texel, 40 % per 2 x 2 clump; hashed from
    ``name`` and ``layer`` (a layer is an independent draw of the same texture)."""
    rows, columns = np.mgrid[0:SIZE, 0:SIZE]
    texel = _unit(_hash(name + layer, columns, rows))
    clump = _unit(_hash(name + layer + "/clump", columns // CLUMP, rows // CLUMP))
    return 2 * (0.6 * texel + 0.4 * clump) - 1


def _share(name: str, layer: str) -> npt.NDArray[np.float64]:
    """(SIZE, SIZE) in [0, 1): :func:`_tone` rescaled, to pick a share of the texels."""
    return (_tone(name, layer) + 1) / 2


def _clumped(name: str, cell: int) -> npt.NDArray[np.float64]:
    """(SIZE, SIZE) in [-1, 1): one value per ``cell`` x ``cell`` block of texels, the
    blocks of odd rows offset by half a cell (stones laid like bricks)."""
    rows, columns = np.mgrid[0:SIZE, 0:SIZE]
    shifted = (columns + (rows // cell % 2) * (cell // 2)) % SIZE
    return 2 * _unit(_hash(name + "/cell", shifted // cell, rows // cell)) - 1


def _bark(name: str) -> npt.NDArray[np.float64]:
    """Vertical stripes two texels wide, each its own shade, with grain along them."""
    columns = np.arange(SIZE)
    stripe = 2 * _unit(_hash(name + "/stripe", columns // BARK_CLUMP, 0)) - 1
    shade = 0.25 * stripe[None, :] + 0.12 * _tone(name)
    return _color(name) * (1 + shade)[..., None]


def _rings(name: str) -> npt.NDArray[np.float64]:
    """A log's (or cactus's) end: growth rings around the centre, the rim of the side's
    colour."""
    rows, columns = np.mgrid[0:SIZE, 0:SIZE]
    centre = (SIZE - 1) / 2
    radius = np.hypot(rows - centre, columns - centre)
    ring = np.where(np.floor(radius / RING_SPACING) % 2 == 0, 0.12, -0.12)
    inner = _color(name) * 1.35 * (1 + ring + 0.05 * _tone(name))[..., None]
    rim = _grained(_color(name), 0.15, _tone(name, "rim"))
    return np.where((radius > centre - 0.5)[..., None], rim, inner)


def _cactus_side(name: str) -> npt.NDArray[np.float64]:
    """Ribs: every fourth column lighter, light spines dotted along the grooves."""
    rows, columns = np.mgrid[0:SIZE, 0:SIZE]
    rib = np.where(columns % 4 == 1, 0.22, np.where(columns % 4 == 3, -0.15, 0.0))
    color = _color(name) * (1 + rib + 0.06 * _tone(name))[..., None]
    spines = (columns % 4 == 3) & (_unit(_hash(name + "/spine", columns, rows)) < 0.25)
    return np.where(spines[..., None], np.array([225.0, 225.0, 190.0]), color)


def _hash(name: str, x: npt.ArrayLike, y: npt.ArrayLike) -> npt.NDArray[np.uint64]:
    """uint64 SplitMix64 of (name, x, y): the name's BLAKE2b-64 times the golden-ratio
    increment plus ``x * SIZE + y``, finalised; wrapping modulo 2^64 (numpy's unsigned
    arithmetic on arrays, which never warns)."""
    seed = int.from_bytes(hashlib.blake2b(name.encode(), digest_size=8).digest(), "little")
    offset = np.uint64(seed * _HASH_MULTIPLIERS[0] % 2**64)
    state = np.asarray(x, dtype=np.uint64) * np.uint64(SIZE) + np.asarray(y, dtype=np.uint64)
    state = np.atleast_1d(state + offset)
    state = (state ^ (state >> np.uint64(30))) * np.uint64(_HASH_MULTIPLIERS[1])
    state = (state ^ (state >> np.uint64(27))) * np.uint64(_HASH_MULTIPLIERS[2])
    hashed: npt.NDArray[np.uint64] = state ^ (state >> np.uint64(31))
    return hashed


def _unit(hashed: npt.NDArray[np.uint64]) -> npt.NDArray[np.float64]:
    """The top 53 bits of ``hashed`` as floats in [0, 1)."""
    return (hashed >> np.uint64(11)).astype(np.float64) / float(2**53)
