"""Noise textures: fBm stills, tiles without seams, animations that loop without a jump, CLI."""

from __future__ import annotations

import io
import itertools
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray
from PIL import Image, ImageSequence

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue, UnknownNoiseFamily
from worldgen.noise import fractal, opensimplex2s, perlin, texture, value

TIMEOUT_SECONDS = 120  # a cold numba cache compiles for about a minute


def seam_steps(image: NDArray[np.float64], size: int) -> tuple[float, float]:
    """(largest step across the seams of a 2 x 2 tiling, largest step inside the tile)."""
    tiled = np.tile(image.astype(np.float64), (2, 2))
    across = []
    inside = []
    for axis in (0, 1):
        steps = np.abs(np.diff(tiled, axis=axis))
        across.append(np.take(steps, size - 1, axis=axis).max())
        inside.append(np.delete(steps, size - 1, axis=axis).max())
    return max(across), max(inside)


def loop_steps(frames: list[NDArray[np.float64]]) -> tuple[float, list[float]]:
    """(mean step from the last frame to the first, mean steps between consecutive frames)."""
    steps = [float(np.abs(b - a).mean()) for a, b in itertools.pairwise(frames)]
    return float(np.abs(frames[0] - frames[-1]).mean()), steps


@pytest.mark.parametrize(
    ("family", "noise2"),
    [("perlin", perlin.noise2), ("value", value.noise2), ("opensimplex2s", opensimplex2s.noise2)],
)
def test_a_still_is_the_fractal_fbm_of_the_family(family: str, noise2: Callable[..., Any]) -> None:
    spec = texture.check_texture(family, 11, 48, 1 / 16, 3)
    pixels = np.arange(48) / 16
    expected = fractal.fbm2(noise2, 11, pixels[None, :], pixels[:, None], octaves=3)
    assert np.array_equal(texture.render(spec), expected)


@pytest.mark.parametrize("family", texture.FAMILIES)
def test_a_periodic_texture_tiles_without_a_seam(family: str) -> None:
    spec = texture.check_texture(family, 4, 128, 1 / 16, 3, period=128)
    image = texture.render(spec)
    across, inside = seam_steps(image, 128)
    assert across <= inside
    # A period of half the size repeats inside the image, bit for bit.
    half = texture.render(texture.check_texture(family, 4, 128, 1 / 16, 3, period=64))
    assert np.array_equal(half[:, :64], half[:, 64:])
    assert np.array_equal(half[:64, :], half[64:, :])


def test_without_a_period_the_tiling_has_a_seam() -> None:
    across, inside = seam_steps(
        texture.render(texture.check_texture("perlin", 4, 128, 1 / 16, 3)), 128
    )
    assert across > inside


@pytest.mark.parametrize("family", texture.FAMILIES)
def test_an_animation_loops_without_a_jump(family: str) -> None:
    spec = texture.check_texture(family, 2, 48, 1 / 16, 2, frames=24)
    frames = [texture.render(spec, frame) for frame in range(24)]
    across, steps = loop_steps(frames)
    assert across <= max(steps)
    assert across >= 0.5 * min(steps)  # the loop step is a step like the others, not a pause
    # Frame 24 would be frame 0 again, bit for bit.
    assert np.array_equal(texture.render(spec, 24), frames[0])


def test_perlin_tiles_and_loops_at_once() -> None:
    spec = texture.check_texture("perlin", 2, 64, 1 / 16, 2, period=64, frames=12)
    for frame in (0, 5, 11):
        across, inside = seam_steps(texture.render(spec, frame), 64)
        assert across <= inside


def test_gray_levels_span_the_byte_range() -> None:
    gray = texture.to_gray(np.array([-1.0, -0.5, 0.0, 0.5, 1.0]))
    assert gray.tolist() == [0, 64, 128, 191, 255]


