"""What the page tests share: the service under uvicorn, and a real Chromium driven by Playwright.

Chromium is the system's (``/usr/bin/chromium``, Debian's package; ``WORLDGEN_TEST_CHROMIUM``
overrides it), launched by Playwright through ``executable_path``. It renders WebGL without a
GPU through SwiftShader. Under ``CI=true`` a page test that cannot run fails instead of being
skipped. Every request a page makes is recorded, so a test can check that it only used the
documented API.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import urllib.parse
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from app.main import create_app
from app.settings import Settings
from worldgen.tools.servers import AppThread

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("WORLDGEN_TEST_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    # WebGL without a GPU: ANGLE on SwiftShader, the software Vulkan device.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]
SERVER_START_SECONDS = 60.0
PAGE_FILES = re.compile(r"/|/(viewer|map|docs|redoc)|/static/.+|/openapi\.json")
"""Requests that are the pages themselves, their files, and the contract they read."""
INLINE_SCHEMES = {"data", "blob"}
"""URLs a page may load that are no request to anyone: inline data (the pages' empty icon), and
objects the page made itself (ReDoc runs its search in a worker made from a blob)."""


def unavailable(reason: str) -> None:
    """Skip the calling test, or fail it under CI=true where every browser test must run."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason} (CI=true: browser tests may not be skipped)")
    pytest.skip(reason)


def live_server(cache_dir: Path) -> AppThread:
    """The service (not warming up: kernels compile on first use) in a thread of the test."""
    return AppThread(
        lambda port: create_app(Settings(cache_dir=cache_dir, port=port, warmup=False))
    )


def chromium() -> Iterator[Any]:
    """A launched Chromium (a Playwright ``Browser``), closed afterwards; skips if unavailable."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        unavailable("playwright is not installed (the dev extra has it)")
    if not os.access(CHROMIUM, os.X_OK):
        unavailable(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@dataclasses.dataclass
class PageLog:
    """What a page did: console errors, uncaught exceptions and every request (method, URL)."""

    errors: list[str] = dataclasses.field(default_factory=list)
    requests: list[tuple[str, str]] = dataclasses.field(default_factory=list)


def watch(page: Any) -> PageLog:
    """Record ``page``'s console errors, page errors and requests."""
    log = PageLog()
    page.on("console", lambda m: log.errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda error: log.errors.append(f"uncaught: {error}"))
    page.on("requestfailed", lambda r: _failed(log, r))
    page.on("request", lambda r: log.requests.append((r.method, r.url)))
    return log


def _failed(log: PageLog, request: Any) -> None:
    # An aborted chunk request is the streamer cancelling it, not a failure.
    if request.failure != "net::ERR_ABORTED":
        log.errors.append(f"request failed: {request.url} {request.failure}")


def _route_patterns() -> list[tuple[re.Pattern[str], set[str]]]:
    document = json.loads((ROOT / "openapi" / "openapi.json").read_text())
    patterns = []
    for template, operations in document["paths"].items():
        regex = re.sub(r"\\\{[a-z_]+\\\}", "[^/]+", re.escape(template))
        patterns.append((re.compile(regex), {method.upper() for method in operations}))
    return patterns


def undocumented(requests: list[tuple[str, str]], origin: str) -> list[str]:
    """The requests that went elsewhere than ``origin``'s page files and its OpenAPI routes."""
    patterns = _route_patterns()
    strays = []
    for method, url in requests:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme in INLINE_SCHEMES:
            continue  # no request leaves the browser
        if f"{parts.scheme}://{parts.netloc}" != origin:
            strays.append(f"{method} {url}")
        elif method == "GET" and PAGE_FILES.fullmatch(parts.path):
            continue
        elif not any(p.fullmatch(parts.path) and method in m for p, m in patterns):
            strays.append(f"{method} {url}")
    return strays
