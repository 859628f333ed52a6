"""The front door (``GET /``) and the API reference (``/docs``, Swagger UI; ``/redoc``, ReDoc).

The front door is a page for people that links to the pages, the reference and the contract,
and every link answers. The reference pages render the contract in a real Chromium from the
vendored files alone: every request stays on the service, and no console error is logged.
None of these pages is part of the contract, and each answers HEAD as it answers GET.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from html.parser import HTMLParser
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient
from pages_browser import chromium, live_server, undocumented, watch

from app.main import create_app
from app.settings import Settings
from worldgen.tools.servers import AppThread

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["/", "/viewer", "/map", "/docs", "/redoc"]
FRONT_DOOR_LINKS = {"/viewer", "/map", "/docs", "/redoc", "/v1/info", "/openapi.json"}
"""Where the front door must lead: the pages, both references, the entry point, the contract."""
RENDER_TIMEOUT_MS = 60_000  # a reference page parsing the contract on a busy two-core machine


class References(HTMLParser):
    """The URLs an HTML document refers to: ``href`` and ``src``, by tag."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[tuple[str, str]] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.urls += [(tag, value) for name, value in attrs if name in {"href", "src"} and value]


def references(html: str) -> list[tuple[str, str]]:
    parser = References()
    parser.feed(html)
    parser.close()
    return parser.urls


def on_this_service(url: str) -> bool:
    """Whether ``url`` is a path on the host that served the page (not ``//other.host/``)."""
    return url.startswith("/") and not url.startswith("//")


def operations(document: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(METHOD, path, operationId) of every operation of an OpenAPI document."""
    return [
        (method.upper(), path, operation["operationId"])
        for path, methods in document["paths"].items()
        for method, operation in methods.items()
    ]


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    settings = Settings(cache_dir=tmp_path_factory.mktemp("pages-cache"), warmup=False)
    with TestClient(create_app(settings)) as client:
        yield client


def test_the_front_door_is_a_page_for_people(client: TestClient) -> None:
    response = client.get("/")
    assert response.status_code == 200
    assert response.headers["content-type"] == "text/html; charset=utf-8"
    assert response.headers["cache-control"] == "no-cache"
    assert response.text.startswith("<!doctype html>")


def test_every_link_of_the_front_door_answers(client: TestClient) -> None:
    found = references(client.get("/").text)
    links = {url for tag, url in found if tag == "a"}
    assert links >= FRONT_DOOR_LINKS
    for url in sorted({url for _, url in found} - {"data:,"}):  # links, stylesheet, script
        assert on_this_service(url), url
        assert client.get(url).status_code == 200, url


@pytest.mark.parametrize("page", ["/docs", "/redoc"])
def test_the_reference_pages_refer_to_nothing_off_the_service(
    client: TestClient, page: str
) -> None:
    response = client.get(page)
    assert response.status_code == 200
    assert response.headers["content-type"] == "text/html; charset=utf-8"
    assert response.headers["cache-control"] == "no-cache"
    urls = [url for _, url in references(response.text)]
    assert any(url.startswith("/static/vendor/") for url in urls)
    for url in urls:
        assert url == "data:," or on_this_service(url), url
        if on_this_service(url):
            assert client.get(url).status_code == 200, url
    assert "https://" not in response.text  # nor in the script that starts the page


@pytest.mark.parametrize("page", PAGES)
def test_pages_answer_head_as_get(client: TestClient, page: str) -> None:
    plain = {"Accept-Encoding": "identity"}
    get, head = client.get(page, headers=plain), client.head(page, headers=plain)
    assert (get.status_code, head.status_code) == (200, 200)
    assert head.content == b""
    for header in ("content-type", "content-length", "cache-control"):
        assert head.headers[header] == get.headers[header], header


def test_pages_are_not_in_the_contract(client: TestClient) -> None:
    served = client.get("/openapi.json").json()["paths"]
    committed = json.loads((ROOT / "openapi" / "openapi.json").read_text())["paths"]
    for page in PAGES:
        assert page not in served
        assert page not in committed


# In Chromium: what the pages draw, and every request they make.


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[AppThread]:
    with live_server(tmp_path_factory.mktemp("pages-server-cache")) as running:
        yield running


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    yield from chromium()


@pytest.fixture
def page(browser: Any) -> Iterator[Any]:
    context = browser.new_context(viewport={"width": 1000, "height": 700})
    yield context.new_page()
    context.close()


def contract(server: AppThread, page: Any) -> dict[str, Any]:
    document: dict[str, Any] = page.request.get(f"{server.url}/openapi.json").json()
    return document


@pytest.mark.slow
def test_swagger_ui_shows_every_operation_offline(page: Any, server: AppThread) -> None:
    log = watch(page)
    page.goto(f"{server.url}/docs")
    info = page.locator('.opblock-get .opblock-summary-path[data-path="/v1/info"]')
    info.wait_for(state="visible", timeout=RENDER_TIMEOUT_MS)
    page.wait_for_load_state("networkidle")
    shown = page.eval_on_selector_all(
        ".opblock",
        """blocks => blocks.map((block) => [
          block.querySelector('.opblock-summary-method').textContent,
          block.querySelector('[data-path]').dataset.path])""",
    )
    expected = [(method, path) for method, path, _ in operations(contract(server, page))]
    assert sorted(map(tuple, shown)) == sorted(expected)
    assert log.errors == []
    assert undocumented(log.requests, server.url) == []


@pytest.mark.slow
def test_redoc_shows_every_operation_offline(page: Any, server: AppThread) -> None:
    # ReDoc names an operation's section and menu entry ".../operation/<operationId>"; the
    # menu's entries are there, folded under their tags.
    log = watch(page)
    page.goto(f"{server.url}/redoc")
    section = page.locator('[data-section-id$="/operation/get_info"]')
    section.wait_for(state="visible", timeout=RENDER_TIMEOUT_MS)
    page.wait_for_load_state("networkidle")  # the menu's footer and its logo are late
    expected = sorted(name for _, _, name in operations(contract(server, page)))
    for attribute in ("data-section-id", "data-item-id"):
        shown = page.eval_on_selector_all(
            f'[{attribute}*="/operation/"]',
            "(nodes, name) => nodes.map((node) => node.getAttribute(name).split('/').pop())",
            attribute,
        )
        assert sorted(shown) == expected, attribute
    assert log.errors == []
    assert undocumented(log.requests, server.url) == []


@pytest.mark.slow
def test_the_front_door_shows_the_versions_from_v1_info(page: Any, server: AppThread) -> None:
    log = watch(page)
    page.goto(server.url)
    about = page.locator("#about")
    about.wait_for(state="visible")
    info = page.request.get(f"{server.url}/v1/info").json()
    assert page.locator("#service-version").inner_text() == info["version"]
    assert page.locator("#generator-version").inner_text() == info["generator_version"]
    assert page.evaluate("document.documentElement.scrollHeight") <= 700  # fits on a screen
    assert log.errors == []
    assert undocumented(log.requests, server.url) == []
