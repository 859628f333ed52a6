"""Bounds on requests, so no request can make the service buffer without limit.

The head, as sent: at most :data:`MAX_HEAD_BYTES` are read before a request's headers are
complete (the HTTP protocol, ``app.serve.http_options``: the connection is answered 431 and
closed beyond). Its fields, as parsed (:class:`HeaderLimits`, 431 problem+json): at most
:data:`MAX_HEADERS` of them, each name and value together at most :data:`MAX_FIELD_BYTES`,
all together at most :data:`MAX_HEADER_BYTES`. The body (:class:`BodySizeLimit`, 413).

The field bounds are Apache httpd's defaults (``LimitRequestFields`` 100,
``LimitRequestFieldSize`` 8190) and above nginx's (``large_client_header_buffers 4 8k``), so a
request that passed either proxy passes here: browsers send 10 to 20 fields and a few KB.
"""

from __future__ import annotations

from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.errors import problem_response

MAX_HEADERS = 100
"""Header fields in one request at most."""
MAX_FIELD_BYTES = 8 * 1024
"""Bytes of one header field's name and value at most: an If-None-Match of a hundred ETags."""
MAX_HEADER_BYTES = 32 * 1024
"""Bytes of all header fields' names and values at most."""
MAX_HEAD_BYTES = 64 * 1024
"""Bytes read of a request's head (request line, fields, line ends) before it is complete:
room for the largest head the field bounds allow, with a long URL."""


class HeaderLimits:
    """Refuse requests with too many or too large header fields with 431."""

    def __init__(
        self,
        app: ASGIApp,
        *,
        max_headers: int = MAX_HEADERS,
        max_field_bytes: int = MAX_FIELD_BYTES,
        max_header_bytes: int = MAX_HEADER_BYTES,
    ) -> None:
        self.app = app
        self.max_headers = max_headers
        self.max_field_bytes = max_field_bytes
        self.max_header_bytes = max_header_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            excess = self.excess(scope["headers"])
            if excess is not None:
                response = problem_response(431, "RequestHeaderFieldsTooLarge", excess)
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)

    def excess(self, headers: list[tuple[bytes, bytes]]) -> str | None:
        """What is too large about ``headers`` (for the problem's detail), or None."""
        if len(headers) > self.max_headers:
            return f"at most {self.max_headers} header fields, got {len(headers)}"
        total = 0
        for name, value in headers:
            size = len(name) + len(value)
            if size > self.max_field_bytes:
                spelt = name[:40].decode("latin-1")
                return (
                    f"a header field is at most {self.max_field_bytes} bytes, name and value; "
                    f"{spelt} has {size}"
                )
            total += size
        if total > self.max_header_bytes:
            return f"header fields are at most {self.max_header_bytes} bytes together, got {total}"
        return None


class BodySizeLimit:
    """Refuse bodies over ``max_bytes`` with 413: by Content-Length, or while reading."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self._detail = f"request bodies are limited to {max_bytes} bytes"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and (not declared.isdigit() or int(declared) > self.max_bytes):
            await self._refuse(scope, receive, send)
            return
        received = 0

        async def counted() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    # Raised inside the app's body parsing, which lets HTTPExceptions through
                    # to the problem+json handler.
                    raise HTTPException(413, self._detail)
            return message

        await self.app(scope, counted, send)

    async def _refuse(self, scope: Scope, receive: Receive, send: Send) -> None:
        response = problem_response(413, "ContentTooLarge", self._detail)
        await response(scope, receive, send)
