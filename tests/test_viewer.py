"""The 3D viewer (``GET /viewer``) in a real Chromium against a real server.

It must draw terrain (told from sky by pixel statistics), stream chunks around the camera
(new ones load and far ones unload as the camera moves; requests out of range are cancelled),
reuse the browser's HTTP cache, keep its deep link, log no console error, and ask only for
documented API routes.
"""

from __future__ import annotations

import base64
import contextlib
import io
import json
import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest
from conftest import load_script
from pages_browser import PageLog, chromium, live_server, undocumented, watch
from PIL import Image
from playwright.sync_api import Error as PlaywrightError

from worldgen.terrain import World, topdown
from worldgen.tools import horizon
from worldgen.tools.servers import AppThread

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SEED = 42
DISTANCE = 64
"""Blocks of view distance in the tests: about 120 chunks, seconds of cold generation."""
SKY_RGB = (0x9C, 0xC3, 0xE6)  # the page's sky and fog colour
SKY_TOLERANCE = 3  # per channel: the canvas is 8-bit sRGB
TERRAIN_DISTANCE = 24  # a pixel this far (Euclidean RGB) from the sky is terrain
STREAM_TIMEOUT_MS = 180_000  # a cold view on a busy two-core machine
HASH_DELAY_MS = 1_500  # the page writes the hash at most twice a second
MOVE_BLOCKS = 320  # farther than the view distance plus the hysteresis: nothing stays loaded
HOLD_TICKS_MS = 1_000  # ten stream ticks of the page (STREAM_INTERVAL_MS 100)


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[AppThread]:
    with live_server(tmp_path_factory.mktemp("viewer-cache")) as running:
        yield running


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    yield from chromium()


@pytest.fixture
def context(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 640, "height": 400})
    yield context
    context.close()


COMPACT_GLB_QUERY = "compression=meshopt"
"""The query of the smallest GLB the chunk template offers (meshopt, quantized as well)."""


def surface_y(x: int, z: int) -> int:
    """Height of the top solid voxel at block (x, z), from the library."""
    surface = topdown.top_surface(World(SEED, "default"), np.array([x]), np.array([z]))
    return int(surface.height[0, 0])


MAX_IN_FLIGHT = 6
"""The most chunk requests the viewer keeps running at once (Chromium's connections per host)."""


class ChunkRequests:
    """The chunk requests a page has running, from the browser's own network events: each
    from its ``request`` event to its ``requestfinished`` or ``requestfailed``; ``most`` is the
    largest number seen at once."""

    def __init__(self, page: Any) -> None:
        self.running: set[Any] = set()
        self.started = 0
        self.most = 0
        page.on("request", self._start)
        page.on("requestfinished", self.running.discard)
        page.on("requestfailed", self.running.discard)

    def _start(self, request: Any) -> None:
        if CHUNK_ROUTES.fullmatch(request.url):
            self.running.add(request)
            self.started += 1
            self.most = max(self.most, len(self.running))


def open_viewer(
    context: Any, server: AppThread, hash_: str, chunks: list[ChunkRequests] | None = None
) -> tuple[Any, PageLog]:
    """A new page on the viewer at ``hash_``; its chunk requests are counted into a
    :class:`ChunkRequests` appended to ``chunks`` when given."""
    page = context.new_page()
    log = watch(page)
    if chunks is not None:
        chunks.append(ChunkRequests(page))
    page.goto(f"{server.url}/viewer#{hash_}")
    page.wait_for_function("window.worldgenViewer && window.worldgenViewer.state !== undefined")
    return page, log


def wait_complete(page: Any) -> dict[str, Any]:
    page.wait_for_function(
        "window.worldgenViewer.state().counters.complete", timeout=STREAM_TIMEOUT_MS
    )
    state: dict[str, Any] = page.evaluate("window.worldgenViewer.state()")
    return state


def canvas_pixels(page: Any) -> npt.NDArray[np.uint8]:
    """(h, w, 3) uint8 of the WebGL canvas only (no panels), after a fresh frame."""
    page.evaluate("new Promise((done) => requestAnimationFrame(() => requestAnimationFrame(done)))")
    url = page.evaluate("document.querySelector('#scene canvas').toDataURL('image/png')")
    data = base64.b64decode(url.split(",", 1)[1])
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB"))


