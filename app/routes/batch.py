"""``POST /v1/g/{generator}/worlds/{world}/{seed}/batch``: many chunks of one world, streamed in
frames as they complete; and ``POST /v1/worlds/{seed}/batch`` with the world in the body
(``preset`` or ``world``), the spelling of earlier versions.

Memory stays bounded whatever the client's pace:

- **A window of work**: at most ``window`` chunks of one batch are being fetched, or fetched and
  waiting to be sent. A new chunk is started only after a frame has gone to the socket, and
  sending waits while the client does not read (uvicorn's flow control), so a client that reads
  slowly slows its own batch down instead of making the server hold the whole batch.
- **A cap on batches**: one process streams at most ``batch_max_concurrent`` batches at once;
  beyond that a batch is refused with 503 and ``Retry-After`` before anything is generated.
- **Its own lane**: a batch's chunks wait in line on the service's background lane
  (``ChunkService.fetch(..., bulk=True)``), whose threads yield the cores to the chunk lane's,
  so batches neither fail chunk by chunk when the service is busy nor take the room of plain
  chunk requests.
- **A bound on stalled readers**: a frame that cannot be sent within
  ``batch_send_timeout_seconds`` (the client stopped reading, its socket buffers are full) ends
  the stream and frees its slot, so clients that never read cannot hold every slot.
- **A bounded body**: a body holding more coordinate lists than a batch may is refused (413)
  before it is parsed into Python objects (``BatchRoute``); the model bounds the list too.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncGenerator, AsyncIterator, Callable, Iterator
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, HTTPException, Request, Response
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, field_validator
from starlette.types import Message, Receive, Scope, Send

from app.dependencies import SeedPath, get_service, get_settings
from app.errors import PROBLEM_RESPONSE, problem_of
from app.routing import StrictQueryRoute
from app.settings import Settings
from app.urls import WORLD_PREFIX
from app.world_ref import WorldRef, resolve, versioned_world
from worldgen.errors import WorldgenError
from worldgen.formats.batchstream import MAGIC, MEDIA_TYPE, encode_frame
from worldgen.formats.chunk import (
    FORMATS,
    check_faces_option,
    check_textures_option,
    get_format,
)
from worldgen.service import ChunkRequest, ChunkResult, ChunkService
from worldgen.service.work import Slots
from worldgen.service.worlds import WORLD_ID
from worldgen.terrain.lod import FACES, MAX_LOD

log = logging.getLogger("app.batch")

CONCURRENCY_PER_WORKER = 2
"""Chunks of one batch in flight per generation thread: keeps every thread busy without
filling the shared queue (other clients' requests still get in)."""
MAX_BATCH_CHUNKS = 4096
"""The most chunks any batch may list: the upper bound of the ``batch_max_chunks`` setting."""
FORMAT_MAX_LENGTH = 16
PRESET_MAX_LENGTH = 64
BRACKETS_OUTSIDE_CHUNKS = 2 + FORMAT_MAX_LENGTH + PRESET_MAX_LENGTH
"""``[`` bytes a valid body may hold besides one per chunk: the chunk list's own, the faces
list's, and any inside the format and preset strings (no other field is a list or a long
string)."""
BATCH_RETRY_SECONDS = 2.0
"""Retry-After of a batch refused for the cap: a cold batch of 256 chunks takes a few seconds."""


class ChunkList(BaseModel):
    """Chunks to fetch in one request, all of one format and level of detail (a client of
    several levels sends a batch per level).

    The number of chunks is bounded by the server's ``batch_max_chunks`` (413 beyond it), and
    the body by the service's 1 MiB limit.
    """

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"format": "glb", "chunks": [[0, 0, 0], [1, 0, 0]]}]},
    )

    format: str = Field(
        "glb",
        description="Output format: " + ", ".join(FORMATS) + ".",
        max_length=FORMAT_MAX_LENGTH,
    )
    quantize: StrictBool = Field(False, description="glb only: KHR_mesh_quantization.")
    compression: Literal["none", "meshopt"] = Field(
        "none", description="glb only: EXT_meshopt_compression (implies quantize)."
    )
    instancing: Literal["nodes", "gpu"] = Field(
        "nodes",
        description="glb of level 0 only: trees as a node each (plain glTF) or with "
        "EXT_mesh_gpu_instancing (`gpu`).",
    )
    mesh: Literal["smooth", "blocks"] = Field(
        "smooth",
        description="glb only: the marching-cubes surface, or the voxels as cubes (`blocks`: "
        "greedy quads with ambient occlusion, as the chunk URL's `mesh=blocks`).",
    )
    textures: Literal["referenced", "embedded"] = Field(
        "referenced",
        description="glb with mesh `blocks` only: texture images as URIs relative to each "
        "chunk's URL (`referenced`) or in the GLB (`embedded`), as the chunk URL's `textures`.",
    )
    lod: int = Field(
        0,
        ge=0,
        le=MAX_LOD,
        description=f"Level of detail of every chunk, 0..{MAX_LOD} (coordinates count chunks "
        "of 32 * 2^lod blocks); each frame's header repeats it as `lod`.",
    )
    faces: list[Literal[FACES]] | None = Field(  # type: ignore[valid-type]
        None,
        description="glb only: the faces whose transition parts and morph targets every "
        "chunk's smooth LOD GLB carries (left out, all six), or whose skirts every block GLB "
        "has (left out, none), as the `faces` query of a chunk URL; here in any order, each "
        "counted once. A client groups its chunks by level and faces.",
        max_length=len(FACES),
    )
    chunks: list[tuple[StrictInt, StrictInt, StrictInt]] = Field(
        description="Chunk coordinates [cx, cy, cz]; at most the server's batch limit (/v1/info).",
        min_length=1,
        max_length=MAX_BATCH_CHUNKS,
    )

    @field_validator("lod", mode="before")
    @classmethod
    def _integer_lod(cls, value: object) -> object:
        """A level is a JSON integer (``1`` or ``1.0``, as JSON Schema counts them), never a
        string or a boolean."""
        if isinstance(value, bool | str):
            raise ValueError(f"lod must be an integer in [0, {MAX_LOD}], got {value!r}")
        return value


