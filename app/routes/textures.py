"""``GET``/``HEAD /v1/g/{generator}/textures/{name}.png``: a texture of the block meshes'
default set (:mod:`worldgen.formats.block_textures`), the images block GLBs reference.

The generator and the name determine the bytes, so the URL is immutable (:mod:`app.urls`)
and the ETag, the hash of the key ``wg:v<generator>:texture:<name>``, is known before the
image is drawn. The set is 31 images of about a kilobyte, each drawn once per process in
well under a millisecond (``block_textures`` caches them), so they bypass the chunk store
and its work admission: storing them would cost more than drawing them.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Path, Request, Response

from app import urls
from app.errors import PROBLEM_RESPONSE
from app.negotiation import none_match
from app.responses import IMMUTABLE, canonical_redirect, head_or_get
from app.routes.chunks import REDIRECT_RESPONSE
from app.routing import StrictQueryRoute, add_get_and_head
from app.world_ref import GeneratorPath, check_generator
from worldgen.formats import block_textures
from worldgen.service.keys import KEY_NAMESPACE, etag_of
from worldgen.version import GENERATOR_VERSION

router = APIRouter(tags=["textures"], route_class=StrictQueryRoute)

TEXTURE_PATH = urls.TEXTURE
CONTENT_TYPE = "image/png"
_HEADERS = {
    "ETag": {"description": "Strong ETag of the texture", "schema": {"type": "string"}},
    "Cache-Control": {"description": IMMUTABLE, "schema": {"type": "string"}},
}
RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": f"The texture: a {block_textures.SIZE} x {block_textures.SIZE} RGBA PNG "
        "(sRGB, opaque), drawn with nearest filtering and REPEAT by the block GLBs' materials.",
        "headers": _HEADERS,
        "content": {CONTENT_TYPE: {"schema": {"type": "string", "format": "binary"}}},
    },
    304: {
        "description": "Not modified: the If-None-Match ETag is current.",
        "headers": _HEADERS,
    },
    308: REDIRECT_RESPONSE,
    404: {"description": "Unknown texture or generator.", **PROBLEM_RESPONSE},
    422: {"description": "An unknown query parameter.", **PROBLEM_RESPONSE},
}

NamePath = Annotated[
    str,
    Path(
        description="Texture name: " + ", ".join(block_textures.texture_names()) + ".",
        examples=["grass_top"],
        max_length=32,
    ),
]

_DESCRIPTION = (
    "One texture of the default set of block meshes (`mesh=blocks`): a procedural "
    f"{block_textures.SIZE} x {block_textures.SIZE} px image per material face, made from the "
    "palette with the grain of a block game. Block GLBs reference these by relative URIs "
    "(or embed them with `textures=embedded`); `/v1/info` lists the names and the template. "
    "Immutable: the generator version names the bytes."
)


def texture_key(name: str) -> str:
    """The key a texture's ETag hashes: ``wg:v6:texture:grass_top``."""
    return f"{KEY_NAMESPACE}:v{GENERATOR_VERSION}:texture:{name}"


async def get_texture(request: Request, generator: GeneratorPath, name: NamePath) -> Response:
    """Serve one texture (GET), or only its headers (HEAD)."""
    check_generator(generator)
    block_textures.check_texture(name)
    canonical = canonical_redirect(request, TEXTURE_PATH, {"generator": urls.GENERATOR}, "")
    if canonical is not None:
        return canonical
    etag = etag_of(texture_key(name))
    headers = {"ETag": etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), etag):
        return Response(status_code=304, headers=headers)
    return head_or_get(request.method, block_textures.texture_png(name), CONTENT_TYPE, headers)


add_get_and_head(
    router,
    TEXTURE_PATH,
    get_texture,
    name="block_texture",
    summary="A texture of the block meshes",
    head_summary="The headers of a block texture without its body",
    description=_DESCRIPTION,
    responses=RESPONSES,
    response_class=Response,
)