def sky_and_terrain(pixels: npt.NDArray[np.uint8]) -> tuple[float, float]:
    """Fractions of pixels that are sky, and that are terrain."""
    delta = pixels.astype(np.int32) - np.array(SKY_RGB)
    sky = np.all(np.abs(delta) <= SKY_TOLERANCE, axis=-1)
    terrain = np.sqrt((delta**2).sum(axis=-1)) > TERRAIN_DISTANCE
    return float(sky.mean()), float(terrain.mean())


def test_viewer_draws_terrain_and_streams_around_the_camera(
    context: Any, server: AppThread
) -> None:
    x, z = 400, -200
    y = surface_y(x, z) + 40
    tracked: list[ChunkRequests] = []
    page, log = open_viewer(
        context, server, f"seed={SEED}&x={x}&y={y}&z={z}&pitch=-25&d={DISTANCE}", tracked
    )
    first = wait_complete(page)
    counters = first["counters"]
    assert counters["errors"] == 0, counters["lastError"]
    assert counters["withMesh"] > 0
    assert first["firstTerrainFrameAt"] is not None
    sky, terrain = sky_and_terrain(canvas_pixels(page))
    assert terrain > 0.3, f"only {terrain:.0%} of the canvas is terrain"
    assert 0.01 < sky < 0.7, f"{sky:.0%} of the canvas is sky (pitch -25 shows some)"

    # The loaded chunks are exactly the columns in range, in the band around the camera.
    before = set(page.evaluate("window.worldgenViewer.loadedKeys()"))
    for key in before:
        cx, _, cz = map(int, key.split(","))
        assert math.hypot((cx + 0.5) * 32 - x, (cz + 0.5) * 32 - z) <= DISTANCE + 32

    # Fly away: everything old unloads (geometry disposed), new chunks load.
    page.evaluate(
        f"window.worldgenViewer.setPose({{x: {x + MOVE_BLOCKS}}});window.worldgenViewer.streamNow()"
    )
    moved = wait_complete(page)
    after = set(page.evaluate("window.worldgenViewer.loadedKeys()"))
    assert after
    assert not after & before
    assert moved["counters"]["unloaded"] >= len(before)
    # Nothing left in GPU memory but what the loaded chunks hold (terrain, water, tree kinds).
    assert moved["geometries"] <= moved["sceneGeometries"]

    # The deep link follows the camera and brings a new page back to the same place.
    page.wait_for_timeout(HASH_DELAY_MS)
    link = page.evaluate("window.location.hash")
    assert f"x={x + MOVE_BLOCKS}.0" in link
    assert f"seed={SEED}" in link
    again, again_log = open_viewer(context, server, link[1:])
    pose = again.evaluate("window.worldgenViewer.state().pose")
    assert pose == pytest.approx({"x": x + MOVE_BLOCKS, "y": y, "z": z, "yaw": 0, "pitch": -25})

    # Same place, same browser: the chunks come from its HTTP cache (immutable URLs).
    cached = wait_complete(again)
    assert cached["browserCache"] >= 0.9 * cached["counters"]["received"]
    assert cached["wireBytes"] < 0.1 * moved["wireBytes"]

    for each in (log, again_log):
        assert each.errors == []
        assert undocumented(each.requests, server.url) == []
    # The most compact GLB the templates offer: meshopt (quantized).
    chunk_requests = [url for _, url in log.requests if "/chunks/" in url]
    assert chunk_requests
    assert all(url.endswith(f".glb?{COMPACT_GLB_QUERY}") for url in chunk_requests)
    assert first["counters"]["meshopt"] > 0  # GLBs that required EXT_meshopt_compression
    # A cold view of over a hundred chunks, streamed, flown away and streamed again: never more
    # than six chunk requests running at once, as the browser saw them.
    (requests,) = tracked
    assert requests.started == len(chunk_requests) > 100
    assert 1 < requests.most <= MAX_IN_FLIGHT
    assert not requests.running


