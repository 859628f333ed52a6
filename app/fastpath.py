"""The hot path: ``GET``/``HEAD`` of a chunk URL answered without FastAPI's parameter handling.

Measured on this service (``python -m bench.httpbench``): FastAPI's dependency and parameter
machinery costs about 300 us per request, several times the ~100 us of the whole bare Starlette
stack, while a cache hit or a 304 needs only a few microseconds of actual work. So this pure
ASGI layer answers the chunk requests whose URL it parses exactly as the route would: the path's
integers in decimal digits (an optional ``-``, at most 19 or 10 digits) with a seed in range,
and no query parameters but ``preset``, ``quantize`` and ``compression`` in their plain forms;
the LOD URL (``/v1/worlds/{seed}/lod/{lod}/chunks/...``) too, its level one digit 0..6 (the
route refuses any other spelling), and its ``faces`` spelt as the route takes it.
It sends the route's responses (``app.responses``): a ``308`` to the canonical URL for a
leading zero or ``-0``, else the chunk's ``200`` or ``304``, and the problem document of a
library error raised by the store lookup or the generation (``Overloaded``, ``StoreError``).

Everything else goes on to the FastAPI route, which answers it and documents the API in
OpenAPI: other spellings (``+5``, ``%205``: the route redirects those too), unknown or
repeated parameters, other methods and paths, and every request that ``prepare`` (validation,
no I/O) rejects, so that the route's problem document answers it. Only errors raised before
any I/O fall back: a request that reached the store is answered here, once.
``worldgen_http_fast_path_responses`` counts the requests answered here; the tests run every
contract test through both paths and check with it which one answered.
"""

from __future__ import annotations

import re
import urllib.parse
from typing import Any

from fastapi import FastAPI
from starlette.types import ASGIApp, Receive, Scope, Send

from app.dependencies import MAX_PRESET_LENGTH
from app.errors import library_error_response
from app.metrics import Metrics
from app.negotiation import choose_encoding, none_match
from app.responses import chunk_headers, redirect_response
from app.routes import chunks
from app.routes.chunks import CHUNK_INTEGERS, CHUNK_PATH, LEVELS, LOD_CHUNK_PATH
from worldgen.errors import WorldgenError
from worldgen.formats.gltf import COMPRESSIONS
from worldgen.mesh.faces import FACES_PATTERN, parse_faces
from worldgen.noise import SEED_MAX, SEED_MIN
from worldgen.service import ChunkRequest, ChunkService, PreparedRequest

_LEVEL = "(?:/lod/([" + "".join(LEVELS) + "]))?"
"""The LOD URL's level, optional: one of the digits ``LEVELS``."""
_CHUNK_URL = re.compile(
    r"/v1/worlds/(0|-?[1-9][0-9]{0,18})" + _LEVEL + r"/chunks/(0|-?[1-9][0-9]{0,9})"
    r"/(0|-?[1-9][0-9]{0,9})/(0|-?[1-9][0-9]{0,9})\.([a-z]{1,16})"
)
"""A chunk URL with canonical decimal integers: the hot path's one test of the spelling."""
_LOOSE_CHUNK_URL = re.compile(
    r"/v1/worlds/(-?[0-9]{1,19})" + _LEVEL + r"/chunks/(-?[0-9]{1,10})/(-?[0-9]{1,10})"
    r"/(-?[0-9]{1,10})\.([a-z]{1,16})"
)
"""A chunk URL with decimal integers, some with leading zeros or ``-0`` when ``_CHUNK_URL``
does not match it: redirected here. Any other spelling is left to the route."""
_BOOLEANS = {"true": True, "false": False, "1": True, "0": False}
"""The spellings of ``quantize`` served here (the route accepts more, and answers those)."""


