"""The hot path: ``GET``/``HEAD`` of a chunk URL answered without FastAPI's parameter handling.

Measured on this service (``python -m bench.httpbench``): FastAPI's dependency and parameter
machinery costs about 300 us per request, several times the ~100 us of the whole bare Starlette
stack, while a cache hit or a 304 needs only a few microseconds of actual work. So this pure
ASGI layer answers the chunk requests whose URL is canonical exactly as the route would accept
it (``app.urls``): this server's generator, a pinned preset, the path's integers in canonical
decimal digits with a seed in range, the level one digit 0..6 on the LOD URL, and a query that
is exactly the canonical spelling of its options (``CheckedOptions.query``). It sends the
route's responses (``app.responses``): the chunk's ``200`` or ``304``, and the problem document
of a library error raised by the store lookup or the generation (``Overloaded``,
``StoreError``).

Everything else goes on to the FastAPI route, which answers it and documents the API in
OpenAPI: redirects (an alias, a non-canonical spelling), custom worlds, other generators,
unknown or repeated parameters, other methods and paths, and every request that ``prepare``
(validation, no I/O) rejects, so that the route's problem document answers it. Only errors
raised before any I/O fall back: a request that reached the store is answered here, once.
``worldgen_http_fast_path_responses`` counts the requests answered here; the tests run every
contract test through both paths and check with it which one answered.
"""

from __future__ import annotations

import re
import urllib.parse

from fastapi import FastAPI
from starlette.types import ASGIApp, Receive, Scope, Send

from app.dependencies import ChunkOptions
from app.errors import library_error_response
from app.metrics import Metrics
from app.negotiation import choose_encoding, none_match
from app.responses import chunk_headers
from app.routes import chunks
from app.routes.chunks import CHUNK_PATH, LEVELS, LOD_CHUNK_PATH
from worldgen.errors import WorldgenError
from worldgen.noise import SEED_MAX, SEED_MIN
from worldgen.service import ChunkRequest, ChunkService, PreparedRequest
from worldgen.terrain import presets
from worldgen.version import GENERATOR_VERSION

_LEVEL = "(?:/lod/([" + "".join(LEVELS) + "]))?"
"""The LOD URL's level, optional: one of the digits ``LEVELS``."""
_INTEGER = r"(0|-?[1-9][0-9]{0,9})"
_CHUNK_URL = re.compile(
    rf"/v1/g/{GENERATOR_VERSION}/worlds/([a-z0-9@]{{1,64}})/(0|-?[1-9][0-9]{{0,18}})"
    + _LEVEL
    + rf"/chunks/{_INTEGER}/{_INTEGER}/{_INTEGER}\.([a-z]{{1,16}})"
)
"""A chunk URL of this generator with canonical decimal integers: the hot path's one test of
the spelling."""
_PINNED = frozenset(presets.pinned_names())
_OPTIONS = {
    "quantize": ("true",),
    "compression": ("meshopt",),
    "instancing": ("gpu",),
    "mesh": ("blocks",),
    "textures": ("embedded",),
}
"""The option values a canonical query spells (defaults are left out of it)."""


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
                request, template = parsed
                scope["route"] = self.routes[template]  # for the request metrics' route label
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


def _parse(scope: Scope) -> tuple[ChunkRequest, str] | None:
    """The request of a canonical chunk URL and its route's path template; None when the
    route should judge the URL (it redirects, refuses or answers it)."""
    match = _CHUNK_URL.fullmatch(scope["path"])
    if match is None or match[1] not in _PINNED:
        return None
    if (scope.get("raw_path") or scope["path"].encode()) != scope["path"].encode():
        return None  # percent-encoded where the canonical URL is not: the route redirects
    seed, cx, cy, cz = int(match[2]), int(match[4]), int(match[5]), int(match[6])
    lod = 0 if match[3] is None else LEVELS[match[3]]
    if not SEED_MIN <= seed <= SEED_MAX:
        return None  # the route's 422 names the bound
    sent = scope["query_string"].decode("latin-1")
    values: dict[str, str] = {}
    if sent:
        for pair in sent.split("&"):
            name, _, value = pair.partition("=")
            if name in values or (value not in _OPTIONS.get(name, ()) and name != "faces"):
                return None
            values[name] = urllib.parse.unquote(value) if name == "faces" else value
    options = ChunkOptions(**values)
    try:
        checked = options.checked(match[7], lod)
    except WorldgenError:
        return None  # the route's problem names the option
    if checked.query() != sent:
        return None  # the route redirects to the canonical spelling
    encoding = choose_encoding(_header(scope, b"accept-encoding"))
    request = ChunkRequest(
        seed=seed,
        cx=cx,
        cy=cy,
        cz=cz,
        fmt=match[7],
        preset=match[1],
        quantize=checked.quantize,
        encoding=encoding,
        compression=checked.compression,
        lod=lod,
        faces=checked.faces,
        instancing=checked.instancing,
        mesh=checked.mesh,
        textures=checked.textures,
    )
    return request, CHUNK_PATH if match[3] is None else LOD_CHUNK_PATH
