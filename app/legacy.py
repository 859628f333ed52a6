"""Unversioned URLs, the spellings from before the URL scheme of :mod:`app.urls`: each answers
a 308 to the versioned URL of the same bytes, short-lived, so old links and old clients keep
working and nothing an edge keeps for long is ever ambiguous.

==================================================================  ===============================
unversioned GET or HEAD                                             versioned (``/v1/g/{g}`` ...)
==================================================================  ===============================
``/v1/worlds/{seed}/chunks/...?preset=P|world=W&<options>``          ``.../worlds/{P or W}/{seed}
                                                                    /chunks/...?<options>``
``/v1/worlds/{seed}/lod/{lod}/(chunks|columns|heights)/...``        likewise
``/v1/worlds/{seed}/tiles/{z}/{x}/{y}.png``, ``.../map.png``        likewise
``/v1/noise/{family}.png?...``                                      ``/v1/g/{g}/noise/...``
==================================================================  ===============================

``P`` is resolved to its pinned name (``default`` -> ``default@2``); no world at all means
``default``. Integers in the path are spelt canonically too (``+3``, ``05``), so an old link
costs one redirect. Options are read as leniently as these URLs always were (``quantize=1``,
``compression=none``, an option the format ignores) and written canonically; the versioned
route checks the rest. An unknown or repeated parameter is a 422, an unknown preset a 404, as on
every route. POSTs (batch, column batch) are answered where they are, unversioned.
"""

from __future__ import annotations

import re
import urllib.parse
from collections.abc import Sequence

from starlette.types import ASGIApp, Receive, Scope, Send

from app.errors import library_error_response, redirect_problem
from app.routing import check_query
from app.urls import expand, is_world_id
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue, WorldgenError
from worldgen.service.request import DEFAULT_PRESET
from worldgen.terrain import presets
from worldgen.version import GENERATOR_VERSION

_WORLD_DATA = re.compile(r"/v1/worlds/([^/]+)(/(?:chunks|lod|tiles)/.+|/map\.png)")
_NOISE = re.compile(r"/v1/noise/([^/]+\.png)")
_INTEGER = re.compile(r"\s*[+-]?[0-9]{1,20}\s*", re.ASCII)
_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")
_CHUNK_OPTIONS = ("compression", "faces", "instancing", "mesh", "quantize")
_OPTIONS = {
    "chunks": _CHUNK_OPTIONS,
    "lod": _CHUNK_OPTIONS,
    "tiles": ("mode",),
    "map.png": ("scale", "size", "x", "z"),
}
"""The options each kind of unversioned URL took besides ``preset`` and ``world``, in the
templates' order. (An unversioned column or heights URL took none: ``lod`` covers them too,
and the versioned route refuses a chunk option there.)"""


class LegacyRedirects:
    """ASGI middleware answering unversioned data URLs with a 308 (see the module doc)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] in ("GET", "HEAD"):
            path = scope["path"]
            data, noise = _WORLD_DATA.fullmatch(path), _NOISE.fullmatch(path)
            if data is not None or noise is not None:
                try:
                    location = versioned(scope, data, noise)
                except WorldgenError as error:
                    await library_error_response(error, path)(scope, receive, send)
                    return
                response = redirect_problem(
                    location, "this URL names no generator: the versioned URL of its bytes", path
                )
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


def versioned(scope: Scope, data: re.Match[str] | None, noise: re.Match[str] | None) -> str:
    """The versioned URL of an unversioned one (library errors for a bad one)."""
    query = urllib.parse.parse_qsl(scope["query_string"].decode("latin-1"), keep_blank_values=True)
    prefix = f"/v1/g/{GENERATOR_VERSION}"
    if noise is not None:
        return f"{prefix}/noise/{noise[1]}" + _encode(query, sorted(dict(query)))
    assert data is not None
    seed, rest = data[1], data[2]
    kind = rest.lstrip("/").split("/", 1)[0]
    options = _OPTIONS[kind]
    check_query(query, frozenset(("preset", "world", *options)))
    given = dict(query)
    world = _world(given.get("preset"), given.get("world"))
    values = {name: given[name] for name in options if name in given}
    if kind in ("chunks", "lod"):
        values = _chunk_options(values, rest)
    elif kind == "tiles" and values.get("mode") == "terrain":
        del values["mode"]
    path = f"{prefix}/worlds/{world}/{_seed(seed)}{_canonical_integers(rest)}"
    return urllib.parse.quote(path, safe="/@+") + _encode(list(values.items()), options)


def _seed(spelt: str) -> str:
    text = urllib.parse.unquote(spelt)
    if _INTEGER.fullmatch(text) is None:
        raise InvalidArgumentType(
            f"seed must be an integer in decimal digits, got {text[:40]!r}", parameter="seed"
        )
    return str(int(text))


def _canonical_integers(rest: str) -> str:
    """``rest`` (a decoded path) with each segment spelt as an integer (a sign, leading zeros,
    spaces; before a ``.format``) spelt canonically, so an old link costs one redirect, not two;
    other segments as they are (the versioned route judges them)."""
    segments = []
    for segment in rest.split("/"):
        stem, dot, suffix = segment.partition(".")
        if _INTEGER.fullmatch(stem) is not None:
            stem = str(int(stem))
        segments.append(stem + dot + suffix)
    return "/".join(segments)


def _world(preset: str | None, world: str | None) -> str:
    """The world segment: a custom world's id, or the pinned name of ``preset``."""
    if world is not None:
        if preset is not None:
            raise InvalidArgumentValue(
                "world and preset: give one of them (world is a custom config)",
                parameter="world",
            )
        if not is_world_id(world):
            raise InvalidArgumentValue(
                f"world must be a world id, 64 lowercase hex digits, got {world[:80]!r}",
                parameter="world",
            )
        return world
    return presets.pinned(preset if preset is not None else DEFAULT_PRESET)


def _chunk_options(values: dict[str, str], rest: str) -> dict[str, str]:
    """Chunk options as the versioned URL spells them: booleans and defaults canonical, and
    the GLB options of another format left out (these URLs ignored them)."""
    if not rest.endswith(".glb"):
        return {name: value for name, value in values.items() if name == "faces"}
    quantize = values.pop("quantize", "false").lower()
    if quantize not in _TRUE + _FALSE:
        raise InvalidArgumentValue(
            f"quantize must be true or false, got {quantize[:20]!r}", parameter="quantize"
        )
    if values.get("compression") == "none":
        del values["compression"]
    if values.get("instancing") == "nodes":
        del values["instancing"]
    if values.get("mesh") == "smooth":
        del values["mesh"]
    if quantize in _TRUE and values.get("compression") != "meshopt":
        values["quantize"] = "true"
    return {name: values[name] for name in _CHUNK_OPTIONS if name in values}


def _encode(pairs: list[tuple[str, str]], order: Sequence[str]) -> str:
    """The query of ``pairs`` as the templates spell it, names in ``order``."""
    return expand("{?" + ",".join(order) + "}", dict(pairs)) if order else ""
