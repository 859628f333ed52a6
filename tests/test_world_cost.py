"""The cost model of custom worlds (``worldgen.service.cost``): what it refuses, the field it
names, and that the worst config it accepts costs at most ``COST_RATIO`` times ``default@2``
per chunk, tile pixel, map pixel and height tile, measured by real generation in this process
(``bench/world_cost.py``'s measurements and search: every cost field pushed alone as far as
accepted, and the model's worst of each kind)."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from bench import world_cost
from worldgen.errors import ConfigTooCostly
from worldgen.service.cost import COST_LIMITS, COST_RATIO, check_cost, config_cost
from worldgen.service.worlds import parse_config
from worldgen.terrain import presets

OVERHANGS = presets.get("default@2").to_json()["overhangs"]
TALL = {"min_y": -2048, "max_y": 2048}


def variant(**changes: Any) -> dict[str, Any]:
    data = presets.get("default@2").to_json()
    return {**data, "name": "variant", **changes}


def test_default_at_2_costs_a_quarter_of_every_limit() -> None:
    cost = config_cost(presets.get("default@2"))
    for f in dataclasses.fields(cost):
        assert getattr(COST_LIMITS, f.name) == pytest.approx(COST_RATIO * getattr(cost, f.name))
    for name in presets.pinned_names():
        check_cost(presets.get(name))


def test_the_variant_at_the_old_limit_is_refused_naming_the_amplitude() -> None:
    with pytest.raises(ConfigTooCostly) as refused:
        parse_config(world_cost.old_limit_variant().to_json())
    assert refused.value.parameter == "overhangs.amplitude"
    assert "units of work" in str(refused.value)


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"chunk_size": 64}, "chunk_size"),
        (
            {"overhangs": {**OVERHANGS, "amplitude": {"points": [[0.0, 400.0]]}}, **TALL},
            "overhangs.amplitude",
        ),
    ],
)
def test_a_refusal_names_the_field_that_helps_most(changes: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigTooCostly) as refused:
        parse_config(variant(**changes))
    assert refused.value.parameter == field


def test_tall_worlds_cost_what_their_amplitude_costs() -> None:
    # The whole vertical range multiplies no request's work: only the amplitude it allows.
    tall = parse_config(variant(**TALL))
    assert config_cost(tall) == config_cost(presets.get("default@2"))


def test_the_worst_accepted_config_costs_at_most_the_ratio_of_default_at_2() -> None:
    worst, _ = world_cost.worst_configs()
    for kind, found in worst.items():
        check_cost(found.config)
        assert found.ratios[kind] <= COST_RATIO, (kind, found.label, found.ratios)
