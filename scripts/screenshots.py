"""Screenshots of the service's pages for the README and docs/, and the viewer's measured figures.

    python scripts/screenshots.py viewer   # docs/viewer.png; first frame, complete view, MB
    python scripts/screenshots.py horizon  # docs/horizon.png: the same at 4,096 blocks, LOD rings
    python scripts/screenshots.py blocks   # docs/viewer-blocks.png: the blocks mode, textured
    python scripts/screenshots.py map      # docs/mappage.png

Starts the service (uvicorn, a fresh disk cache in a temporary directory) and drives the
system's Chromium through Playwright, as the page tests do. The viewer is measured twice at a
512-block view (``horizon``: 4,096 blocks, which needs the LOD chunk routes): cold (nothing
generated yet) and warm (the server's cache filled, a new browser profile); times are from
navigation start, bytes as the browser received them.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import tempfile
import time
from typing import Any

from playwright.sync_api import Browser, ViewportSize, sync_playwright

from app.main import create_app
from app.settings import Settings
from worldgen.tools.servers import AppThread

ROOT = pathlib.Path(__file__).resolve().parents[1]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
VIEWPORT: ViewportSize = {"width": 1280, "height": 720}
VIEW = "seed=42&x=430&y=75&z=840&yaw=25&pitch=-12&d=512"
"""On the south coast of the map in docs/map.png, looking north-north-east to its peaks."""
HORIZON_VIEW = "seed=42&x=430&y=160&z=840&yaw=25&pitch=-8&d=4096"
"""The same place from higher up, seeing 4,096 blocks with LOD rings."""
BLOCKS_VIEW = "seed=42&x=40&y=38&z=12&yaw=-20&pitch=-24&d=128&mesh=blocks"
"""Block meshes with their default textures: grassland, trees and a shore south of the origin,
looking north."""
VIEWS = {
    "viewer": (VIEW, "viewer.png"),
    "horizon": (HORIZON_VIEW, "horizon.png"),
    "blocks": (BLOCKS_VIEW, "viewer-blocks.png"),
}
"""Each viewer screenshot: its view (the page's hash) and its file in docs/."""
MAP_VIEW = "seed=42&x=600&z=300&zoom=4"
MEASURE_VIEWPORT: ViewportSize = {"width": 640, "height": 360}
COMPLETE_TIMEOUT_S = 3600  # a cold 512-block view on a busy two-core machine
PROGRESS_INTERVAL_MS = 30_000


def service(cache_dir: pathlib.Path) -> AppThread:
    """The service in a thread of this script, warming up at start, its cache in ``cache_dir``."""
    return AppThread(lambda port: create_app(Settings(cache_dir=cache_dir, port=port, warmup=True)))


def measure_viewer(
    browser: Browser, url: str, view: str, screenshot: pathlib.Path | None
) -> dict[str, Any]:
    """Open the viewer in a fresh browser context, wait for the complete view, report.

    The view is measured in a small window (software WebGL shares the cores with the server
    here; a player's GPU would not), then the window grows for the screenshot.
    """
    context = browser.new_context(viewport=MEASURE_VIEWPORT)
    page = context.new_page()
    page.goto(f"{url}/viewer#{view}")
    page.wait_for_function("window.worldgenViewer && window.worldgenViewer.state !== undefined")
    deadline = time.monotonic() + COMPLETE_TIMEOUT_S
    while True:
        state = page.evaluate("window.worldgenViewer.state()")
        counters = state["counters"]
        if counters["complete"]:
            break
        if time.monotonic() > deadline:
            raise TimeoutError(f"no complete view after {COMPLETE_TIMEOUT_S} s: {counters}")
        print(
            f"  {counters['loaded']} loaded, {counters.get('missing', '?')} to load, "
            f"{state['wireBytes'] / 1e6:.1f} MB",
            file=sys.stderr,
            flush=True,
        )
        page.wait_for_timeout(PROGRESS_INTERVAL_MS)
    if screenshot is not None:
        page.set_viewport_size(VIEWPORT)
        page.wait_for_timeout(2000)  # frames at the new size with everything in place
        page.screenshot(path=str(screenshot))
    context.close()
    return {
        "first_frame_s": round(state["firstTerrainFrameAt"] / 1000, 2),
        "complete_s": round(counters["completeAt"] / 1000, 2),
        "chunks_requested": counters["requested"],
        "chunks_with_mesh": counters["withMesh"],
        "mb_on_wire": round(state["wireBytes"] / 1e6, 2),
        "mb_decoded": round(counters["bytesDecoded"] / 1e6, 2),
        "triangles": counters["triangles"],
        "x_cache": counters["xcache"],
        "chunks_per_level": counters["lodLoaded"],
        "column_index_requests": state["indexRequests"],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", choices=[*VIEWS, "map"])
    args = parser.parse_args(argv)
    with (
        tempfile.TemporaryDirectory() as cache,
        service(pathlib.Path(cache)) as running,
        sync_playwright() as playwright,
    ):
        url = running.url
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        if args.page in VIEWS:
            view, name = VIEWS[args.page]
            picture = ROOT / "docs" / name
            cold = measure_viewer(browser, url, view, picture)
            print(json.dumps({"view": view, "cold": cold}), flush=True)
            warm = measure_viewer(browser, url, view, None)
            print(json.dumps({"view": view, "warm": warm}), flush=True)
        else:
            context = browser.new_context(viewport=VIEWPORT)
            page = context.new_page()
            page.goto(f"{url}/map#{MAP_VIEW}")
            page.wait_for_function(
                "window.worldgenMap && window.worldgenMap.tilesLoaded !== undefined"
            )
            page.wait_for_function("window.worldgenMap.tilesLoaded() > 0", timeout=300_000)
            page.wait_for_function("window.worldgenMap.tilesLoading() === 0", timeout=300_000)
            page.mouse.move(VIEWPORT["width"] * 0.6, VIEWPORT["height"] * 0.45)
            page.wait_for_timeout(300)
            page.screenshot(path=str(ROOT / "docs" / "mappage.png"))
            context.close()
        browser.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
