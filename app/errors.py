"""Errors as RFC 9457 ``application/problem+json``, with statuses from one table.

The library raises exceptions from :mod:`worldgen.errors`; this module maps each class to an
HTTP status in :data:`STATUS_BY_ERROR` (the most specific class wins), and turns framework
errors (validation, unknown routes, wrong methods) into the same shape. No input reaches a 500
but a bug; a 500 still answers with a problem document and is logged with its traceback.

A problem document::

    {"type": "urn:worldgen:problem:chunk-out-of-bounds", "title": "Chunk out of bounds",
     "status": 422, "detail": "chunk cy=99 lies outside the world: ...", "parameter": "cy",
     "instance": "/v1/worlds/42/chunks/0/99/0.glb"}
"""

from __future__ import annotations

import logging
import re
from collections.abc import Mapping
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException

from app.urls import GENERATORS_SERVED, NOT_CACHED, SHORT_LIVED
from app.world_ref import Redirect
from worldgen import errors

log = logging.getLogger("app.errors")

PROBLEM_JSON = "application/problem+json"

STATUS_BY_ERROR: dict[type[errors.WorldgenError], int] = {
    errors.ChunkOutOfBounds: 422,
    errors.InvalidConfig: 422,
    errors.InvalidArgumentValue: 422,
    errors.InvalidArgumentType: 422,
    errors.UnknownPreset: 404,
    errors.UnknownWorld: 404,
    errors.UnknownFormat: 404,
    errors.UnknownGenerator: 404,
    errors.UnknownNoiseFamily: 404,
    errors.UnknownTexture: 404,
    errors.InvalidRequest: 422,
    errors.Overloaded: 503,
    errors.StoreError: 503,
    errors.WorldgenError: 500,
}
"""Library error class -> HTTP status; looked up along the exception's MRO."""
STORE_UNAVAILABLE = "a storage tier of the service is unavailable: try again shortly"
"""The detail of every ``StoreError`` a client sees: the error's own message names the tier
and its address (redacted: ``world index redis://:***@10.0.0.5:6379/0``), which is for the
operator's log, not for anonymous clients."""


class Problem(BaseModel):
    """An RFC 9457 problem document."""

    type: str = Field(description="A URI naming the kind of problem.")
    title: str = Field(description="A short summary of the kind of problem.")
    status: int = Field(description="The HTTP status code.")
    detail: str = Field(description="What went wrong with this request, and what is allowed.")
    parameter: str | None = Field(None, description="The offending parameter, when there is one.")
    instance: str | None = Field(None, description="The request path.")
    errors: list[dict[str, Any]] | None = Field(
        None, description="Every validation failure (for malformed parameters or bodies)."
    )


PROBLEM_RESPONSE: dict[str, Any] = {
    "model": Problem,
    "content": {PROBLEM_JSON: {"schema": {"$ref": "#/components/schemas/Problem"}}},
}


