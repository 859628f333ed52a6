"""Request dependencies: the app's state, and grouped, documented parameters."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from fastapi import Path, Query, Request

from app import urls
from app.settings import Settings
from worldgen.errors import InvalidArgumentValue
from worldgen.formats.chunk import check_faces_option, check_textures_option, default_faces
from worldgen.mesh.faces import FACES_PATTERN, faces_spelling, parse_faces
from worldgen.noise import SEED_MAX, SEED_MIN
from worldgen.service import ChunkService
from worldgen.terrain import presets, topdown
from worldgen.terrain.config import WORLD_XZ_LIMIT
from worldgen.terrain.lod import FACES, NO_FACES

SeedPath = Annotated[
    int,
    Path(
        ge=SEED_MIN,
        le=SEED_MAX,
        description="World seed: a signed 64-bit integer.",
        examples=[42],
    ),
]


def _chunk_bounds() -> dict[str, tuple[int, int]]:
    """The widest inclusive range of each chunk coordinate over the presets.

    x and z are bounded by the world (|block| < 2^25) for the chunk size, y by each preset's
    range: a cy inside this range may still lie outside the requested preset's world (the
    library says so, naming the preset's own bound).
    """
    configs = [presets.get(name) for name in presets.names()]
    xz = max(WORLD_XZ_LIMIT // config.chunk_size for config in configs)
    low = min(config.min_y // config.chunk_size for config in configs)
    high = max(config.max_y // config.chunk_size for config in configs) - 1
    return {"cx": (-xz, xz - 1), "cy": (low, high), "cz": (-xz, xz - 1)}


CHUNK_BOUNDS = _chunk_bounds()
"""Inclusive (low, high) of cx, cy and cz over every preset, as the contract declares them."""


def _coordinate(name: str, description: str) -> Any:
    # The bounds are declared, not enforced by FastAPI: the library checks them, with a
    # problem that names the bound (and the preset's own y range for cy).
    low, high = CHUNK_BOUNDS[name]
    return Path(
        description=f"{description} ({low}..{high}).",
        examples=[0],
        json_schema_extra={"minimum": low, "maximum": high},
    )


CxPath = Annotated[int, _coordinate("cx", "Chunk x: chunk cx owns blocks [cx*32, cx*32 + 32)")]
CyPath = Annotated[
    int, _coordinate("cy", "Chunk y, within the preset's y range (see /v1/info); widest range")
]
CzPath = Annotated[int, _coordinate("cz", "Chunk z: chunk cz owns blocks [cz*32, cz*32 + 32)")]
_AT_LEVEL = "; at level lod the world's range is level 0's divided by 2^lod; level 0's"
LodCxPath = Annotated[
    int, _coordinate("cx", "Chunk x: owns blocks [cx*32*2^lod, (cx + 1)*32*2^lod)" + _AT_LEVEL)
]
LodCyPath = Annotated[
    int, _coordinate("cy", "Chunk y, within the preset's y range at the level" + _AT_LEVEL)
]
LodCzPath = Annotated[
    int, _coordinate("cz", "Chunk z: owns blocks [cz*32*2^lod, (cz + 1)*32*2^lod)" + _AT_LEVEL)
]


# Dependencies are coroutines: FastAPI runs plain functions (and classes) in a thread pool,
# two thread hops that cost more than the rest of a cache hit.


async def get_settings(request: Request) -> Settings:
    """The settings the app was created with."""
    settings: Settings = request.app.state.settings
    return settings


async def get_service(request: Request) -> ChunkService:
    """The chunk service facade of this process."""
    service: ChunkService = request.app.state.service
    return service


@dataclasses.dataclass(frozen=True)
class ChunkOptions:
    """The format options of a chunk URL, as its query spells them (None: not given)."""

    quantize: str | None = None
    compression: str | None = None
    instancing: str | None = None
    faces: str | None = None
    mesh: str | None = None
    textures: str | None = None

    def checked(self, fmt: str, lod: int) -> CheckedOptions:
        """The options of a chunk of format ``fmt`` at level ``lod``: ``InvalidArgumentValue``
        for one that does not apply (a GLB option on another format, ``faces`` on a smooth
        mesh at level 0, ``instancing`` above level 0, where the chunk has no trees, or on a
        block mesh, whose trees are blocks, ``textures`` on a smooth mesh)."""
        glb = fmt == "glb"
        for name in ("quantize", "compression", "instancing", "mesh", "textures"):
            if getattr(self, name) is not None and not glb:
                raise InvalidArgumentValue(
                    f"{name} is an option of glb chunks, not of {fmt}", parameter=name
                )
        if self.instancing is not None and lod > 0:
            raise InvalidArgumentValue(
                "instancing draws a chunk's trees, which only level 0 has", parameter="instancing"
            )
        mesh = self.mesh or "smooth"
        if self.instancing is not None and mesh == "blocks":
            raise InvalidArgumentValue(
                "a block mesh draws trees as blocks: instancing applies to smooth meshes only",
                parameter="instancing",
            )
        textures = check_textures_option(mesh, self.textures or "referenced")
        faces = None
        if self.faces is not None:
            faces = check_faces_option(fmt, lod, parse_faces(self.faces), mesh)
        compression = self.compression or "none"
        return CheckedOptions(
            quantize=self.quantize == "true" or compression == "meshopt",
            compression=compression,
            instancing=self.instancing or "nodes",
            faces=faces,
            mesh=mesh,
            textures=textures,
        )


@dataclasses.dataclass(frozen=True)
class CheckedOptions:
    """A chunk's options, applicable to its format and level (``ChunkOptions.checked``)."""

    quantize: bool = False
    compression: str = "none"
    instancing: str = "nodes"
    faces: tuple[str, ...] | None = None
    mesh: str = "smooth"
    textures: str = "referenced"

    def query(self) -> str:
        """The canonical query string (no ``?``): defaults left out, ``quantize`` too under
        meshopt (which implies it), in the templates' order (``app.urls``)."""
        meshopt = self.compression == "meshopt"
        faces = None if self.faces in (None, default_faces(self.mesh)) else self.faces
        values = {
            "compression": "meshopt" if meshopt else None,
            "faces": None if faces is None else faces_spelling(faces),
            "instancing": "gpu" if self.instancing == "gpu" else None,
            "mesh": "blocks" if self.mesh == "blocks" else None,
            "quantize": "true" if self.quantize and not meshopt else None,
            "textures": "embedded" if self.textures == "embedded" else None,
        }
        return urls.expand(
            "{?compression,faces,instancing,mesh,quantize,textures}", values
        ).removeprefix("?")


