"""The committed OpenAPI contract matches the app, says every bound, and holds under fuzzing.

The fuzzing runs schemathesis with all its checks (the response time's too, with a limit that
catches hangs) and all its phases (examples, coverage, fuzzing, stateful) against a real
uvicorn server, reading the committed file. Six cases alone are let off one check. The first:
a cy inside the contract's range (the widest over the presets) but outside the range of the
preset the query names, or a chunk or column-region coordinate of a LOD URL (or a column of a
column batch) inside the contract's range (level 0's) but outside its level's (level 0's
divided by 2^lod). A schema
cannot tie a path parameter's range to a query parameter or to another path parameter, so
that request is schema-valid and still rightly refused (422, naming the preset's or the
level's own bound); every other check still runs on it. The second, likewise: a perlin or
value texture whose period is not a whole number of lattice cells (the product of two query
parameters). The third: a tile x or y inside the deepest zoom's range but outside its own
zoom's. The fourth: a custom world and a preset named together (422, naming ``world``). The
fifth: a posted world config valid field by field but not across fields (spline x values
increasing, the surface between min_y and max_y, the cost limits), which no schema can say.
The sixth: ``faces`` (a LOD URL's query or a batch's field) for level 0 or a format other
than glb.
"""

from __future__ import annotations

import json
import pathlib
import urllib.parse
from collections.abc import Iterator
from typing import Any

import httpx
import hypothesis
import hypothesis.stateful
import pytest
import schemathesis
from conftest import load_script
from hypothesis import HealthCheck
from schemathesis.specs.openapi.checks import positive_data_acceptance
from test_server import server_thread

from app.dependencies import CHUNK_BOUNDS, MAP_MAX_CENTRE, MAP_MAX_SCALE
from app.settings import Settings
from app.urls import GENERATOR
from app.world_ref import MAX_PRESET_LENGTH
from worldgen.errors import UnknownPreset
from worldgen.noise import texture
from worldgen.terrain import presets, tiles, topdown
from worldgen.terrain.config import WORLD_XZ_LIMIT
from worldgen.terrain.lod import MAX_LOD
from worldgen.tools.servers import AppThread

ROOT = pathlib.Path(__file__).resolve().parents[1]
CONTRACT = ROOT / "openapi" / "openapi.json"
EXAMPLES_PER_OPERATION = 30
"""Fuzzed examples per operation (the coverage and examples phases add their own)."""
REQUEST_TIMEOUT_SECONDS = 300
"""The largest map (1024 px) renders in seconds of CPU, more on a busy machine; one request
at a time, so a map never finds another still rendering (which would rightly be a 503)."""
MAX_RESPONSE_SECONDS = 120.0
"""The response time check's limit: far above the largest map's ~10 s on two cores, so it
catches a hang, not a busy machine."""
STATEFUL_STEPS = 10
"""Most calls in one stateful scenario."""


def _document() -> dict[str, Any]:
    document: dict[str, Any] = json.loads(CONTRACT.read_text())
    return document


def test_committed_contract_matches_the_app() -> None:
    writer = load_script("write_openapi")
    assert CONTRACT.read_text() == writer.render(writer.contract()), (
        "openapi/openapi.json is out of date: run scripts/write_openapi.py and commit it"
    )


def _operations() -> Iterator[tuple[str, str, dict[str, Any]]]:
    for path, methods in _document()["paths"].items():
        for method, operation in methods.items():
            yield path, method, operation


OPERATIONS = list(_operations())


@pytest.mark.parametrize(("path", "method", "operation"), OPERATIONS, ids=lambda v: str(v)[:60])
def test_every_operation_and_parameter_is_described(
    path: str, method: str, operation: dict[str, Any]
) -> None:
    assert operation.get("summary"), f"{method} {path} has no summary"
    assert operation.get("description"), f"{method} {path} has no description"
    for parameter in operation.get("parameters", []):
        assert parameter.get("description"), f"{parameter['name']} of {method} {path}"
    for status, response in operation["responses"].items():
        assert response.get("description"), f"{status} of {method} {path}"


