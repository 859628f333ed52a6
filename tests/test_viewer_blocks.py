"""The viewer's blocks mode (``#...&mesh=blocks``) in a real Chromium against a real server.

It must load block GLBs (``mesh=blocks``) and their textures through the relative URIs the
GLBs carry (every image request answered 200 with a PNG, each material's image decoded at
16 x 16 px), draw textured terrain (told from sky, and from untextured faces by the texels'
contrast), share one material per name across chunks, and log no console error.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from pages_browser import chromium, live_server, undocumented
from test_viewer import (
    HASH_DELAY_MS,
    SKY_RGB,
    TERRAIN_DISTANCE,
    canvas_pixels,
    open_viewer,
    sky_and_terrain,
    wait_complete,
)

from worldgen.formats import block_textures
from worldgen.tools.servers import AppThread

pytestmark = pytest.mark.slow

VIEW = "seed=42&x=40&y=32&z=0&yaw=0&pitch=-40&d=64&mesh=blocks"
"""Above grassland with trees south of the origin, looking north and down at it."""
TEXEL_CONTRAST = 2.5
"""Least median step (sum of the RGB steps, 8-bit) between horizontally neighbouring terrain
pixels. Measured at this view: 5 or 6 with the textures, 0 with their requests refused (the
faces then are their AO grey times the light, flat across a face)."""
BUSY = "the server responded with a status of 503"
"""Chromium's console line for a 503 (the service shedding load, Retry-After): the viewer
waits and asks again, counting it in ``retried``; every other console error fails."""
TEXTURES_SEEN = {"grass_top", "grass_side", "dirt", "stone", "leaves", "wood_side"}
"""Textures this view must have loaded: the grass's top and side, what lies under it, trees."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[AppThread]:
    with live_server(tmp_path_factory.mktemp("viewer-blocks-cache")) as running:
        yield running


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    yield from chromium()


@pytest.fixture
def context(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 640, "height": 400})
    yield context
    context.close()


def texel_contrast(pixels: npt.NDArray[np.uint8]) -> float:
    """Median of the RGB steps between horizontal neighbours that are both terrain."""
    delta = pixels.astype(np.int32) - np.array(SKY_RGB)
    terrain = np.sqrt((delta**2).sum(axis=-1)) > TERRAIN_DISTANCE
    both = terrain[:, 1:] & terrain[:, :-1]
    steps = np.abs(np.diff(pixels.astype(np.int32), axis=1)).sum(axis=-1)
    return float(np.median(steps[both]))


def test_blocks_mode_draws_textured_cubes(context: Any, server: AppThread) -> None:
    images: list[tuple[str, int, str]] = []
    context.on(
        "response",
        lambda r: (
            images.append((r.url, r.status, r.headers.get("content-type", "")))
            if "/textures/" in r.url
            else None
        ),
    )
    page, log = open_viewer(context, server, VIEW)
    state = wait_complete(page)
    counters = state["counters"]
    assert counters["errors"] == 0, counters["lastError"]
    assert counters["withMesh"] > 0
    assert state["world"]["mesh"] == "blocks"
    chunk_requests = [url for _, url in log.requests if "/chunks/" in url]
    assert chunk_requests
    assert all("mesh=blocks" in url for url in chunk_requests)

    # Every texture was asked for by the URIs in the GLBs, answered, and decoded.
    assert images
    for url, status, content_type in images:
        assert (status, content_type) == (200, "image/png"), url
        name = url.rsplit("/", 1)[1].removesuffix(".png")
        assert url.endswith(f"/v1/g/6/textures/{name}.png")
        assert name in block_textures.texture_names()
    loaded = state["blockTextures"]
    requested = {url.rsplit("/", 1)[1].removesuffix(".png") for url, _, _ in images}
    assert requested >= TEXTURES_SEEN
    assert {"grass_top", "grass_side"} <= set(loaded)
    for size in loaded.values():  # every shared material's image decoded
        assert size == {"width": 16, "height": 16}, loaded
    # No NORMAL in the GLBs: flat shading; the _AO levels drawn as vertex colours.
    shading = state["blockShading"]
    assert set(shading) == set(loaded)
    assert all(s == {"vertexColors": True, "flatShading": True} for s in shading.values()), shading

    # Terrain fills the view, and its faces show texels, not flat shades. (A still view is
    # drawn at most every ten draws' time while chunks arrive: draw the final one now.)
    page.evaluate("window.worldgenViewer.setPose({})")
    pixels = canvas_pixels(page)
    _, terrain = sky_and_terrain(pixels)
    assert terrain > 0.8, f"only {terrain:.0%} of the canvas is terrain"
    assert texel_contrast(pixels) > TEXEL_CONTRAST

    # The mode stays in the deep link; nothing but the documented API was asked for.
    page.wait_for_timeout(HASH_DELAY_MS)
    assert "mesh=blocks" in page.evaluate("window.location.hash")
    assert page.evaluate("document.getElementById('mesh').value") == "blocks"
    busy = [error for error in log.errors if BUSY in error]
    assert [error for error in log.errors if BUSY not in error] == []
    assert len(busy) == counters["retried"]
    assert undocumented(log.requests, server.url) == []
