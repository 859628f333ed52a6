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


# --- issue 13: versions, pinned names and the optional sections --------------------------

FIRST_WAVE = ("default", "islands", "caves", "flat", "perlin")


@pytest.mark.parametrize("name", FIRST_WAVE)
def test_plain_names_are_their_pinned_configs(name: str) -> None:
    assert presets.get(name) is presets.get(presets.pinned(name))
    assert presets.pinned(name) == presets.ALIASES[name]
    assert presets.version(name) == presets.get(name).version
    first = presets.get(f"{name}@1")
    assert (first.name, first.version) == (f"{name}@1", 1)  # configs carry pinned names
    if name != "default":  # only default may move to a newer version
        assert presets.get(name) is first


@pytest.mark.parametrize("name", FIRST_WAVE)
def test_first_wave_json_has_none_of_the_new_fields(name: str) -> None:
    data = presets.get(f"{name}@1").to_json()
    assert not {"version", "biomes", "rivers", "ores"} & set(data)


def test_default_2_is_versioned_and_has_everything_on() -> None:
    config = presets.get("default@2")
    assert (config.name, config.version) == ("default@2", 2)
    assert config.biomes is not None
    assert config.rivers is not None
    assert config.ores is not None
    assert config.trees is not None
    data = config.to_json()
    assert data["version"] == 2
    assert {"biomes", "rivers", "ores", "trees"} <= set(data)
    assert config.digest() != presets.get("default@1").digest()
    # Its terrain is default's: only the new sections and the labels differ.
    same = dataclasses.replace(
        config,
        name="default@1",
        version=1,
        description=presets.DEFAULT.description,
        biomes=None,
        rivers=None,
        trees=None,
        ores=None,
    )
    assert same == presets.get("default@1")


def test_names_list_every_config_once() -> None:
    names = presets.names()
    assert names[: len(FIRST_WAVE)] == list(FIRST_WAVE)
    assert len({presets.get(n).digest() for n in names}) == len(names)
    assert {presets.pinned(n) for n in names} == set(presets.pinned_names())


def test_unknown_version_is_an_unknown_preset() -> None:
    with pytest.raises(UnknownPreset, match="default@2"):
        presets.get("default@3")


def test_null_sections_read_as_off() -> None:
    data = presets.get("default@1").to_json()
    config = WorldConfig.from_json({**data, "biomes": None, "rivers": None, "ores": None})
    assert config.digest() == presets.get("default@1").digest()


def _with2(path: str, value: object) -> dict[str, object]:
    data = presets.get("default@2").to_json()
    node = data
    parts = path.split(".")
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("version", 0, r"\[1, 999\]"),
        ("biomes.dither", 0.7, r"\[0.0, 0.5\]"),
        ("biomes.temperature.octaves", 9, r"\[0, 8\]"),
        ("rivers.width", {"points": [[0.0, 0.6]]}, r"\[0, 0.5\]"),
        ("rivers.bed", {"points": [[0.0, -80.0]]}, r"\[-64, 64\]"),
        ("rivers.bank", 0.0, r"\[0.001, 1.0\]"),
        ("ores.coal.max_y", -64, r"\[-63, 2048\]"),
        ("ores.gold.threshold", 1.5, r"\[0.0, 1.0\]"),
        ("ores.deepslate_blend", 65, r"\[0, 64\]"),
    ],
)
def test_new_sections_name_the_field(path: str, value: object, message: str) -> None:
    with pytest.raises(InvalidConfig, match=message) as caught:
        WorldConfig.from_json(_with2(path, value))
    expected = path if path.split(".")[-1] not in ("width", "bed") else f"{path}.points"
    assert caught.value.parameter == expected


def test_unknown_field_in_a_new_section() -> None:
    with pytest.raises(InvalidConfig) as caught:
        WorldConfig.from_json(_with2("ores.silver", 1))
    assert caught.value.parameter == "ores.silver"


def test_a_deep_river_bed_lowers_the_surface_bound() -> None:
    config = presets.get("default@2")
    assert config.rivers is not None
    deep = dataclasses.replace(
        config, rivers=dataclasses.replace(config.rivers, bed=Spline(((0.0, -60.0),)))
    )
    # default's lowest surface is -48 - 10 (hills): a bed at -60 is 2 blocks lower.
    assert deep.surface_bounds()[0] == config.surface_bounds()[0] - 2.0


@pytest.mark.parametrize(
    ("path", "field"),
    [
        ((), "height"),
        (("height",), "height.continentalness"),
        (("height", "continentalness"), "height.continentalness.frequency"),
        (("caves",), "caves.enabled"),
    ],
)
def test_a_missing_field_is_named_by_its_path(path: tuple[str, ...], field: str) -> None:
    data = presets.get("default@2").to_json()
    node = data
    for part in path:
        node = node[part]
    del node[field.rsplit(".", 1)[-1]]
    with pytest.raises(InvalidConfig) as missing:
        WorldConfig.from_json(data)
    assert missing.value.parameter == field
    assert "missing" in str(missing.value)
    assert "__init__" not in str(missing.value)


@pytest.mark.parametrize(
    "character", ["\x00", "\u202e", "\u200f", "\x1b", "\u2028", "\ufeff", "\U000e0001"]
)
def test_names_hold_printable_characters_only(character: str) -> None:
    data = {**presets.get("default@2").to_json(), "name": f"evil{character}name"}
    with pytest.raises(InvalidConfig) as refused:
        WorldConfig.from_json(data)
    assert refused.value.parameter == "name"
    assert f"U+{ord(character):04X}" in str(refused.value)


def test_names_may_be_any_printable_text() -> None:
    data = {**presets.get("default@2").to_json(), "name": "Île d'été 山 ✓"}
    assert WorldConfig.from_json(data).name == "Île d'été 山 ✓"
