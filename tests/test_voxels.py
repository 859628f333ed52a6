"""Voxel encodings: raw, npy and the documented palette + RLE, round trips and rejection."""

from __future__ import annotations

import io

import numpy as np
import pytest

from worldgen import World
from worldgen.errors import InvalidArgumentValue
from worldgen.formats import voxels


def _cases() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    half = np.zeros((16, 16, 16), np.uint8)
    half[:8] = 1
    return {
        "uniform-air": np.zeros((32, 32, 32), np.uint8),
        "uniform-stone-64": np.ones((64, 64, 64), np.uint8),
        "half": half,
        "many-materials": rng.integers(0, 256, size=(32, 32, 32), dtype=np.uint8),
        "checkerboard": (np.indices((16, 16, 16)).sum(axis=0) % 2).astype(np.uint8),
        "terrain": World(8, "default").chunk(3, 0, -2).materials,
    }


CASES = _cases()


@pytest.mark.parametrize("name", CASES)
def test_rle_round_trip(name: str) -> None:
    materials = CASES[name]
    assert np.array_equal(voxels.decode_rle(voxels.encode_rle(materials)), materials)


@pytest.mark.parametrize("name", CASES)
def test_raw_and_npy_round_trip(name: str) -> None:
    materials = CASES[name]
    raw = voxels.encode_raw(materials)
    assert len(raw) == materials.size
    assert np.array_equal(voxels.decode_raw(raw, materials.shape[0]), materials)
    loaded = np.load(io.BytesIO(voxels.encode_npy(materials)), allow_pickle=False)
    assert loaded.dtype == np.uint8
    assert np.array_equal(loaded, materials)


def test_raw_layout_is_y_z_x() -> None:
    materials = np.zeros((16, 16, 16), np.uint8)
    materials[2, 3, 5] = 7  # y = 2, z = 3, x = 5
    raw = voxels.encode_raw(materials)
    assert raw[(2 * 16 + 3) * 16 + 5] == 7
    assert raw.count(7) == 1


def test_rle_worked_example_of_the_docstring() -> None:
    expected = bytes.fromhex("5747524c 01 10 02 00 0001 02000000 018010 008010")
    assert voxels.encode_rle(CASES["half"]) == expected


def test_rle_of_a_uniform_chunk_is_tiny() -> None:
    assert len(voxels.encode_rle(CASES["uniform-air"])) == 8 + 1 + 4 + 1 + 3


def _valid() -> bytes:
    return voxels.encode_rle(CASES["half"])


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (b"", "shorter"),
        (b"XXXX" + _valid()[4:], "magic"),
        (_valid()[:4] + b"\x02" + _valid()[5:], "version"),
        (_valid()[:5] + b"\x11" + _valid()[6:], "bad header"),
        (_valid()[:-1], "truncated"),
        (_valid() + b"\x00", "left"),
        (_valid()[:8] + b"\x01\x00" + _valid()[10:], "ascending"),
        (_valid()[:14] + b"\x05" + _valid()[15:], "out of range"),
        (_valid()[:17] + b"\x01" + _valid()[18:], "repeats"),
        (_valid()[:15] + b"\x00" + _valid()[16:], "truncated|>= 1"),
    ],
)
def test_rle_decoder_rejects_defects(data: bytes, message: str) -> None:
    with pytest.raises(InvalidArgumentValue, match=message):
        voxels.decode_rle(data)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((8, 8, 8), np.uint8),
        np.zeros((32, 32, 16), np.uint8),
        np.zeros((16, 16, 16), np.int64),
    ],
)
def test_encoders_reject_bad_arrays(bad: np.ndarray) -> None:
    with pytest.raises(InvalidArgumentValue):
        voxels.encode_rle(bad)
