"""``POST /v1/worlds/{seed}/batch``: many chunks, streamed in frames as they complete."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt

from app.dependencies import SeedPath, get_service, get_settings
from app.errors import PROBLEM_RESPONSE, problem_of
from app.settings import Settings
from worldgen.errors import WorldgenError
from worldgen.formats.batchstream import MAGIC, MEDIA_TYPE, encode_frame
from worldgen.formats.chunk import FORMATS, get_format
from worldgen.service import ChunkRequest, ChunkService
from worldgen.terrain import presets

router = APIRouter(tags=["chunks"])

CONCURRENCY_PER_WORKER = 2
"""Chunks of one batch in flight per generation thread: keeps every thread busy without
filling the shared queue (other clients' requests still get in)."""


class BatchRequest(BaseModel):
    """Chunks to fetch in one request, all of one format and preset.

    The number of chunks is bounded by the server's ``batch_max_chunks`` (413 beyond it), and
    the body by the service's 1 MiB limit.
    """

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={"examples": [{"format": "glb", "chunks": [[0, 0, 0], [1, 0, 0]]}]},
    )

    format: str = Field(
        "glb", description="Output format: " + ", ".join(FORMATS) + ".", max_length=16
    )
    preset: str = Field("default", description="World preset.", max_length=64)
    quantize: StrictBool = Field(False, description="glb only: KHR_mesh_quantization.")
    chunks: list[tuple[StrictInt, StrictInt, StrictInt]] = Field(
        description="Chunk coordinates [cx, cy, cz]; at most the server's batch limit (/v1/info).",
        min_length=1,
    )


BATCH_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": (
            "A frame stream (worldgen.formats.batchstream): a frame per chunk, then the end."
        ),
        "content": {MEDIA_TYPE: {"schema": {"type": "string", "format": "binary"}}},
    },
    404: {"description": "Unknown format or preset.", **PROBLEM_RESPONSE},
    413: {"description": "Too many chunks, or a body too large.", **PROBLEM_RESPONSE},
    422: {"description": "Malformed body or seed.", **PROBLEM_RESPONSE},
}


async def _frames(service: ChunkService, seed: int, batch: BatchRequest) -> AsyncIterator[bytes]:
    limit = asyncio.Semaphore(service.workers * CONCURRENCY_PER_WORKER)

    async def one(coords: tuple[int, int, int]) -> tuple[bool, bytes]:
        async with limit:
            header: dict[str, object] = {"chunk": list(coords)}
            try:
                request = ChunkRequest(seed, *coords, batch.format, batch.preset, batch.quantize)
                result = await service.get(request)
            except WorldgenError as error:
                problem = problem_of(error)
                return False, encode_frame(
                    {**header, "status": problem["status"], "problem": problem}
                )
            header.update(
                status=200, etag=result.etag, content_type=result.content_type, cache=result.cache
            )
            return True, encode_frame(header, result.data)

    yield MAGIC
    tasks = [asyncio.create_task(one(coords)) for coords in batch.chunks]
    errors = 0
    try:
        for finished in asyncio.as_completed(tasks):
            ok, frame = await finished
            errors += not ok
            yield frame
        yield encode_frame({"end": True, "chunks": len(tasks), "errors": errors})
    finally:
        for task in tasks:
            task.cancel()


@router.post(
    "/v1/worlds/{seed}/batch",
    summary="Many chunks in one streamed response",
    description=(
        "Fetches every listed chunk and streams each as soon as it is ready, in a "
        "length-prefixed frame; a chunk that fails gets a frame with its problem document and "
        "the batch goes on."
    ),
    responses=BATCH_RESPONSES,
    response_class=StreamingResponse,
)
async def post_batch(
    seed: SeedPath,
    batch: BatchRequest,
    service: Annotated[ChunkService, Depends(get_service)],
    settings: Annotated[Settings, Depends(get_settings)],
) -> StreamingResponse:
    if len(batch.chunks) > settings.batch_max_chunks:
        raise HTTPException(
            413,
            f"a batch holds at most {settings.batch_max_chunks} chunks, got {len(batch.chunks)}",
        )
    get_format(batch.format)  # unknown format or preset: the whole batch is a 404
    presets.get(batch.preset)
    # Frames go out as chunks complete: ask proxies (nginx) not to buffer them.
    return StreamingResponse(
        _frames(service, seed, batch), media_type=MEDIA_TYPE, headers={"X-Accel-Buffering": "no"}
    )