def test_requests_out_of_range_are_cancelled(context: Any, server: AppThread) -> None:
    # Chunk requests are held (not answered) until the camera has jumped away, so they are
    # surely in flight when they fall out of range: a fast server would otherwise answer some
    # or all of them first, and the page could only throw the bodies away.
    held: list[Any] = []
    hold = held.append
    context.route(CHUNK_ROUTES, hold)
    try:
        page, log = open_viewer(context, server, f"seed={SEED}&x=-3000&y=60&z=3000&d={DISTANCE}")
        page.wait_for_function(
            f"window.worldgenViewer.state().counters.inFlight >= {MAX_IN_FLIGHT}"
        )
        # Nothing is answered, so every chunk request asked for is still running: the page
        # keeps six, however many stream ticks pass while more chunks are missing.
        page.wait_for_timeout(HOLD_TICKS_MS)
        assert len(held) == MAX_IN_FLIGHT
        assert page.evaluate("window.worldgenViewer.state().counters.missing") > 0
        # In one task: no response can arrive between reading the count and the jump.
        in_flight = page.evaluate(
            """() => {
              const viewer = window.worldgenViewer;
              const count = viewer.state().counters.inFlight;
              viewer.setPose({x: 3000});
              viewer.streamNow();
              return count;
            }"""
        )
        # Each was aborted, or (its body already in) parsed and thrown away.
        page.wait_for_function(
            "(({aborted, discarded}) => aborted + discarded)(window.worldgenViewer.state()"
            f".counters) >= {in_flight}"
        )
        assert page.evaluate("window.worldgenViewer.state().counters.aborted") > 0
    finally:
        context.unroute(CHUNK_ROUTES, hold)
        for route in held:  # the aborted ones are gone: continuing them fails, as it should
            with contextlib.suppress(PlaywrightError):
                route.continue_()
    wait_complete(page)
    assert all(
        int(key.split(",")[0]) > 0 for key in page.evaluate("window.worldgenViewer.loadedKeys()")
    )
    assert log.errors == []


def test_the_pixel_statistics_tell_sky_from_terrain(context: Any, server: AppThread) -> None:
    # Looking up from high above the terrain: nothing but sky, which the test must see.
    page, log = open_viewer(context, server, f"seed={SEED}&x=0&y=370&z=0&pitch=60&d={DISTANCE}")
    wait_complete(page)
    sky, terrain = sky_and_terrain(canvas_pixels(page))
    assert sky > 0.99
    assert terrain == 0.0
    assert log.errors == []


CHUNK_ROUTES = re.compile(r".*/chunks/.*")
"""Playwright route pattern of every chunk URL (LOD 0 and LOD k)."""
WATER_BLUE_MARGIN = 40
"""A pixel is water when its blue exceeds its red by this much: the water material (48, 92, 180)
over any bottom is blue, while grass, dirt, stone, sand and snow are not (sky is out of view
when looking straight down)."""
SEA_VIEW = (-344, 8)
"""Block (x, z) of seed 42 with open water at least 6 deep for 96 blocks around (from the
library's top-down surface)."""
LAND_VIEW = (96, -160)
"""Block (x, z) of seed 42 with dry land for 96 blocks around."""


DRAWN_POLLS = 50
"""Looks at the canvas, 100 ms apart, for the last arrived chunks to be drawn (the page draws
on demand, at most ten times a second)."""


def water_fraction(pixels: npt.NDArray[np.uint8]) -> float:
    """Fraction of pixels that are water-coloured (the sky is blue too: not counted)."""
    channels = pixels.astype(np.int32)
    sky = np.all(np.abs(channels - np.array(SKY_RGB)) <= SKY_TOLERANCE, axis=-1)
    return float(((channels[..., 2] - channels[..., 0] > WATER_BLUE_MARGIN) & ~sky).mean())


def drawn_ground(page: Any) -> npt.NDArray[np.uint8]:
    """The canvas once no sky shows any more (the camera looks straight down)."""
    for _ in range(DRAWN_POLLS):
        pixels = canvas_pixels(page)
        if sky_and_terrain(pixels)[0] < 0.01:
            return pixels
        page.wait_for_timeout(100)
    raise AssertionError(f"sky still shows looking down: {sky_and_terrain(pixels)[0]:.0%}")


