"""The committed OpenAPI contract matches the app, documents everything, and holds under fuzzing."""

from __future__ import annotations

import json
import pathlib
import tempfile
from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from conftest import load_script
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import positive_data_acceptance

from app.main import create_app
from app.settings import Settings

ROOT = pathlib.Path(__file__).resolve().parents[1]
EXAMPLES_PER_OPERATION = 30


def test_committed_contract_matches_the_app() -> None:
    writer = load_script("write_openapi")
    committed = (ROOT / "openapi" / "openapi.json").read_text()
    assert committed == writer.render(writer.contract()), (
        "openapi/openapi.json is out of date: run scripts/write_openapi.py and commit it"
    )


def _operations() -> Iterator[tuple[str, str, dict[str, Any]]]:
    document = json.loads((ROOT / "openapi" / "openapi.json").read_text())
    for path, methods in document["paths"].items():
        for method, operation in methods.items():
            yield path, method, operation


@pytest.mark.parametrize(
    ("path", "method", "operation"), list(_operations()), ids=lambda v: str(v)[:60]
)
def test_every_operation_and_parameter_is_described(
    path: str, method: str, operation: dict[str, Any]
) -> None:
    assert operation.get("summary"), f"{method} {path} has no summary"
    assert operation.get("description"), f"{method} {path} has no description"
    for parameter in operation.get("parameters", []):
        assert parameter.get("description"), f"{parameter['name']} of {method} {path}"
    for status, response in operation["responses"].items():
        assert response.get("description"), f"{status} of {method} {path}"


@pytest.fixture(scope="module")
def app(tmp_path_factory: pytest.TempPathFactory) -> Any:
    # schemathesis runs the app's lifespan itself (once, for the rest of the process).
    settings_ = Settings(
        cache_dir=tmp_path_factory.mktemp("cache"), warmup=False, memory_cache_mb=64
    )
    return create_app(settings_)


def _operation_labels() -> list[str]:
    with tempfile.TemporaryDirectory() as directory:
        app = create_app(Settings(cache_dir=pathlib.Path(directory), warmup=False))
        schema = schemathesis.openapi.from_dict(app.openapi())
        return sorted(result.ok().label for result in schema.get_all_operations())  # type: ignore[union-attr]


@pytest.mark.parametrize("label", _operation_labels())
def test_api_conforms_to_its_contract(app: Any, label: str) -> None:
    # schemathesis drives the running app: no 5xx, and every response (status, content
    # type, body) conforms to the contract. A bounded number of examples per operation.
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    operation = schema.find_operation_by_label(label)
    assert operation is not None

    @given(case=operation.as_strategy())
    @settings(
        max_examples=EXAMPLES_PER_OPERATION, deadline=None, suppress_health_check=list(HealthCheck)
    )
    def check(case: Any) -> None:
        # Not checked: that every schema-valid request is accepted. A chunk's y range depends
        # on the preset chosen in the query, which a schema cannot tie to the path, so a valid
        # integer cy can rightly get 422 (outside the world) for one preset and 200 for another.
        excluded = [positive_data_acceptance]
        if label == "GET /readyz":
            # 503 is /readyz's documented answer until the warm-up and the store probe are done
            # (its 503 response and body are still checked against the contract).
            excluded.append(not_a_server_error)
        case.call_and_validate(excluded_checks=excluded)

    check()
