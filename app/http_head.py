"""uvicorn's httptools protocol with the request head bounded.

llhttp, under httptools, bounds nothing: a header line that never ends is buffered for as long
as the client sends it (four connections sending 64 MB each grew a worker by 300 MB), and
uvicorn's ``h11_max_incomplete_event_size`` applies to its h11 protocol only.
:class:`BoundedHttpToolsProtocol` counts the bytes a connection sends while a request's head is
incomplete; past :data:`app.limits.MAX_HEAD_BYTES` it answers 431 with a problem document and
closes the connection, so a connection holds at most that plus one read (asyncio reads at most
256 KiB at once). A head that completes within bounds goes on to the application, whose
:class:`app.limits.HeaderLimits` judges its fields.

``worldgen serve`` uses it (``app.serve.http_options``); uvicorn takes a protocol class as its
``http`` setting, and httptools' parser calls ``on_headers_complete`` and
``on_message_complete`` on it, the two callbacks this class extends.
"""

from __future__ import annotations

from uvicorn.protocols.http.httptools_impl import HttpToolsProtocol

from app.errors import PROBLEM_JSON, problem_response
from app.limits import MAX_HEAD_BYTES

_STATUS_LINE = b"HTTP/1.1 431 Request Header Fields Too Large\r\n"
_BODY = bytes(
    problem_response(
        431,
        "RequestHeaderFieldsTooLarge",
        f"a request's line and header fields are at most {MAX_HEAD_BYTES} bytes",
    ).body
)


class BoundedHttpToolsProtocol(HttpToolsProtocol):
    """httptools' protocol that refuses a request head longer than ``MAX_HEAD_BYTES``."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._in_head = True
        self._head_bytes = 0

    def data_received(self, data: bytes) -> None:
        """Parse ``data``; refuse the request if its head is still incomplete past the bound."""
        if self._in_head:
            self._head_bytes += len(data)
        super().data_received(data)
        if self._in_head and self._head_bytes > MAX_HEAD_BYTES and not self.transport.is_closing():
            self._refuse()

    def on_headers_complete(self) -> None:
        """The head is complete: the body is not counted."""
        self._in_head = False
        self._head_bytes = 0
        super().on_headers_complete()

    def on_message_complete(self) -> None:
        """The request is complete: what follows is the next request's head."""
        super().on_message_complete()
        self._in_head = True

    def _refuse(self) -> None:
        """Answer 431 and close the connection (nothing more of it is read)."""
        lines = [_STATUS_LINE]
        lines += [
            name + b": " + value + b"\r\n" for name, value in self.server_state.default_headers
        ]
        lines += [
            b"content-type: " + PROBLEM_JSON.encode() + b"\r\n",
            b"content-length: " + str(len(_BODY)).encode() + b"\r\n",
            b"connection: close\r\n\r\n",
            _BODY,
        ]
        self.logger.warning("Request head over %d bytes refused.", MAX_HEAD_BYTES)
        self.transport.write(b"".join(lines))
        self.transport.close()