QuantizeQuery = Annotated[
    Literal["true"] | None,
    Query(
        description="glb only: `true` writes KHR_mesh_quantization (integer positions, int8 "
        "normals). Left out: float positions. Only the canonical spelling is taken (a URL "
        "names its bytes once)."
    ),
]
CompressionQuery = Annotated[
    Literal["meshopt"] | None,
    Query(
        description="glb only: `meshopt` writes EXT_meshopt_compression (required) over "
        "KHR_mesh_quantization (implied, so `quantize` is left out with it): about a quarter of "
        "the quantized bytes; clients need a meshopt decoder (three.js: "
        "GLTFLoader.setMeshoptDecoder). Left out: none."
    ),
]
InstancingQuery = Annotated[
    Literal["gpu"] | None,
    Query(
        description="glb of level 0 only, for worlds with trees: `gpu` draws each kind of tree "
        "once with EXT_mesh_gpu_instancing (required: engines without it refuse the file). Left "
        "out (`nodes`): one node per tree sharing its kind's mesh, plain glTF that every engine "
        "loads."
    ),
]
MeshQuery = Annotated[
    Literal["blocks"] | None,
    Query(
        description="glb only: `blocks` meshes the chunk's voxels as cubes for block games: "
        "exposed faces only (culled against the neighbours' voxels, so chunks join without "
        "hidden or missing faces), greedily merged per material, with per-vertex ambient "
        "occlusion levels in `_AO` (unsigned byte, 0 most occluded to 3 open), `TEXCOORD_0` in "
        "blocks (a texture repeats once a block: wrap REPEAT), no NORMAL (faces are flat and "
        "axis-aligned: a client's flat normals are exact), one primitive per material and "
        "water last, transparent. Trees are blocks, so no "
        "`instancing`; at lod >= 1 cubes of 2^lod blocks, no transition parts: `faces` names "
        "the faces that get skirts. "
        "Left out (`smooth`): the marching-cubes surface."
    ),
]
TexturesQuery = Annotated[
    Literal["embedded"] | None,
    Query(
        description="glb with `mesh=blocks` only: `embedded` puts each material's texture PNG "
        "into the GLB's binary chunk, a file that needs nothing else. Left out (`referenced`): "
        "each glTF image is a URI relative to the chunk's URL, `../` up to `/v1/g/{generator}/` "
        "and then `textures/{name}.png` (the texture route), so a loader given the chunk's URL "
        "fetches them (cached once for every chunk). glTF material names are the palette's "
        "(`stone`), or `<material>_top`, `_side`, `_bottom` where a material's faces differ "
        "(grass): a client with its own textures picks them by that name."
    ),
]
FacesQuery = Annotated[
    str | None,
    Query(
        description="glb only: faces of the chunk, comma-separated in the order "
        f"`{','.join(FACES)}`, or `{NO_FACES}`. A smooth GLB (lod >= 1) carries their "
        "transition parts and morph targets, left out all six: a client that knows its rings "
        "asks for the faces whose neighbour is one level finer (`none` for most chunks: about "
        "a third of the bytes, and less work). A block GLB (`mesh=blocks`, any lod) closes "
        "them with skirts, left out none: a client asks for the faces whose neighbour is of "
        "another level, finer or coarser, so no gap shows between rings. Each list is a body "
        "and an ETag of its own. `+` is `%2B` in a query.",
        examples=["-x,%2Bz"],
        max_length=len(",".join(FACES)),
        json_schema_extra={"pattern": FACES_PATTERN},
    ),
]


