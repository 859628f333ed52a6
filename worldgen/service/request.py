"""Request types and their validation: what a client asks for, checked and keyed without I/O.

``prepare_chunk`` and ``prepare_map`` turn a request into a prepared one (its world, format,
key and ETag) or raise a library error naming the parameter. Both are pure and cached, so a hot
chunk's revalidation costs a dictionary lookup.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Mapping

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.formats import compression
from worldgen.formats.chunk import (
    Format,
    check_faces_option,
    check_options,
    default_faces,
    get_format,
)
from worldgen.noise import check_seed
from worldgen.service.keys import ChunkKey, OptionValue, chunk_key, map_key
from worldgen.store.tiered import Answer
from worldgen.terrain import World, topdown
from worldgen.terrain.config import WorldConfig
from worldgen.terrain.lod import NO_FACES

PREPARED_CACHE_SIZE = 16384
"""Validated requests (with key and ETag) kept: the chunks a busy server's players revisit."""
DEFAULT_PRESET = "default"
"""The preset of a request that names none, as a request with a custom config must."""
WORLD_CACHE_SIZE = 256
"""Worlds (seed, preset) kept built; building one costs a config digest and packing (~0.1 ms).
A prepared request holds no world of its own (it looks its world up here), so this bounds the
worlds alive however many prepared requests are cached."""


@dataclasses.dataclass(frozen=True)
class ChunkRequest:
    """What a client asks for: one chunk of one world in one format.

    ``encoding`` is a content coding of :mod:`worldgen.formats.compression` (``identity``, ``gzip``,
    and ``br``/``zstd`` when installed); bodies are stored already encoded. ``lod`` is the
    chunk's level of detail (0 to ``worldgen.terrain.MAX_LOD``): (cx, cy, cz) count chunks of
    that level, ``N * 2**lod`` blocks on a side. ``config`` is a custom world's config (``POST
    /v1/worlds``) in place of ``preset``, which then stays ``default``. ``faces`` (a GLB
    only) are the faces whose neighbour is of another level, names of
    ``worldgen.terrain.lod.FACES`` in that order: a smooth LOD GLB carries their transition
    parts and morph targets (None, or all six: every face), a block GLB their skirts (None,
    or none: no skirts).
    ``instancing`` (a GLB with trees) is how they are drawn: ``nodes`` or ``gpu``
    (``worldgen.formats.gltf.INSTANCINGS``). ``mesh`` (a GLB) is ``smooth`` (marching cubes)
    or ``blocks`` (the voxels as cubes; ``worldgen.formats.chunk.MESHES``); ``textures`` (a
    block GLB) ``referenced`` or ``embedded`` (``worldgen.formats.block_glb.TEXTURES``).
    """

    seed: int
    cx: int
    cy: int
    cz: int
    fmt: str = "glb"
    preset: str = "default"
    quantize: bool = False
    encoding: str = compression.IDENTITY
    compression: str = "none"  # glb only: "meshopt" for EXT_meshopt_compression
    lod: int = 0
    config: WorldConfig | None = None
    faces: tuple[str, ...] | None = None
    instancing: str = "nodes"
    mesh: str = "smooth"
    textures: str = "referenced"


@dataclasses.dataclass(frozen=True)
class MapRequest:
    """A top-down picture of a world (``worldgen.terrain.topdown.render_map``), centred on
    block (x, z); ``config`` in place of ``preset`` as for chunks."""

    seed: int
    x: int
    z: int
    size: int
    scale: int = 1
    preset: str = "default"
    config: WorldConfig | None = None


@dataclasses.dataclass(frozen=True)
class PreparedMap:
    """A validated map request with its world and key."""

    request: MapRequest
    world: World
    key: ChunkKey

    @property
    def etag(self) -> str:
        """The map's strong ETag."""
        return self.key.etag


@dataclasses.dataclass(frozen=True)
class PreparedRequest:
    """A validated request with its format, key and ETag; made without any I/O."""

    request: ChunkRequest
    format: Format
    coords: tuple[int, int, int]
    key: ChunkKey

    @property
    def world(self) -> World:
        """The request's world, from the world cache (rebuilt if it was evicted): not held
        here, so the prepared cache cannot keep more than ``WORLD_CACHE_SIZE`` worlds alive."""
        return world_of(self.request.seed, self.request.preset, self.request.config)

    @property
    def etag(self) -> str:
        """The strong ETag of the body (the hash of its key)."""
        return self.key.etag


@dataclasses.dataclass(frozen=True)
class ChunkResult:
    """The body and what the service reports about it.

    cache : which tier answered (``memory``, ``disk``, ``redis``) or ``miss`` (generated).
    timings : milliseconds of ``generate``, ``mesh``, ``encode`` and ``compress`` on a miss
        this request waited for; empty on a hit.
    """

    data: bytes
    content_type: str
    etag: str
    encoding: str
    cache: Answer
    generation_ms: float
    timings: Mapping[str, float] = dataclasses.field(default_factory=dict)


