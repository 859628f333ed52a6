"""Where a benchmark's URLs come from: the service's entry points, as for any of its clients.

``/v1/info`` gives the generator, the limits and the templates (``descriptor`` among them);
the descriptor of one world (``GET`` of that template filled with the seed and the preset)
resolves the preset's alias to its pinned name and gives the world's templates, whose
variables are then filled per request (RFC 6570, ``uritemplate``)::

    info, world = describe(client, 42, "default")
    uritemplate.expand(world["templates"]["chunk"], cx=3, cy=0, cz=-7, format="glb")
    # '/v1/g/6/worlds/default@2/42/chunks/3/0/-7.glb'

A server whose ``/v1/info`` lists no templates predates the versioned URLs: the benchmarks
refuse it rather than guess its URLs.
"""

from __future__ import annotations

from typing import Any

import httpx
import uritemplate


def info(client: httpx.Client) -> dict[str, Any]:
    """``/v1/info``; ``RuntimeError`` when it lists no descriptor template."""
    document: dict[str, Any] = client.get("/v1/info").raise_for_status().json()
    if "descriptor" not in document.get("templates", {}):
        raise RuntimeError(
            f"{client.base_url}: /v1/info lists no URL templates (a server before the "
            "versioned URLs): nothing to fill in"
        )
    return document


def describe(
    client: httpx.Client, seed: int, preset: str = "default"
) -> tuple[dict[str, Any], dict[str, Any]]:
    """``/v1/info`` and the descriptor of world (``seed``, ``preset``)."""
    found = info(client)
    url = uritemplate.expand(found["templates"]["descriptor"], seed=seed, preset=preset)
    world: dict[str, Any] = client.get(url).raise_for_status().json()
    return found, world
