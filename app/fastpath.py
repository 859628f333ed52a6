"""The hot path: ``GET``/``HEAD`` of a chunk URL answered without FastAPI's parameter handling.

Measured on this service (``bench/http.py``): FastAPI's dependency and parameter machinery
costs about 300 us per request, several times the ~100 us of the whole bare Starlette stack,
while a cache hit or a 304 needs only a few microseconds of actual work. So this pure ASGI
layer serves the requests it can parse exactly as the route would (integers in range, no
query parameters but ``preset`` and ``quantize`` in their plain forms), with the same headers
and bytes as ``app.routes.chunks``. Everything else (malformed numbers, unknown parameters,
any library error, other methods and paths) goes on to the FastAPI route, which answers it
(problem documents included) and documents the API in OpenAPI. The tests run every contract
test through both.
"""

from __future__ import annotations

import re
import urllib.parse
from typing import Any

from fastapi import FastAPI
from starlette.types import ASGIApp, Receive, Scope, Send

from app.negotiation import choose_encoding, none_match
from app.routes import chunks
from app.routes.chunks import CHUNK_PATH, IMMUTABLE, server_timing
from worldgen.errors import WorldgenError
from worldgen.formats.compression import IDENTITY
from worldgen.noise import SEED_MAX, SEED_MIN
from worldgen.service import ChunkRequest, ChunkService

_CHUNK_URL = re.compile(
    r"/v1/worlds/(-?[0-9]{1,19})/chunks/(-?[0-9]{1,10})/(-?[0-9]{1,10})/(-?[0-9]{1,10})"
    r"\.([a-z]{1,16})"
)
"""A chunk URL with plain decimal integers; any other spelling is left to the route."""
_BOOLEANS = {"true": True, "false": False, "1": True, "0": False}
"""The spellings of ``quantize`` served here (the route accepts more, and answers those)."""
_MAX_PRESET_LENGTH = 64  # as the route's Query(max_length=64)


class ChunkFastPath:
    """ASGI middleware answering well-formed chunk GETs and HEADs directly (see module doc)."""

    def __init__(self, app: ASGIApp, fastapi_app: FastAPI) -> None:
        self.app = app
        self.fastapi_app = fastapi_app
        self.route = next(
            route
            for route in chunks.router.routes
            if getattr(route, "path", None) == CHUNK_PATH and "GET" in getattr(route, "methods", ())
        )

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] in ("GET", "HEAD"):
            match = _CHUNK_URL.fullmatch(scope["path"])
            if match is not None:
                request = _chunk_request(match, scope)
                if request is not None:
                    try:
                        await self._serve(scope, send, request)
                        return
                    except WorldgenError:
                        pass  # the route answers it, with its problem document
        await self.app(scope, receive, send)

    async def _serve(self, scope: Scope, send: Send, request: ChunkRequest) -> None:
        service: ChunkService = self.fastapi_app.state.service
        prepared = service.prepare(request)
        scope["route"] = self.route  # for the request metrics' route label
        etag = prepared.etag.encode()
        headers = [
            (b"etag", etag),
            (b"cache-control", IMMUTABLE.encode()),
            (b"vary", b"Accept-Encoding"),
        ]
        if none_match(_header(scope, b"if-none-match"), prepared.etag):
            await send({"type": "http.response.start", "status": 304, "headers": headers})
            await send({"type": "http.response.body", "body": b""})
            return
        result = await service.fetch(prepared)
        headers += [
            (b"content-type", result.content_type.encode()),
            (b"content-length", str(len(result.data)).encode()),
            (b"x-cache", result.cache.encode()),
        ]
        if result.timings:
            headers.append((b"server-timing", server_timing(result).encode()))
        if result.encoding != IDENTITY:
            headers.append((b"content-encoding", result.encoding.encode()))
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        body = b"" if scope["method"] == "HEAD" else result.data
        await send({"type": "http.response.body", "body": body})


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope["headers"]:
        if key == name:
            return str(value.decode("latin-1"))
    return None


def _chunk_request(match: re.Match[str], scope: Scope) -> ChunkRequest | None:
    """The request, or None when anything is spelt in a way the route should judge."""
    seed = int(match[1])
    if not SEED_MIN <= seed <= SEED_MAX:
        return None
    query: dict[str, Any] = {"preset": "default", "quantize": False}
    if scope["query_string"]:
        pairs = urllib.parse.parse_qsl(
            scope["query_string"].decode("latin-1"), keep_blank_values=True
        )
        if len(pairs) != len({name for name, _ in pairs}):
            return None  # a repeated parameter
        for name, value in pairs:
            if name == "preset" and 0 < len(value) <= _MAX_PRESET_LENGTH:
                query["preset"] = value
            elif name == "quantize" and value in _BOOLEANS:
                query["quantize"] = _BOOLEANS[value]
            else:
                return None
    encoding = choose_encoding(_header(scope, b"accept-encoding"))
    return ChunkRequest(
        seed,
        int(match[2]),
        int(match[3]),
        int(match[4]),
        match[5],
        query["preset"],
        query["quantize"],
        encoding,
    )