class BatchRequest(ChunkList):
    """A chunk list with its world in the body (the unversioned POST of earlier versions)."""

    preset: str | None = Field(
        None, description="World preset (default `default`).", max_length=PRESET_MAX_LENGTH
    )
    world: str | None = Field(
        None,
        description="A custom world's id (POST /v1/worlds), in place of preset: an unknown id "
        "is a 404 problem, both given a 422.",
        max_length=64,
        json_schema_extra={"pattern": WORLD_ID.pattern},  # declared; others are unknown (404)
    )


class _BoundedBatchBody(Request):
    """A request whose JSON body is refused (413) before parsing when it holds more ``[`` bytes
    than a valid batch of ``batch_max_chunks`` chunks can: a 1 MiB body of 130,000 coordinates
    would otherwise become half a million Python objects on the event loop (~60 ms) before
    the limit is checked. Counting the bytes takes well under a millisecond."""

    async def json(self) -> Any:
        settings: Settings = self.app.state.settings
        body = await self.body()
        most = settings.batch_max_chunks + BRACKETS_OUTSIDE_CHUNKS
        if body.count(b"[") > most:
            raise HTTPException(
                413,
                f"a batch holds at most {settings.batch_max_chunks} chunks; this body has more "
                f"than {most} '[' characters",
            )
        return await super().json()


class BatchRoute(StrictQueryRoute):
    """The batch route's class (FastAPI's custom-route hook): its handler sees the request as a
    ``_BoundedBatchBody`` (and, as every route, refuses undeclared query parameters)."""

    def get_route_handler(self) -> Callable[[Request], Any]:
        handler = super().get_route_handler()

        async def bounded(request: Request) -> Response:
            response: Response = await handler(_BoundedBatchBody(request.scope, request.receive))
            return response

        return bounded