@pytest.mark.parametrize(
    ("kwargs", "error", "parameter"),
    [
        ({"family": "simplex"}, UnknownNoiseFamily, "family"),
        ({"size": 0}, InvalidArgumentValue, "size"),
        ({"size": 4097}, InvalidArgumentValue, "size"),
        ({"size": 2.0}, InvalidArgumentType, "size"),
        ({"frequency": 0.0}, InvalidArgumentValue, "frequency"),
        ({"frequency": float("nan")}, InvalidArgumentValue, "frequency"),
        ({"frequency": "0.1"}, InvalidArgumentType, "frequency"),
        ({"octaves": 0}, InvalidArgumentValue, "octaves"),
        ({"octaves": 17}, InvalidArgumentValue, "octaves"),
        ({"seed": 2**63}, InvalidArgumentValue, "seed"),
        ({"period": 0}, InvalidArgumentValue, "period"),
        ({"period": 100}, InvalidArgumentValue, "period"),  # 100 / 32 cells: not whole
        ({"frames": 1}, InvalidArgumentValue, "frames"),
        ({"family": "opensimplex2f", "period": 64, "frames": 8}, InvalidArgumentValue, "period"),
    ],
)
def test_bad_requests_name_their_parameter(
    kwargs: dict[str, object], error: type[Exception], parameter: str
) -> None:
    args: dict[str, object] = {"family": "perlin", "seed": 1, "size": 64, "frequency": 1 / 32}
    args.update(kwargs)
    with pytest.raises(error) as raised:
        texture.check_texture(**args)
    assert getattr(raised.value, "parameter", None) == parameter


# --- the CLI --------------------------------------------------------------------------------


def worldgen(*args: str) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        [sys.executable, "-m", "worldgen.tools.cli", *args],
        capture_output=True,
        timeout=TIMEOUT_SECONDS,
        check=False,
    )


def test_cli_writes_a_tile(tmp_path: Path) -> None:
    out = tmp_path / "tile.png"
    result = worldgen(
        "texture", "--family", "opensimplex2s", "--size", "96", "--period", "96",
        "--frequency", "1/24", "--octaves", "3", "-o", str(out),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr.decode()
    image = Image.open(io.BytesIO(out.read_bytes()))
    assert (image.size, image.mode) == ((96, 96), "L")
    spec = texture.check_texture("opensimplex2s", 0, 96, 1 / 24, 3, period=96)
    assert np.array_equal(np.asarray(image), texture.to_gray(texture.render(spec)))


def test_cli_writes_an_animated_png_that_loops(tmp_path: Path) -> None:
    out = tmp_path / "loop.png"
    result = worldgen(
        "texture", "--family", "perlin", "--size", "64", "--frames", "30",
        "--period", "64", "--frequency", "1/16", "-o", str(out),
    )  # fmt: skip
    assert result.returncode == 0, result.stderr.decode()
    animation = Image.open(io.BytesIO(out.read_bytes()))
    assert getattr(animation, "n_frames", 1) == 30
    assert animation.info["loop"] == 0  # forever
    frames = [
        np.asarray(f.convert("L"), dtype=np.float64) for f in ImageSequence.Iterator(animation)
    ]
    across, steps = loop_steps(frames)
    assert across <= max(steps)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--family", "perlin", "--size", "64", "--period", "50"), "whole number of cells"),
        (("--family", "opensimplex2s", "--size", "64", "--period", "64", "--frames", "4"), "6D"),
        (("--family", "perlin", "--size", "99999"), "size must be in"),
    ],
)
def test_cli_bad_input_is_one_line_and_status_2(
    tmp_path: Path, args: tuple[str, ...], message: str
) -> None:
    result = worldgen("texture", *args, "-o", str(tmp_path / "x.png"))
    stderr = result.stderr.decode()
    assert result.returncode == 2
    assert message in stderr
    assert len(stderr.strip().splitlines()) == 1


def test_cli_help_names_the_command() -> None:
    result = worldgen("texture", "--help")
    assert result.returncode == 0
    assert "usage: worldgen texture" in result.stdout.decode()