def _slug(name: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", "-", name).lower()


def _title(name: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", " ", name).capitalize()


def problem_response(
    status: int,
    kind: str,
    detail: str,
    *,
    request: Request | None = None,
    instance: str | None = None,
    parameter: str | None = None,
    extra: dict[str, Any] | None = None,
    headers: Mapping[str, str] | None = None,
) -> JSONResponse:
    """A problem+json response; ``kind`` is a CamelCase name such as ``ChunkOutOfBounds``.

    ``instance`` is the request path (default: that of ``request``, if given).
    """
    body: dict[str, Any] = {
        "type": f"urn:worldgen:problem:{_slug(kind)}",
        "title": _title(kind),
        "status": status,
        "detail": detail,
    }
    if parameter is not None:
        body["parameter"] = parameter
    if instance is None and request is not None:
        instance = request.url.path
    if instance is not None:
        body["instance"] = instance
    body.update(extra or {})
    return JSONResponse(body, status_code=status, media_type=PROBLEM_JSON, headers=headers)


def status_of(error: errors.WorldgenError) -> int:
    """The HTTP status of a library error, by the most specific class in the table."""
    for cls in type(error).__mro__:
        if cls in STATUS_BY_ERROR:
            return STATUS_BY_ERROR[cls]
    return 500


def public_detail(error: errors.WorldgenError) -> str:
    """What a client is told of ``error``: its message, but for a store's failure, which is
    logged (as a warning) and answered with :data:`STORE_UNAVAILABLE`."""
    if isinstance(error, errors.StoreError):
        log.warning("store failure answered with %s: %s", status_of(error), error)
        return STORE_UNAVAILABLE
    return str(error)


def problem_of(error: errors.WorldgenError) -> dict[str, Any]:
    """The problem document of a library error (for batch frames, which have no request)."""
    status = status_of(error)
    body: dict[str, Any] = {
        "type": f"urn:worldgen:problem:{_slug(type(error).__name__)}",
        "title": _title(type(error).__name__),
        "status": status,
        "detail": public_detail(error),
    }
    parameter = getattr(error, "parameter", None)
    if parameter is not None:
        body["parameter"] = parameter
    return body


def library_error_response(error: errors.WorldgenError, instance: str) -> JSONResponse:
    """The problem response of a library error raised while answering the path ``instance``
    (``Retry-After`` on ``Overloaded``; unexpected 5xx logged with the traceback)."""
    status = status_of(error)
    headers = None
    extra = None
    if isinstance(error, errors.Overloaded):
        headers = {"Retry-After": str(max(1, round(error.retry_after)))}
    if isinstance(error, errors.UnknownGenerator):
        # Another replica behind the same edge may serve it: never cached.
        headers = {"Cache-Control": NOT_CACHED}
        extra = {"generators": list(GENERATORS_SERVED)}
    if status >= 500 and not isinstance(error, errors.Overloaded | errors.StoreError):
        log.exception("library error answered with %s", status, exc_info=error)
    return problem_response(
        status,
        type(error).__name__,
        public_detail(error),
        instance=instance,
        parameter=getattr(error, "parameter", None),
        extra=extra,
        headers=headers,
    )


def redirect_problem(location: str, detail: str, instance: str) -> JSONResponse:
    """The 308 to ``location`` with a problem document saying why; short-lived (what it
    points at may change with the next version: an alias moving)."""
    return problem_response(
        308,
        "Redirect",
        f"{detail}: {location}",
        instance=instance,
        headers={"Location": location, "Cache-Control": SHORT_LIVED},
    )


def install(app: FastAPI) -> None:
    """Register the handlers that make every error a problem document (``app.contract``
    documents them so)."""

    @app.exception_handler(errors.WorldgenError)
    async def library_error(request: Request, error: errors.WorldgenError) -> JSONResponse:
        return library_error_response(error, request.url.path)

    @app.exception_handler(Redirect)
    async def redirect(request: Request, answer: Redirect) -> JSONResponse:
        return redirect_problem(answer.location, answer.detail, request.url.path)

    @app.exception_handler(RequestValidationError)
    async def validation_error(request: Request, error: RequestValidationError) -> JSONResponse:
        failures = [
            {
                "parameter": ".".join(str(part) for part in failure["loc"][1:])
                or failure["loc"][0],
                "in": failure["loc"][0],
                "message": failure["msg"],
            }
            for failure in error.errors()
        ]
        first = failures[0] if failures else {"parameter": None, "message": "invalid request"}
        return problem_response(
            422,
            "InvalidParameter",
            f"{first['parameter']}: {first['message']}",
            request=request,
            parameter=str(first["parameter"]) if first["parameter"] is not None else None,
            extra={"errors": failures},
        )

    @app.exception_handler(HTTPException)
    async def http_error(request: Request, error: HTTPException) -> JSONResponse:
        kind = {404: "NotFound", 405: "MethodNotAllowed", 413: "ContentTooLarge"}.get(
            error.status_code, "HttpError"
        )
        return problem_response(
            error.status_code, kind, str(error.detail), request=request, headers=error.headers
        )

    @app.exception_handler(Exception)
    async def unexpected_error(request: Request, error: Exception) -> JSONResponse:
        log.exception("unexpected error", exc_info=error)
        return problem_response(
            500, "InternalError", "an unexpected error occurred", request=request
        )