@pytest.mark.parametrize(("where", "wet"), [(SEA_VIEW, True), (LAND_VIEW, False)])
def test_the_pixel_statistics_tell_water_from_land(
    context: Any, server: AppThread, where: tuple[int, int], wet: bool
) -> None:
    x, z = where
    world = World(SEED, "default")
    surface = topdown.top_surface(world, np.arange(x - 96, x + 97, 8), np.arange(z - 96, z + 97, 8))
    assert bool((surface.water_depth >= 6).all()) if wet else bool((surface.water_depth == 0).all())
    y = max(surface_y(x, z), world.config.sea_level) + 30
    page, log = open_viewer(
        context, server, f"seed={SEED}&x={x}&y={y}&z={z}&pitch=-89&d={DISTANCE}"
    )
    wait_complete(page)
    water = water_fraction(drawn_ground(page))
    if wet:
        assert water > 0.8, f"only {water:.0%} of the view over the sea is water"
    else:
        assert water < 0.05, f"{water:.0%} of the view over dry land is water-coloured"
    assert log.errors == []


def test_a_bad_seed_in_the_link_is_reported_not_loaded(context: Any, server: AppThread) -> None:
    page, log = open_viewer(context, server, "seed=9223372036854775808&d=64")
    assert "64-bit integer" in page.locator("#message").inner_text()
    assert page.evaluate("window.worldgenViewer.state().counters.requested") == 0
    assert log.errors == []


LOD_DISTANCE = 512
"""Blocks of view distance of the LOD tests: levels 0, 1 and 2 (160 columns)."""
LOD_CHUNK_URL = re.compile(
    r"/v1/g/[0-9]+/worlds/default@2/42/lod/([0-9])/chunks/(-?[0-9]+)/(-?[0-9]+)/(-?[0-9]+)\.glb"
)


def test_the_page_lays_out_lod_rings_by_the_documented_rule(
    context: Any, server: AppThread
) -> None:
    # horizon.js and worldgen.tools.horizon are one rule written twice: the same columns at the
    # same levels, the same faces with a finer neighbour.
    page, log = open_viewer(context, server, "seed=9223372036854775808&d=64")  # loads nothing
    page.wait_for_function("window.worldgenViewer.layout !== undefined")
    for x, z, radius in [(0, 0, 4096), (1000, -77, 4096), (-5003, 2049, 1500), (31, 33, 300)]:
        rings = horizon.squares(x, z, radius)
        expected = {
            (*c, tuple(horizon.finer_faces(rings, c))) for c in horizon.columns(x, z, radius)
        }
        laid = page.evaluate(f"window.worldgenViewer.layout({x}, {z}, {radius})")
        assert {(lod, cx, cz, tuple(faces)) for lod, cx, cz, faces in laid} == expected
    assert log.errors == []


def without_templates(*names: str) -> Any:
    """A route handler answering ``/v1/info`` without the templates ``names``: a service that
    does not offer those resources."""

    def handle(route: Any) -> None:
        document = route.fetch().json()
        for name in names:
            document["templates"].pop(name)
        route.fulfill(json=document)

    return handle