async def get_batch_slots(request: Request) -> Slots:
    """The process's batch slots (made by ``create_app``)."""
    slots: Slots = request.app.state.batch_slots
    return slots


def batch_slots(limit: int) -> Slots:
    """The slots of ``limit`` batch streams at once."""
    return Slots("batches being streamed", limit, BATCH_RETRY_SECONDS)


class _SlotStream(StreamingResponse):
    """A streaming response that gives its batch slot back however it ends, and ends when a
    frame cannot be sent within ``send_timeout`` seconds (a client that stopped reading)."""

    def __init__(self, content: AsyncIterator[bytes], slots: Slots, send_timeout: float) -> None:
        # Frames go out as chunks complete: ask proxies (nginx) not to buffer them.
        super().__init__(content, media_type=MEDIA_TYPE, headers={"X-Accel-Buffering": "no"})
        self._slots = slots
        self._send_timeout = send_timeout

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        async def bounded_send(message: Message) -> None:
            try:
                await asyncio.wait_for(send(message), self._send_timeout)
            except TimeoutError:
                raise _StalledReader from None

        try:
            await super().__call__(scope, receive, bounded_send)
        except* _StalledReader:
            log.warning(
                "batch stream to %s ended: a frame waited %g s for the client to read",
                _client(scope),
                self._send_timeout,
            )
        finally:
            self._slots.give_back()
            if isinstance(self.body_iterator, AsyncGenerator):
                await self.body_iterator.aclose()  # its chunks in flight are let go now


class _StalledReader(Exception):
    """A frame of a batch stream could not be sent in time."""


def _client(scope: Scope) -> str:
    client = scope.get("client")
    return f"{client[0]}:{client[1]}" if client else "a client"


router = APIRouter(tags=["chunks"], route_class=BatchRoute)


BATCH_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": (
            "A frame stream (worldgen.formats.batchstream): a frame per chunk, then the end."
        ),
        "content": {MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}},
    },
    404: {"description": "Unknown format, preset or world.", **PROBLEM_RESPONSE},
    413: {"description": "Too many chunks, or a body too large.", **PROBLEM_RESPONSE},
    422: {"description": "Malformed body or seed, or both world and preset.", **PROBLEM_RESPONSE},
    503: {
        "description": "Too many batches at once, or the generation queue is full "
        "(see Retry-After).",
        **PROBLEM_RESPONSE,
    },
}


async def _frame(
    service: ChunkService,
    seed: int,
    batch: ChunkList,
    world: WorldRef,
    coords: tuple[int, int, int],
) -> tuple[bool, bytes]:
    """One chunk's frame, and whether it holds the chunk (else its problem document)."""
    header: dict[str, object] = {"chunk": list(coords), "lod": batch.lod}
    try:
        request = ChunkRequest(
            seed=seed,
            cx=coords[0],
            cy=coords[1],
            cz=coords[2],
            fmt=batch.format,
            preset=world.preset,
            quantize=batch.quantize,
            compression=batch.compression,
            lod=batch.lod,
            config=world.config,
            faces=None if batch.faces is None else tuple(batch.faces),
            instancing=batch.instancing,
            mesh=batch.mesh,
            textures=batch.textures,
        )
        result: ChunkResult = await service.get(request, bulk=True)
    except WorldgenError as error:
        problem = problem_of(error)
        return False, encode_frame({**header, "status": problem["status"], "problem": problem})
    header.update(
        status=200, etag=result.etag, content_type=result.content_type, cache=result.cache
    )
    return True, encode_frame(header, result.data)


