"""Keys and ETags: the documented layout, canonical options, and one key per distinct input."""

from __future__ import annotations

import hashlib
import re
from typing import Any

import pytest

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.service.keys import chunk_key
from worldgen.version import GENERATOR_VERSION

DIGEST = "9f86d081884c7d659a2feaa0c55ad015a3bf4f1b2b0b822cd15d6c15b0f00a08"  # sha256("test")
BASE: dict[str, Any] = {
    "config_digest": DIGEST,
    "seed": 42,
    "chunk_size": 32,
    "coords": (3, 0, -7),
    "fmt": "glb",
    "options": {"q": 1},
}


def test_layout_matches_the_documented_example() -> None:
    key = chunk_key(**BASE).key
    assert key == f"wg:v{GENERATOR_VERSION}:{DIGEST}:42:32:3,0,-7:glb:q=1"


def test_etag_is_a_quoted_blake2b_128_of_the_key() -> None:
    result = chunk_key(**BASE)
    expected = hashlib.blake2b(result.key.encode(), digest_size=16).hexdigest()
    assert result.etag == f'"{expected}"'
    assert re.fullmatch(r'"[0-9a-f]{32}"', result.etag)


def test_options_are_sorted_and_rendered_by_type() -> None:
    options = {"z": "zstd", "normals": True, "q": 1, "scale": 0.5, "flat": False}
    forward = chunk_key(**{**BASE, "options": options})
    backward = chunk_key(**{**BASE, "options": dict(reversed(options.items()))})
    assert forward == backward
    assert forward.key.endswith(":glb:flat=false&normals=true&q=1&scale=0.5&z=zstd")


@pytest.mark.parametrize("options", [None, {}])
def test_no_options_render_as_a_dash(options: dict[str, int] | None) -> None:
    assert chunk_key(**{**BASE, "options": options}).key.endswith(":glb:-")


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("config_digest", "0" * 64),
        ("seed", 43),
        ("seed", -42),
        ("chunk_size", 16),
        ("coords", (3, 0, 7)),
        ("coords", (0, 3, -7)),
        ("fmt", "voxels"),
        ("options", {"q": 2}),
        ("options", {"q": True}),  # a bool is not the int 1
        ("options", {"q": 1.0}),
        ("options", {"q": 1, "r": 1}),
    ],
)
def test_every_field_changes_key_and_etag(field: str, value: object) -> None:
    base, changed = chunk_key(**BASE), chunk_key(**{**BASE, field: value})
    assert changed.key != base.key
    assert changed.etag != base.etag


@pytest.mark.parametrize(
    ("field", "value", "error"),
    [
        ("config_digest", "9F86D081884C7D65", InvalidArgumentValue),  # uppercase
        ("config_digest", "9f86d0", InvalidArgumentValue),  # too short
        ("config_digest", "9f86d081884c7d6:", InvalidArgumentValue),
        ("seed", 4.2, InvalidArgumentType),
        ("seed", True, InvalidArgumentType),
        ("chunk_size", 0, InvalidArgumentValue),
        ("coords", (1, 2), InvalidArgumentType),
        ("coords", (1, 2, "3"), InvalidArgumentType),
        ("fmt", "gl:b", InvalidArgumentValue),
        ("fmt", "", InvalidArgumentValue),
        ("options", {"Q": 1}, InvalidArgumentValue),
        ("options", {"q": "a&b=c"}, InvalidArgumentType),
        ("options", {"q": "a:b"}, InvalidArgumentType),
        ("options", {"q": float("nan")}, InvalidArgumentValue),
        ("options", {"q": None}, InvalidArgumentType),
    ],
)
def test_invalid_input_is_rejected_naming_the_field(
    field: str, value: object, error: type[Exception]
) -> None:
    with pytest.raises(error) as caught:
        chunk_key(**{**BASE, field: value})
    assert getattr(caught.value, "parameter", None) in {field, "cx", "cy", "cz"}