async def chunk_options(
    quantize: QuantizeQuery = None,
    compression: CompressionQuery = None,
    instancing: InstancingQuery = None,
    faces: FacesQuery = None,
    mesh: MeshQuery = None,
    textures: TexturesQuery = None,
) -> ChunkOptions:
    """The chunk endpoints' query parameters, grouped (checked against the format and level
    by ``ChunkOptions.checked``)."""
    return ChunkOptions(quantize, compression, instancing, faces, mesh, textures)


MAP_DEFAULTS = {"scale": 1, "size": 256, "x": 0, "z": 0}
"""The map's options when left out (left out of its canonical URL when so)."""


@dataclasses.dataclass(frozen=True)
class MapQuery:
    """Query parameters of the map picture."""

    x: int
    z: int
    size: int
    scale: int

    def canonical(self) -> str:
        """The canonical query (no ``?``): defaults left out, names in the template's order."""
        values = {name: getattr(self, name) for name in MAP_DEFAULTS}
        values = {n: v if v != MAP_DEFAULTS[n] else None for n, v in values.items()}
        return urls.expand("{?scale,size,x,z}", values).removeprefix("?")


MAP_MAX_SCALE = topdown.MAX_EXTENT // topdown.MAX_SIZE
"""Most blocks per pixel over HTTP: every size up to ``MAX_SIZE`` at every scale up to this
spans at most ``MAX_EXTENT`` blocks, so size and scale are bounded independently and the
contract can say both bounds (``worldgen map`` also takes coarser scales for smaller maps)."""
_MAP_KERNEL_MARGIN = 2
"""Blocks beyond a map's extent that ``check_map_args`` keeps inside the world (the kernel
reads one block beyond each sampled one, for the steepness of the top)."""
MAP_MAX_CENTRE = WORLD_XZ_LIMIT - topdown.MAX_EXTENT - _MAP_KERNEL_MARGIN - topdown.MAX_EXTENT // 2
"""Largest |x|, |z| of a map's centre over HTTP: there every map of at most ``MAX_EXTENT``
blocks lies inside the world (``check_map_args``: half the extent, the extent again and the
kernel's margin), so the centre's bound does not depend on size and scale. The contract test
checks it against ``check_map_args`` at the largest extent."""


async def map_query(
    x: Annotated[
        int,
        Query(
            ge=-MAP_MAX_CENTRE,
            le=MAP_MAX_CENTRE,
            description=f"Block x of the centre, |x| <= {MAP_MAX_CENTRE}.",
            examples=[0],
        ),
    ] = 0,
    z: Annotated[
        int,
        Query(
            ge=-MAP_MAX_CENTRE,
            le=MAP_MAX_CENTRE,
            description=f"Block z of the centre, |z| <= {MAP_MAX_CENTRE}.",
            examples=[0],
        ),
    ] = 0,
    size: Annotated[
        int,
        Query(
            ge=1,
            le=topdown.MAX_SIZE,
            description=f"Pixels per side, 1..{topdown.MAX_SIZE}.",
            examples=[256],
        ),
    ] = 256,
    scale: Annotated[
        int,
        Query(
            ge=1,
            le=MAP_MAX_SCALE,
            description=f"Blocks per pixel, 1..{MAP_MAX_SCALE}.",
            examples=[1],
        ),
    ] = 1,
) -> MapQuery:
    """The map's query parameters (within the limits of ``worldgen map``), grouped."""
    return MapQuery(x, z, size, scale)
