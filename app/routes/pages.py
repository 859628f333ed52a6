"""The service's own pages: the front door (``GET /``), the 3D viewer (``/viewer``, three.js),
the map (``/map``, Leaflet), the API reference (``/docs``, Swagger UI; ``/redoc``, ReDoc), and
their files.

The pages are clients of the public API like any other: everything they show comes from the
``/v1`` routes and ``/openapi.json``. Their code and the browser libraries (``app/static/vendor``,
copied from npm by ``scripts/build_assets.py``) ship inside the package and are served under
``/static``, so a page needs no network beyond the service: FastAPI's own ``/docs`` and
``/redoc`` load their scripts, stylesheet, icon and fonts from CDNs and are blank offline, so the
app turns them off and these take their place. They are pages for people, not part of the HTTP
contract: they do not appear in OpenAPI. Each answers GET and HEAD.
"""

from __future__ import annotations

import os
from os import PathLike
from pathlib import Path

from fastapi import APIRouter, FastAPI, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import FileResponse, HTMLResponse, Response
from starlette.staticfiles import StaticFiles
from starlette.types import Scope

STATIC_DIR = Path(__file__).resolve().parent.parent / "static"
"""``app/static``: the pages, their scripts and ``vendor/`` (package data)."""
STATIC_PREFIX = "/static"
VENDOR_URL = f"{STATIC_PREFIX}/vendor"
REVALIDATE = "no-cache"
"""Page files change with the package under the same URL: browsers keep them but revalidate
(their ETag makes that a 304), unlike chunks and tiles, whose URLs are immutable."""
NO_ICON = "data:,"
"""The pages' icon: empty and inline, so the browser asks nobody for one."""
PAGE_METHODS = ["GET", "HEAD"]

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


def _generated(page: HTMLResponse) -> HTMLResponse:
    page.headers["Cache-Control"] = REVALIDATE
    return page


@router.api_route("/", methods=PAGE_METHODS)
async def home() -> FileResponse:
    """The front door: what the service is, and the way to its pages and documents."""
    return _page("index.html")


@router.api_route("/viewer", methods=PAGE_METHODS)
async def viewer() -> FileResponse:
    """The 3D viewer: chunks streamed around a flying camera."""
    return _page("viewer.html")


@router.api_route("/map", methods=PAGE_METHODS)
async def world_map() -> FileResponse:
    """The slippy map over the world's tiles."""
    return _page("map.html")


@router.api_route("/docs", methods=PAGE_METHODS)
async def swagger_ui(request: Request) -> HTMLResponse:
    """The API reference in Swagger UI (operations can be tried from the page)."""
    return _generated(
        get_swagger_ui_html(
            openapi_url=request.app.openapi_url,
            title=f"{request.app.title} API: Swagger UI",
            swagger_js_url=f"{VENDOR_URL}/swagger-ui/swagger-ui-bundle.js",
            swagger_css_url=f"{VENDOR_URL}/swagger-ui/swagger-ui.css",
            swagger_favicon_url=NO_ICON,
        )
    )


@router.api_route("/redoc", methods=PAGE_METHODS)
async def redoc(request: Request) -> HTMLResponse:
    """The API reference in ReDoc (one long page to read). Its bundle is vendored with the one
    URL it would fetch from a CDN, its menu's logo, made inline (``scripts/build_assets.py``)."""
    return _generated(
        get_redoc_html(
            openapi_url=request.app.openapi_url,
            title=f"{request.app.title} API: ReDoc",
            redoc_js_url=f"{VENDOR_URL}/redoc/redoc.standalone.js",
            redoc_favicon_url=NO_ICON,
            with_google_fonts=False,
        )
    )


def install(app: FastAPI) -> None:
    """Add the pages and mount their files under ``/static``. The app is made with FastAPI's
    ``docs_url`` and ``redoc_url`` set to ``None``: ``/docs`` and ``/redoc`` are these."""
    app.include_router(router)
    app.mount(STATIC_PREFIX, PageFiles(directory=STATIC_DIR), name="static")