@pytest.mark.parametrize(("path", "method", "operation"), OPERATIONS, ids=lambda v: str(v)[:60])
def test_every_error_is_a_problem_document(
    path: str, method: str, operation: dict[str, Any]
) -> None:
    for status, response in operation["responses"].items():
        if int(status) >= 400 or status == "308":
            assert set(response.get("content", {})) == {"application/problem+json"}, (
                f"{status} of {method} {path}"
            )


def _parameter(path: str, method: str, name: str) -> dict[str, Any]:
    operation = _document()["paths"][path][method]
    return next(p["schema"] for p in operation["parameters"] if p["name"] == name)


WORLD = "/v1/g/{generator}/worlds/{world}/{seed}"
CHUNK = WORLD + "/chunks/{cx}/{cy}/{cz}.{fmt}"
LOD_CHUNK = WORLD + "/lod/{lod}/chunks/{cx}/{cy}/{cz}.{fmt}"
MAP = WORLD + "/map.png"


@pytest.mark.parametrize("path", [CHUNK, LOD_CHUNK])
@pytest.mark.parametrize("method", ["get", "head"])
def test_chunk_coordinates_are_bounded_by_the_world(path: str, method: str) -> None:
    # Reference values: |block| < 2^25 and chunks of 32 blocks; y from the presets' configs.
    # A LOD URL declares level 0's ranges, which hold every level's (level 0's over 2^lod).
    assert {p.chunk_size for p in map(presets.get, presets.names())} == {32}
    for name in ("cx", "cz"):
        schema = _parameter(path, method, name)
        assert (schema["minimum"], schema["maximum"]) == (-(2**20), 2**20 - 1)
    low = min(presets.get(name).min_y for name in presets.names()) // 32
    high = max(presets.get(name).max_y for name in presets.names()) // 32 - 1
    cy = _parameter(path, method, "cy")
    assert (cy["minimum"], cy["maximum"]) == (low, high) == CHUNK_BOUNDS["cy"] == (-12, 11)
    world = _parameter(path, method, "world")
    assert world["maxLength"] == MAX_PRESET_LENGTH
    assert world["enum"] == presets.pinned_names()  # custom ids too, documented, not fuzzed
    assert _parameter(path, method, "generator")["enum"] == [GENERATOR]
    seed = _parameter(path, method, "seed")
    assert (seed["minimum"], seed["maximum"]) == (-(2**63), 2**63 - 1)
    if path == LOD_CHUNK:
        lod = _parameter(path, method, "lod")
        assert (
            (lod["type"], lod["minimum"], lod["maximum"])
            == ("integer", 0, MAX_LOD)
            == (
                "integer",
                0,
                6,
            )
        )


def test_map_parameters_are_bounded_independently() -> None:
    size, scale = _parameter(MAP, "get", "size"), _parameter(MAP, "get", "scale")
    assert (size["minimum"], size["maximum"]) == (1, topdown.MAX_SIZE)
    assert (scale["minimum"], scale["maximum"]) == (1, MAP_MAX_SCALE)
    # Every size and scale the contract allows fits the library's bound on the extent, and
    # every map of that extent fits the world from every centre the contract allows.
    assert topdown.MAX_SIZE * MAP_MAX_SCALE <= topdown.MAX_EXTENT
    for name in ("x", "z"):
        schema = _parameter(MAP, "get", name)
        assert (schema["minimum"], schema["maximum"]) == (-MAP_MAX_CENTRE, MAP_MAX_CENTRE)
    for centre in (MAP_MAX_CENTRE, -MAP_MAX_CENTRE):
        topdown.check_map_args(centre, centre, topdown.MAX_SIZE, MAP_MAX_SCALE)
    assert MAP_MAX_CENTRE + topdown.MAX_EXTENT // 2 < WORLD_XZ_LIMIT
    assert _parameter("/v1/presets/{name}", "get", "name")["maxLength"] == MAX_PRESET_LENGTH


