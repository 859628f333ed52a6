"""WorldConfig: validation naming the field, JSON round trip, stable digests, presets."""

from __future__ import annotations

import dataclasses
import json

import pytest

from worldgen import WorldConfig
from worldgen.errors import InvalidConfig, UnknownPreset
from worldgen.terrain import presets
from worldgen.terrain.config import NoiseLayer, Spline


def test_presets_include_the_required_four() -> None:
    assert {"default", "islands", "caves", "flat"} <= set(presets.names())
    assert presets.names()[0] == "default"


@pytest.mark.parametrize("name", presets.names())
def test_json_round_trip(name: str) -> None:
    config = presets.get(name)
    text = json.dumps(config.to_json())
    again = WorldConfig.from_json(json.loads(text))
    assert again == config
    assert again.digest() == config.digest()


def test_digests_differ_between_presets_and_fields() -> None:
    digests = {presets.get(name).digest() for name in presets.names()}
    assert len(digests) == len(presets.names())
    default = presets.get("default")
    nudged = dataclasses.replace(default, sea_level=default.sea_level + 1)
    assert nudged.digest() != default.digest()


def test_digest_is_sha256_of_canonical_json() -> None:
    import hashlib

    config = presets.get("flat")
    text = json.dumps(config.to_json(), sort_keys=True, separators=(",", ":"))
    assert config.digest() == hashlib.sha256(text.encode()).hexdigest()


def test_unknown_preset() -> None:
    with pytest.raises(UnknownPreset, match="islands"):
        presets.get("mars")


def _with(path: str, value: object) -> dict[str, object]:
    data = presets.get("default").to_json()
    node = data
    parts = path.split(".")
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("chunk_size", 48, "one of"),
        ("chunk_size", 32.0, "one of"),
        ("cell_width", 3, "one of"),
        ("sea_level", 10_000, r"\[-256, 384\]"),
        ("density_limit", float("nan"), "density_limit"),
        ("height.continentalness.frequency", 0.0, r"\[1e-06, 1.0\]"),
        ("height.erosion.octaves", 9, r"\[0, 8\]"),
        ("height.erosion.octaves", True, "int"),
        ("caves.cheese.gain", -0.5, r"\[0.0, 1.0\]"),
        ("caves.min_y", -300, "bedrock"),
        ("surface.dirt_depth", 0, r"\[1, 8\]"),
        ("overhangs.vertical_stretch", 100.0, r"\[0.1, 10.0\]"),
        ("min_y", -250, "multiple of chunk_size"),
    ],
)
def test_bad_values_name_the_field_and_range(path: str, value: object, message: str) -> None:
    with pytest.raises(InvalidConfig, match=message) as info:
        WorldConfig.from_json(_with(path, value))
    assert path in str(info.value)
    assert info.value.parameter == path


def test_surface_that_would_leave_the_world_is_rejected() -> None:
    with pytest.raises(InvalidConfig, match="above max_y"):
        WorldConfig.from_json(_with("max_y", 128))


def test_spline_x_must_increase() -> None:
    data = _with("height.continent", {"points": [[0.0, 1.0], [0.0, 2.0]]})
    with pytest.raises(InvalidConfig, match=r"height\.continent\.points\[1\]\.x"):
        WorldConfig.from_json(data)


@pytest.mark.parametrize("bad", [[], "x", {"points": "x"}, {"points": [[1, 2, 3]]}])
def test_malformed_splines(bad: object) -> None:
    with pytest.raises(InvalidConfig, match=r"height\.hills"):
        WorldConfig.from_json(_with("height.hills", bad))


def test_unknown_and_missing_fields() -> None:
    with pytest.raises(InvalidConfig, match="colour"):
        WorldConfig.from_json({**presets.get("flat").to_json(), "colour": 1})
    data = presets.get("flat").to_json()
    del data["height"]
    with pytest.raises(InvalidConfig, match="missing"):
        WorldConfig.from_json(data)
    with pytest.raises(InvalidConfig, match="JSON object"):
        WorldConfig.from_json([1, 2])


def test_configs_are_frozen() -> None:
    config = presets.get("default")
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.sea_level = 3  # type: ignore[misc]
    assert isinstance(config.height.erosion, NoiseLayer)
    assert isinstance(config.height.continent, Spline)


@pytest.mark.parametrize("size", [16, 64])
def test_other_chunk_sizes(size: int) -> None:
    from worldgen import World

    world = World.from_config(presets.get("default").with_chunk_size(size), 3)
    chunk = world.chunk(1, 0, -1)
    assert chunk.density.shape == (size + 1,) * 3
    assert chunk.materials.shape == (size,) * 3