class ChunkFastPath:
    """ASGI middleware answering well-formed chunk GETs and HEADs directly (see module doc)."""

    def __init__(self, app: ASGIApp, fastapi_app: FastAPI) -> None:
        self.app = app
        self.fastapi_app = fastapi_app
        self.metrics: Metrics = fastapi_app.state.metrics
        self.routes = {
            path: next(
                route
                for route in chunks.router.routes
                if getattr(route, "path", None) == path and "GET" in getattr(route, "methods", ())
            )
            for path in (CHUNK_PATH, LOD_CHUNK_PATH)
        }

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] in ("GET", "HEAD"):
            parsed = _parse(scope)
            if parsed is not None:
                request, template, canonical = parsed
                scope["route"] = self.routes[template]  # for the request metrics' route label
                if canonical is not None:
                    await self._redirect(scope, receive, send, canonical)
                    return
                prepared = self._prepare(request)
                if prepared is not None:
                    await self._serve(scope, receive, send, prepared)
                    return
                del scope["route"]  # the route answers: FastAPI sets its own
        await self.app(scope, receive, send)

    def _prepare(self, request: ChunkRequest) -> PreparedRequest | None:
        """The validated request, or None for the route to judge (no I/O has happened)."""
        service: ChunkService = self.fastapi_app.state.service
        try:
            return service.prepare(request)
        except WorldgenError:
            return None  # the route answers it, with its problem document

    async def _redirect(self, scope: Scope, receive: Receive, send: Send, canonical: str) -> None:
        response = redirect_response(
            canonical, scope["query_string"], CHUNK_INTEGERS, scope["path"]
        )
        self.metrics.fast_path_answers += 1
        await response(scope, receive, send)

    async def _serve(
        self, scope: Scope, receive: Receive, send: Send, prepared: PreparedRequest
    ) -> None:
        service: ChunkService = self.fastapi_app.state.service
        self.metrics.fast_path_answers += 1
        if none_match(_header(scope, b"if-none-match"), prepared.etag):
            await send(
                {
                    "type": "http.response.start",
                    "status": 304,
                    "headers": chunk_headers(prepared.etag),
                }
            )
            await send({"type": "http.response.body", "body": b""})
            return
        try:
            result = await service.fetch(prepared)
        except WorldgenError as error:
            # The request reached the store: answer here, as the route would, not a second time.
            await library_error_response(error, scope["path"])(scope, receive, send)
            return
        headers = chunk_headers(prepared.etag, result)
        await send({"type": "http.response.start", "status": 200, "headers": headers})
        body = b"" if scope["method"] == "HEAD" else result.data
        await send({"type": "http.response.body", "body": body})


def _header(scope: Scope, name: bytes) -> str | None:
    for key, value in scope["headers"]:
        if key == name:
            return str(value.decode("latin-1"))
    return None


FACES_SPELLING = re.compile(FACES_PATTERN)
"""The ``faces`` values the LOD route takes (others go to the route for its problem)."""


def _parse(scope: Scope) -> tuple[ChunkRequest, str, str | None] | None:
    """The request of a chunk URL, its route's path template, and its canonical path when the
    URL spells an integer otherwise (a leading zero, ``-0``); None when the route should judge
    the URL (as it would reject it or find it well formed, this path redirects exactly when
    the route does).
    """
    match = _CHUNK_URL.fullmatch(scope["path"])
    canonical_spelling = match is not None
    if match is None:
        match = _LOOSE_CHUNK_URL.fullmatch(scope["path"])
        if match is None:
            return None
    seed, cx, cy, cz = int(match[1]), int(match[3]), int(match[4]), int(match[5])
    template = CHUNK_PATH if match[2] is None else LOD_CHUNK_PATH
    lod = 0 if match[2] is None else LEVELS[match[2]]
    if not SEED_MIN <= seed <= SEED_MAX:
        return None  # the route's 422 names the bound
    query: dict[str, Any] = {"preset": "default", "quantize": False, "compression": "none"}
    if scope["query_string"]:
        pairs = urllib.parse.parse_qsl(
            scope["query_string"].decode("latin-1"), keep_blank_values=True
        )
        if len(pairs) != len({name for name, _ in pairs}):
            return None  # a repeated parameter
        for name, value in pairs:
            if name == "preset" and 0 < len(value) <= MAX_PRESET_LENGTH:
                query["preset"] = value
            elif name == "quantize" and value in _BOOLEANS:
                query["quantize"] = _BOOLEANS[value]
            elif name == "compression" and value in COMPRESSIONS:
                query["compression"] = value
            elif name == "faces" and template == LOD_CHUNK_PATH and FACES_SPELLING.fullmatch(value):
                query["faces"] = parse_faces(value)
            else:
                return None
    encoding = choose_encoding(_header(scope, b"accept-encoding"))
    request = ChunkRequest(
        seed,
        cx,
        cy,
        cz,
        match[6],
        query["preset"],
        query["quantize"],
        encoding,
        query["compression"],
        lod,
        faces=query.get("faces"),
    )
    if canonical_spelling:
        return request, template, None
    return request, template, template.format(seed=seed, lod=lod, cx=cx, cy=cy, cz=cz, fmt=match[6])