def test_the_batch_length_is_the_servers_limit() -> None:
    # The committed file is written with the default settings; the test server runs them too.
    for name in ("ChunkList", "BatchRequest"):
        chunks = _document()["components"]["schemas"][name]["properties"]["chunks"]
        assert chunks["maxItems"] == Settings.model_fields["batch_max_chunks"].default == 256
        assert chunks["minItems"] == 1


# --- fuzzing against a running server -------------------------------------------------------


@pytest.fixture(scope="module")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[AppThread]:
    # POST /v1/worlds as often as the fuzzer likes (its rate limit has tests of its own).
    server = server_thread(
        tmp_path_factory.mktemp("cache"),
        memory_cache_mb=64,
        worlds_post_burst=10_000,
        worlds_posts_per_minute=60_000,
    )
    server.start()
    try:
        yield server
    finally:
        server.stop()


def _contract() -> Any:
    """The committed contract, with every schemathesis check on (the response time too).

    A schema-violating request may also be refused with 413 (Content Too Large), as an
    over-long batch is (documented), before its body is parsed: schemathesis's list of
    refusals leaves that status out.
    """
    contract = schemathesis.openapi.from_path(CONTRACT)
    contract.config.checks.update(max_response_time=MAX_RESPONSE_SECONDS)
    rejection = contract.config.checks.negative_data_rejection
    rejection.expected_statuses = [*rejection.expected_statuses, "413"]
    return contract


schema = _contract()


REGION_COLUMNS = 16
"""Chunk columns per side of a column region (``/lod/{lod}/columns/regions/{rx}/{rz}``)."""