@pytest.mark.parametrize("index", ["batch", "regions"])
def test_lod_rings_load_and_show_transitions_where_the_neighbour_is_finer(
    context: Any, server: AppThread, index: str
) -> None:
    if index == "regions":  # a service without the column batch: the page asks for regions
        context.route("**/v1/info", without_templates("columns"))
    x, z = 400, -200
    y = surface_y(x, z) + 60
    try:
        page, log = open_viewer(
            context, server, f"seed={SEED}&x={x}&y={y}&z={z}&pitch=-20&d={LOD_DISTANCE}"
        )
        state = wait_complete(page)
    finally:
        context.unroute("**/v1/info")
    assert state["indexMode"] == index
    counters = state["counters"]
    assert state["rings"]
    assert counters["errors"] == 0, counters["lastError"]
    assert {int(k) for k, v in counters["lodLoaded"].items() if v > 0} == {0, 1, 2}
    assert log.errors == []
    assert undocumented(log.requests, server.url) == []
    # Every LOD chunk asked for is in a column of the layout at the camera, at its level.
    rings = horizon.squares(x, z, LOD_DISTANCE)
    layout = set(horizon.columns(x, z, LOD_DISTANCE))
    lod_urls = [m.groups() for _, url in log.requests if (m := LOD_CHUNK_URL.search(url))]
    assert lod_urls
    for lod, cx, _, cz in lod_urls:
        assert (int(lod), int(cx), int(cz)) in layout
    # The client rule: transition nodes shown and morph weights 1 exactly on the faces whose
    # neighbour is one level finer; some chunk shows one.
    shown = 0
    for chunk in page.evaluate("window.worldgenViewer.transitions()"):
        level, coords = chunk["key"].split("/")
        cx, _, cz = map(int, coords.split(","))
        finer = set(horizon.finer_faces(rings, (int(level), cx, cz)))
        assert set(chunk["shown"]) == finer & set(chunk["parts"])
        for face, weights in chunk["weights"].items():
            assert weights == [1 if face in finer else 0] * len(weights), (chunk["key"], face)
        shown += len(chunk["shown"])
    assert shown > 0
    assert state["indexRequests"] > 0
    assert state["indexFailures"] == 0
    posts = [url for method, url in log.requests if method == "POST" and "/columns" in url]
    regions = [url for _, url in log.requests if "/columns/regions/" in url]
    if index == "batch":  # the columns of one pass in one POST, no region
        assert (len(posts), regions) == (state["indexRequests"], [])
        assert len(posts) <= 3
    else:
        assert (posts, len(regions)) == ([], state["indexRequests"])


def test_without_lod_templates_the_page_shows_lod_0(context: Any, server: AppThread) -> None:
    # Feature detection: the same page on a service whose /v1/info lists no LOD or column
    # template asks only for LOD-0 chunks (a view beyond 1,024 blocks is cut to 1,024).
    page = context.new_page()
    log = watch(page)
    lod_templates = ("lod_chunk", "column", "column_region", "columns", "heights")
    page.route("**/v1/info", without_templates(*lod_templates))
    page.goto(f"{server.url}/viewer#seed={SEED}&x=0&y=90&z=0&d=4096")
    page.wait_for_function("window.worldgenViewer && window.worldgenViewer.state !== undefined")
    page.wait_for_function("window.worldgenViewer.state().counters.received >= 10")
    state = page.evaluate("window.worldgenViewer.state()")
    assert not state["rings"]
    assert state["world"]["distance"] == 1024
    assert not any("/lod/" in url for _, url in log.requests)
    assert log.errors == []


def test_vendored_libraries_are_the_locked_versions() -> None:
    # app/static/vendor is copied from web/node_modules by scripts/build_assets.py: the files
    # the service ships must be the versions web/package-lock.json pins.
    lock = json.loads((ROOT / "web" / "package-lock.json").read_text())
    versions = {name: entry["version"] for name, entry in lock["packages"].items() if name}
    vendor = ROOT / "app" / "static" / "vendor"
    three = (vendor / "three" / "three.core.js").read_text()
    assert f"REVISION = '{versions['node_modules/three'].split('.')[1]}'" in three
    leaflet = (vendor / "leaflet" / "leaflet.js").read_text()[:200]
    assert f"Leaflet {versions['node_modules/leaflet']}," in leaflet
    swagger_ui = (vendor / "swagger-ui" / "swagger-ui-bundle.js").read_text()
    assert f'PACKAGE_VERSION:"{versions["node_modules/swagger-ui-dist"]}"' in swagger_ui
    redoc = (vendor / "redoc" / "redoc.standalone.js").read_text()
    assert f'" ReDoc Version: ","{versions["node_modules/redoc"]}"' in redoc
    builder = load_script("build_assets")
    assert sorted(builder.FILES.values()) == sorted(
        str(path.relative_to(vendor)) for path in vendor.rglob("*") if path.is_file()
    )
