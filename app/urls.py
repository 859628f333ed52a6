"""The service's URL scheme: what a cacheable URL names, and the templates clients fill in.

Every response marked ``immutable`` has a URL of the form::

    /v1/g/{generator}/worlds/{world}/{seed}/<resource>[?<options>]
    /v1/g/6/worlds/default@2/42/lod/2/chunks/3/0/-7.glb?compression=meshopt&faces=-x

- ``generator``: the generator version (``worldgen.GENERATOR_VERSION``). A server answers only
  its own; any other is a ``404 unknown-generator`` problem naming the versions it serves, not
  cached (``no-store``), so a rolling upgrade never mixes two generators under one URL.
- ``world``: a pinned preset (``default@2``) or a custom world's id (64 hex digits, the digest
  of its config). A plain preset name (``default``) is an alias of its latest pinned version:
  a ``308`` to the pinned URL with a short ``max-age``, so moving an alias never mixes worlds.
- ``seed``: a signed 64-bit integer; integers everywhere in the path are spelt canonically.
- ``options``: the canonical spellings only (``quantize=true``, ``compression=meshopt``), in the
  order the templates list them, defaults left out (a default spelt out is a 308 to the URL
  without it); an unknown parameter is a 422 naming the known ones.

Nothing else is immutable. The entry points are short-lived (:data:`SHORT_LIVED`): ``/v1/info``
(the templates with ``{world}`` and ``{seed}`` to fill), the world descriptor
``/v1/worlds/{seed}?preset=...`` (the templates of one world, aliases resolved), TileJSON, and
the reference lists. Unversioned spellings of the data URLs (``/v1/worlds/42/chunks/0/0/0.glb
?preset=default``, the URLs before this scheme) answer a 308 to the versioned URL, short-lived
too, so old links and old clients keep working.

Templates are RFC 6570 strings (``{name}``, ``{+world}``: reserved expansion, which keeps the
``@`` of a pinned name; ``{?a,b}``: form-style query, undefined variables left out), filled by
any RFC 6570 library: the canonical URL of a request is exactly what the template expands to
(``uritemplate`` here, a few lines in the pages' ``api.js``), so ``faces=-x,+z`` is spelt
``faces=-x%2C%2Bz``.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Mapping

import uritemplate
from uritemplate.variable import VariableValueDict

from worldgen.terrain import presets
from worldgen.version import GENERATOR_VERSION

SHORT_LIVED = "public, max-age=60"
"""Cache-Control of entry points and of redirects that may change with the next version (an
alias moving, an old spelling): a minute, so an upgrade reaches clients and edges soon."""
NOT_CACHED = "no-store"
"""Cache-Control of a URL naming a generator this server does not serve: the next replica
behind the same edge may serve it."""
GENERATOR = int(GENERATOR_VERSION)
"""This code's generator version, as URLs spell it."""
GENERATORS_SERVED = (GENERATOR,)
"""The generator versions this server answers (one: its own)."""

GENERATOR_PREFIX = "/v1/g/{generator}"
WORLD_PREFIX = GENERATOR_PREFIX + "/worlds/{world}/{seed}"
"""The prefix of one world's routes (FastAPI's path syntax)."""
WORLD_TEMPLATE = GENERATOR_PREFIX + "/worlds/{+world}/{seed}"
"""The prefix of every URL of one world's data."""

_WORLD_ID = re.compile(r"[0-9a-f]{64}")

RESOURCES: dict[str, str] = {
    "chunk": (
        "/chunks/{cx}/{cy}/{cz}.{format}{?compression,faces,instancing,mesh,quantize,textures}"
    ),
    "lod_chunk": (
        "/lod/{lod}/chunks/{cx}/{cy}/{cz}.{format}"
        "{?compression,faces,instancing,mesh,quantize,textures}"
    ),
    "column": "/lod/{lod}/columns/{cx}/{cz}.json",
    "column_region": "/lod/{lod}/columns/regions/{rx}/{rz}.json",
    "heights": "/lod/{lod}/heights/{cx}/{cz}.{format}",
    "tile": "/tiles/{z}/{x}/{y}.png{?mode}",
    "map": "/map.png{?scale,size,x,z}",
    "batch": "/batch",
    "columns": "/columns",
}
"""Each resource of a world: its path after :data:`WORLD_PREFIX`, and its options in order."""
NOISE = GENERATOR_PREFIX + "/noise/{family}.png"
"""Noise textures depend on the generator only (their query: ``/v1/info``'s ``noise_query``)."""
TEXTURE = GENERATOR_PREFIX + "/textures/{name}.png"
"""Block textures (the default set of block GLBs) depend on the generator only; a block GLB
references them relative to its own URL (``worldgen.formats.block_glb.texture_uri``)."""
DESCRIPTOR = "/v1/worlds/{seed}{?preset,world}"
"""The world descriptor's template (an entry point): one world's templates, its alias
resolved."""
TILEJSON = "/v1/worlds/{seed}/tiles.json{?mode,preset,world}"


def is_world_id(text: str) -> bool:
    """Whether ``text`` is spelt as a custom world's id (64 lowercase hex digits)."""
    return _WORLD_ID.fullmatch(text) is not None


def pinned_world(name: str) -> str:
    """The world segment a preset name stands for: itself if pinned, else its alias's target;
    ``UnknownPreset`` for no preset."""
    return presets.pinned(name)


def world_templates() -> dict[str, str]:
    """Every resource's template with ``{+world}`` and ``{seed}`` still to fill (``/v1/info``)."""
    prefix = WORLD_TEMPLATE.replace("{generator}", str(GENERATOR))
    return {name: prefix + path for name, path in RESOURCES.items()}


def templates_of(world: str, seed: int, base: str = "") -> dict[str, str]:
    """One world's templates (the descriptor's), prefixed by ``base`` (the public URL, or
    nothing for root-relative URLs)."""
    prefix = base + expand(WORLD_TEMPLATE, {"generator": GENERATOR, "world": world, "seed": seed})
    return {name: prefix + path for name, path in RESOURCES.items()}


def expand(template: str, values: Mapping[str, object]) -> str:
    """``template`` filled with ``values`` (RFC 6570; a variable valued None is left out)."""
    defined: VariableValueDict = {
        name: str(value) for name, value in values.items() if value is not None
    }
    if not defined and "{" not in template.partition("{?")[0]:
        return template.partition("{?")[0]  # options only, none given: the hot path's case
    return _parsed(template).expand(defined)


@functools.lru_cache(maxsize=256)
def _parsed(template: str) -> uritemplate.URITemplate:
    """A template parsed once: parsing cost ~20 us, most of a cache hit's time in the chunk
    fast path, which checks every query's spelling with :func:`expand`."""
    return uritemplate.URITemplate(template)


def resource_url(name: str, world: str, seed: int, values: Mapping[str, object]) -> str:
    """The root-relative URL of resource ``name`` of one world with ``values`` filled in."""
    return expand(templates_of(world, seed)[name], values)


def query_names(name: str) -> tuple[str, ...]:
    """The options of resource ``name`` in their canonical order (empty: none)."""
    match = re.search(r"\{\?([a-z_,]+)\}", RESOURCES[name])
    return tuple(match.group(1).split(",")) if match else ()
