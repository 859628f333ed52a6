"""Work for a client that has gone is let go: :func:`while_connected`.

A GET of a tile, a map or a noise texture may wait seconds for background work, and a map
client cancels the tile requests of a view panned away. Starlette goes on awaiting the handler
of a request whose client has gone (it would notice only when it writes the response), so the
work would be done for nobody. :func:`while_connected` awaits the work and, beside it, the
connection's next ASGI message: an ``http.disconnect`` ends the wait with :class:`ClientGone`,
and the service's board cancels the work if nobody else waits for it and it has not started
(``worldgen.service.work``); work already running finishes and is stored. The handler
installed by :func:`install` answers 499 (nginx's "client closed request"), which nobody
reads, so that the metrics count such requests apart.
"""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import Coroutine
from typing import Any, TypeVar

from fastapi import FastAPI, Request, Response

T = TypeVar("T")

CLIENT_CLOSED_REQUEST = 499


class ClientGone(Exception):
    """The client closed its connection before its answer was ready."""


async def while_connected(request: Request, work: Coroutine[Any, Any, T]) -> T:
    """``await work``, unless the client of ``request`` disconnects first: then ``work`` is
    cancelled and :class:`ClientGone` raised. For requests without a body (GET, HEAD)."""
    answer = asyncio.ensure_future(work)
    gone = asyncio.ensure_future(_disconnected(request))
    try:
        await asyncio.wait((answer, gone), return_when=asyncio.FIRST_COMPLETED)
    finally:
        gone.cancel()
        if not answer.done():
            answer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await answer
    if answer.cancelled():
        raise ClientGone
    return answer.result()


async def _disconnected(request: Request) -> None:
    """Return once the connection of ``request`` is closed (its empty body is passed over)."""
    while (await request.receive())["type"] != "http.disconnect":
        pass


def install(app: FastAPI) -> None:
    """Answer :class:`ClientGone` with a bodiless 499."""

    @app.exception_handler(ClientGone)
    async def client_gone(request: Request, error: ClientGone) -> Response:
        return Response(status_code=CLIENT_CLOSED_REQUEST)