async def _frames(
    service: ChunkService, seed: int, batch: ChunkList, world: WorldRef
) -> AsyncIterator[bytes]:
    """The stream: the magic, a frame per chunk in the order they complete, the end frame.

    At most ``window`` chunks are started and not yet sent; the next starts after a send.
    """
    window = service.workers * CONCURRENCY_PER_WORKER
    waiting: Iterator[tuple[int, int, int]] = iter(batch.chunks)
    running: set[asyncio.Task[tuple[bool, bytes]]] = set()

    def start_next() -> None:
        coords = next(waiting, None)
        if coords is not None:
            running.add(asyncio.create_task(_frame(service, seed, batch, world, coords)))

    yield MAGIC
    errors = 0
    try:
        for _ in range(window):
            start_next()
        while running:
            done, running = await asyncio.wait(running, return_when=asyncio.FIRST_COMPLETED)
            for task in done:
                ok, frame = task.result()
                errors += not ok
                yield frame
                start_next()
        yield encode_frame({"end": True, "chunks": len(batch.chunks), "errors": errors})
    finally:
        for task in running:
            task.cancel()  # generations go on (shielded in the service); their waits end


_DESCRIPTION = (
    "Fetches every listed chunk and streams each as soon as it is ready, in a length-prefixed "
    "frame; a chunk that fails gets a frame with its problem document and the batch goes on. "
    "Chunks are fetched only a few ahead of what the client has read. Each chunk is stored "
    "under its GET URL's key."
)


async def _stream(
    seed: int,
    batch: ChunkList,
    world: WorldRef,
    service: ChunkService,
    settings: Settings,
    slots: Slots,
) -> StreamingResponse:
    if len(batch.chunks) > settings.batch_max_chunks:
        raise HTTPException(
            413,
            f"a batch holds at most {settings.batch_max_chunks} chunks, got {len(batch.chunks)}",
        )
    get_format(batch.format)  # unknown format: the whole batch is a 404
    check_textures_option(batch.mesh, batch.textures)  # textures of a smooth mesh: a 422
    if batch.faces is not None:  # any order, each face once: one spelling, one key
        ordered = tuple(face for face in FACES if face in batch.faces)
        faces = check_faces_option(batch.format, batch.lod, ordered, batch.mesh)
        batch = batch.model_copy(update={"faces": list(faces)})
    slots.take()
    return _SlotStream(
        _frames(service, seed, batch, world), slots, settings.batch_send_timeout_seconds
    )


@router.post(
    WORLD_PREFIX + "/batch",
    summary="Many chunks of one world in one streamed response",
    description=_DESCRIPTION,
    responses=BATCH_RESPONSES,
    response_class=StreamingResponse,
)
async def post_batch(
    world: Annotated[WorldRef, Depends(versioned_world)],
    seed: SeedPath,
    batch: ChunkList,
    service: Annotated[ChunkService, Depends(get_service)],
    settings: Annotated[Settings, Depends(get_settings)],
    slots: Annotated[Slots, Depends(get_batch_slots)],
) -> StreamingResponse:
    return await _stream(seed, batch, world, service, settings, slots)


@router.post(
    "/v1/worlds/{seed}/batch",
    summary="Many chunks in one streamed response, the world named in the body",
    description="The unversioned spelling of earlier versions: the world is the body's "
    "`preset` (default `default`, aliases resolved) or `world`. " + _DESCRIPTION,
    responses=BATCH_RESPONSES,
    response_class=StreamingResponse,
    deprecated=True,
)
async def post_legacy_batch(
    request: Request,
    seed: SeedPath,
    batch: BatchRequest,
    service: Annotated[ChunkService, Depends(get_service)],
    settings: Annotated[Settings, Depends(get_settings)],
    slots: Annotated[Slots, Depends(get_batch_slots)],
) -> StreamingResponse:
    world = await resolve(request, batch.preset, batch.world)
    chunks = ChunkList.model_validate(batch.model_dump(exclude={"preset", "world"}))
    return await _stream(seed, chunks, world, service, settings, slots)