def _level_ranges(config: Any, lod: int) -> dict[str, range]:
    """The range of each chunk or region coordinate of a preset's world at a level."""
    side = config.chunk_size * 2**lod
    xz = WORLD_XZ_LIMIT // side
    regions = WORLD_XZ_LIMIT // (REGION_COLUMNS * side)
    return {
        "cx": range(-xz, xz),
        "cy": range(config.min_y // side, -(-config.max_y // side)),
        "cz": range(-xz, xz),
        "rx": range(-regions, regions),
        "rz": range(-regions, regions),
    }


def _chunk_outside_its_preset_or_level(case: Any) -> bool:
    """Whether ``case`` asks for a chunk (or column region) coordinate inside the contract's
    range (the widest: level 0's, over the presets) but outside its preset's (cy) or its
    level's (a LOD URL's coordinates)."""
    # The coverage phase gives parameters as the strings it sends, the others as values.
    parameters = case.path_parameters or {}
    lod = _integer(str(parameters.get("lod", 0)))
    if lod is None or not 0 <= lod <= MAX_LOD:
        return False
    try:
        # The coverage phase gives the world as it sends it, percent-encoded.
        config = presets.get(urllib.parse.unquote(str(parameters.get("world", "default"))))
    except UnknownPreset:
        return False
    level_0 = _level_ranges(config, 0)
    for name, values in _level_ranges(config, lod).items():
        value = _integer(str(parameters.get(name)))
        if value is None:
            continue
        low, high = CHUNK_BOUNDS.get(name, (level_0[name][0], level_0[name][-1]))
        if low <= value <= high and value not in values:
            return True
    return False


def _column_outside_its_level(case: Any) -> bool:
    """Whether ``case`` posts a column batch listing a column inside the contract's range
    (level 0's) but outside its level's: each item in range, the pair refused (422, naming
    ``columns[i].cx`` or ``.cz``), and a schema cannot tie an item to another."""
    body = case.body if isinstance(case.body, dict) else {}
    if case.method.upper() != "POST" or not case.path.endswith("/columns"):
        return False
    for column in body.get("columns") or []:
        if not isinstance(column, dict):
            continue
        # JSON Schema counts 2.0 as an integer, and so does the server.
        lod, cx, cz = (_json_integer(column.get(name)) for name in ("lod", "cx", "cz"))
        if lod is None or cx is None or cz is None:
            continue
        if not 0 <= lod <= MAX_LOD:
            continue
        ranges = _level_ranges(presets.get("default"), lod)
        if cx not in ranges["cx"] or cz not in ranges["cz"]:
            return True
    return False


def _faces_off_a_lod_glb(case: Any) -> bool:
    """Whether ``case`` asks for ``faces`` (a LOD chunk URL's query or a batch body's) of a
    level-0 chunk, a format other than glb or a block mesh: each valid, the pair refused
    (422, naming ``faces``), and a schema cannot tie a query parameter to a path parameter or
    two fields to each other."""
    body = case.body if isinstance(case.body, dict) else {}
    if (case.query or {}).get("faces") is not None:
        parameters = case.path_parameters or {}
        # The plain chunk URL (no lod) declares faces too, to refuse it as level 0 does.
        return str(parameters.get("lod", "0")) == "0" or str(parameters.get("fmt")) != "glb"
    if body.get("faces") is not None:
        return (
            _json_integer(body.get("lod", 0)) == 0
            or body.get("format", "glb") != "glb"
            or body.get("mesh") == "blocks"
        )
    return False


def _json_integer(value: object) -> int | None:
    """The integer a JSON value is (``2`` or ``2.0``), or None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return None


def _texture_off_its_lattice(case: Any) -> bool:
    """Whether ``case`` asks for a perlin or value texture whose period is not a whole number of
    lattice cells (``period * frequency``): each parameter is in range, the pair is refused
    (422, naming ``period``), and a schema cannot tie one query parameter to another."""
    family = str((case.path_parameters or {}).get("family"))
    query = case.query or {}
    if family not in texture.LATTICE_FAMILIES or query.get("period") is None:
        return False
    try:
        cells = int(str(query["period"])) * float(str(query.get("frequency", 1 / 32)))
    except ValueError:
        return False
    return cells != int(cells)


def _tile_outside_its_zoom(case: Any) -> bool:
    """Whether ``case`` asks for a tile x or y inside the contract's range (the deepest zoom's)
    but outside its own zoom's: each parameter is in range, the pair is refused (422, naming
    the bound), and a schema cannot tie one path parameter to another."""
    parameters = case.path_parameters or {}
    z = _integer(str(parameters.get("z")))
    if z is None or not 0 <= z <= tiles.MAX_ZOOM or "x" not in parameters:
        return False
    low, high = tiles.tile_range(z)
    widest_low, widest_high = tiles.tile_range(tiles.MAX_ZOOM)
    indices = [_integer(str(parameters.get(name))) for name in ("x", "y")]
    return any(
        index is not None and widest_low <= index <= widest_high and not low <= index <= high
        for index in indices
    )


def _world_and_preset(case: Any) -> bool:
    """Whether ``case`` names a custom world and a preset (query or batch body): each valid,
    the pair refused (422, naming ``world``)."""
    body = case.body if isinstance(case.body, dict) else {}
    return any({"world", "preset"} <= set(given or {}) for given in (case.query, body))


def _option_off_its_format(case: Any) -> bool:
    """Whether ``case`` gives a chunk a GLB option (``quantize``, ``compression``,
    ``instancing``, ``mesh``, ``textures``) of another format, ``instancing`` above level 0 or
    on a block mesh, ``faces`` on a block mesh, or ``textures`` on a smooth one (a query's or
    a batch body's): each valid, the pair refused (422, naming the option)."""
    query = case.query or {}
    parameters = case.path_parameters or {}
    glb_options = {"quantize", "compression", "instancing", "mesh", "textures"} & set(query)
    if glb_options and str(parameters.get("fmt")) != "glb":
        return True
    blocks = query.get("mesh") == "blocks"
    if blocks and (query.get("instancing") is not None or query.get("faces") is not None):
        return True
    if query.get("textures") is not None and not blocks:
        return True
    body = case.body if isinstance(case.body, dict) else {}
    if body.get("textures", "referenced") != "referenced" and body.get("mesh") != "blocks":
        return True
    return query.get("instancing") is not None and str(parameters.get("lod", "0")) != "0"


def _world_id_with_a_query(case: Any) -> bool:
    """Whether ``case`` asks for a custom world's config with a query (``preset``, ``world``):
    that path also spells a descriptor, whose query those are; a config takes none (422)."""
    parameters = case.path_parameters or {}
    reference = str(parameters.get("world_id", ""))
    return len(reference) == 64 and bool(case.query)


def _world_config(case: Any) -> bool:
    """Whether ``case`` posts a world config: one valid field by field may break a rule across
    fields (spline x increasing, the surface between min_y and max_y, the cost limits), which
    a schema cannot say (422, naming the field)."""
    return bool(case.method.upper() == "POST" and case.path == "/v1/worlds")


def _cross_field(case: Any) -> bool:
    """The cases whose parameters are each valid but not together, or valid and redirected
    to a canonical spelling (see the functions above)."""
    return (
        _chunk_outside_its_preset_or_level(case)
        or _column_outside_its_level(case)
        or _faces_off_a_lod_glb(case)
        or _texture_off_its_lattice(case)
        or _tile_outside_its_zoom(case)
        or _world_and_preset(case)
        or _world_config(case)
        or _option_off_its_format(case)
        or _world_id_with_a_query(case)
    )


def _integer(text: str) -> int | None:
    """The integer ``text`` spells canonically, or None."""
    try:
        value = int(text)
    except ValueError:
        return None
    return value if str(value) == text else None


@schema.parametrize()
@hypothesis.settings(
    max_examples=EXAMPLES_PER_OPERATION, deadline=None, suppress_health_check=list(HealthCheck)
)
def test_api_conforms_to_its_contract(case: Any, live_server: AppThread) -> None:
    # Every check, on every response (status, content type, headers, body, and that valid
    # requests are accepted and invalid ones refused); the cross-parameter cases above are let
    # off the acceptance check alone, and so is a valid request spelt otherwise than the
    # canonical URL (a default spelt out: `size=256`), whose 308 must lead to an answer.
    response = case.call(base_url=live_server.url, timeout=REQUEST_TIMEOUT_SECONDS)
    redirected = response.status_code == 308
    cross_field = _cross_field(case)
    excluded = [positive_data_acceptance] if cross_field or redirected else []
    case.validate_response(response, excluded_checks=excluded)
    if redirected and not cross_field:
        location = response.headers["location"]  # schemathesis: each header a list of values
        location = location[0] if isinstance(location, list) else location
        followed = httpx.get(live_server.url + location, timeout=REQUEST_TIMEOUT_SECONDS)
        assert followed.status_code == 200, (location, followed.text)


def test_stateful_scenarios_conform_to_the_contract(live_server: AppThread) -> None:
    # Sequences of calls along the contract's links (inferred by schemathesis), every step's
    # response checked as above.
    contract = _contract()
    contract.config.update(base_url=live_server.url)

    class Scenarios(contract.as_state_machine()):  # type: ignore[misc]
        def get_call_kwargs(self, case: Any) -> dict[str, Any]:
            return {"timeout": REQUEST_TIMEOUT_SECONDS}

        def validate_response(
            self, response: Any, case: Any, additional_checks: Any = None, **kwargs: Any
        ) -> None:
            excluded = [positive_data_acceptance] if _cross_field(case) else []
            case.validate_response(
                response,
                additional_checks=additional_checks,
                excluded_checks=excluded,
                transport_kwargs=kwargs or None,
            )

    settings = hypothesis.settings(
        max_examples=EXAMPLES_PER_OPERATION,
        stateful_step_count=STATEFUL_STEPS,
        deadline=None,
        suppress_health_check=list(HealthCheck),
    )
    hypothesis.stateful.run_state_machine_as_test(Scenarios, settings=settings)