def prepare_map(request: MapRequest) -> PreparedMap:
    """Validate a map request (``worldgen.terrain.topdown.check_map_args``) and compute its key."""
    # Types first: the world cache would take 1.0 or True for the seed 1.
    seed, preset = check_seed(request.seed), _check_preset_name(request.preset)
    world = world_of(seed, preset, request.config)
    x, z, size, scale = topdown.check_map_args(request.x, request.z, request.size, request.scale)
    key = map_key(config_digest=world.digest, seed=world.seed, x=x, z=z, size=size, scale=scale)
    return PreparedMap(request=request, world=world, key=key)


def prepare_chunk(request: ChunkRequest) -> PreparedRequest:
    """Validate ``request`` and compute its key and ETag, without touching any store.

    Raises library errors naming the parameter: ``UnknownFormat``, ``UnknownPreset``,
    ``ChunkOutOfBounds``, ``InvalidArgumentType`` or ``InvalidArgumentValue``. Results
    are cached (a request is a frozen value).
    """
    _check_field_types(request)
    return _prepare(request)


def _check_preset_name(preset: object) -> str:
    if not isinstance(preset, str):
        raise InvalidArgumentType(f"preset must be a string, got {preset!r}", parameter="preset")
    return preset


def _check_field_types(request: ChunkRequest) -> None:
    """Reject wrongly typed fields before the cache: ``1.0 == 1 == True`` would otherwise
    find the entry of a valid request."""
    for name in ("seed", "cx", "cy", "cz", "lod"):
        value = getattr(request, name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise InvalidArgumentType(
                f"{name} must be an int, got {type(value).__name__} {value!r}", parameter=name
            )
    for name, kind in (
        ("fmt", str),
        ("preset", str),
        ("encoding", str),
        ("quantize", bool),
        ("compression", str),
        ("instancing", str),
        ("mesh", str),
        ("textures", str),
    ):
        if not isinstance(getattr(request, name), kind):
            parameter = "format" if name == "fmt" else name
            raise InvalidArgumentType(
                f"{parameter} must be a {kind.__name__}, got {getattr(request, name)!r}",
                parameter=parameter,
            )
    if request.faces is not None and not isinstance(request.faces, tuple):
        raise InvalidArgumentType(
            f"faces must be a tuple of face names or None, got {request.faces!r}",
            parameter="faces",
        )


@functools.lru_cache(maxsize=PREPARED_CACHE_SIZE)
def _prepare(request: ChunkRequest) -> PreparedRequest:
    fmt = get_format(request.fmt)
    world = world_of(request.seed, request.preset, request.config)
    coords = world.check_chunk(request.cx, request.cy, request.cz, lod=request.lod)
    options: dict[str, OptionValue] = dict(
        check_options(
            fmt,
            request.quantize,
            request.compression,
            request.instancing,
            request.mesh,
            request.textures,
        )
    )
    faces = _check_faces(request, fmt)
    if faces is not None:
        options["faces"] = "".join(faces) or NO_FACES
    if request.encoding != compression.IDENTITY:
        if request.encoding not in compression.available_encodings():
            raise InvalidArgumentValue(
                f"unknown content encoding {request.encoding!r}", parameter="encoding"
            )
        options["encoding"] = request.encoding
    key = chunk_key(
        config_digest=world.digest,
        seed=world.seed,
        chunk_size=world.chunk_size,
        coords=coords,
        fmt=fmt.name,
        options=options,
        lod=request.lod,
    )
    return PreparedRequest(request=request, format=fmt, coords=coords, key=key)


def _check_faces(request: ChunkRequest, fmt: Format) -> tuple[str, ...] | None:
    """The request's faces (``worldgen.formats.chunk.check_faces_option``), None for the
    mesh's default (``default_faces``: all six transition parts, no skirts)."""
    if request.faces is None:
        return None
    faces = check_faces_option(fmt.name, request.lod, request.faces, request.mesh)
    return None if faces == default_faces(request.mesh) else faces


@functools.lru_cache(maxsize=WORLD_CACHE_SIZE)
def cached_world(seed: int, preset: str) -> World:
    """``World(seed, preset)``, from the one world cache of the service layer: prepared
    requests of every kind look their world up here instead of holding it."""
    return World(seed, preset)


def world_of(seed: int, preset: str, config: WorldConfig | None) -> World:
    """The world of a request: its preset's (``cached_world``), or that of its custom
    ``config`` (``preset`` then left at ``default``; ``InvalidArgumentValue`` naming ``world``
    otherwise), cached alike."""
    if config is None:
        return cached_world(seed, preset)
    if not isinstance(config, WorldConfig):
        raise InvalidArgumentType(
            f"config must be a WorldConfig, got {type(config).__name__}", parameter="world"
        )
    if preset != DEFAULT_PRESET:
        raise InvalidArgumentValue(
            f"world and preset {preset!r}: give one of them", parameter="world"
        )
    return _custom_world(seed, config)


@functools.lru_cache(maxsize=WORLD_CACHE_SIZE)
def _custom_world(seed: int, config: WorldConfig) -> World:
    # A config hashes in ~3 us, and compares equal to an equal one: one world per config.
    return World.from_config(config, seed)
