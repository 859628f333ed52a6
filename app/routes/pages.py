"""The service's own pages: ``GET /viewer`` (three.js) and ``GET /map`` (Leaflet), and their files.

The pages are clients of the public API like any other: everything they show comes from the
``/v1`` routes. Their code and the browser libraries (``app/static/vendor``, copied from npm by
``scripts/build_assets.py``) ship inside the package and are served under ``/static``, so a
page needs no network beyond the service. They are pages for people, not part of the HTTP
contract: they do not appear in OpenAPI.
"""

from __future__ import annotations

import os
from os import PathLike
from pathlib import Path

from fastapi import APIRouter, FastAPI
from fastapi.responses import FileResponse, Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
"""``app/static``: the pages, their scripts and ``vendor/`` (package data)."""
STATIC_PREFIX = "/static"
REVALIDATE = "no-cache"
"""Page files change with the package under the same URL: browsers keep them but revalidate
(their ETag makes that a 304), unlike chunks and tiles, whose URLs are immutable."""

router = APIRouter(include_in_schema=False)


class PageFiles(StaticFiles):
    """``StaticFiles`` (ETag, If-None-Match -> 304) that asks browsers to revalidate."""

    def file_response(
        self,
        full_path: PathLike[str] | str,
        stat_result: os.stat_result,
        scope: Scope,
        status_code: int = 200,
    ) -> Response:
        """The file (or a 304), with ``Cache-Control: no-cache``."""
        response = super().file_response(full_path, stat_result, scope, status_code)
        response.headers["Cache-Control"] = REVALIDATE
        return response


def _page(name: str) -> FileResponse:
    return FileResponse(STATIC_DIR / name, headers={"Cache-Control": REVALIDATE})


@router.get("/viewer")
async def viewer() -> FileResponse:
    """The 3D viewer: chunks streamed around a flying camera."""
    return _page("viewer.html")


@router.get("/map")
async def world_map() -> FileResponse:
    """The slippy map over the world's tiles."""
    return _page("map.html")


def install(app: FastAPI) -> None:
    """Add the pages and mount their files under ``/static``."""
    app.include_router(router)
    app.mount(STATIC_PREFIX, PageFiles(directory=STATIC_DIR), name="static")
