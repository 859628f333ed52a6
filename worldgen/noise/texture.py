"""Noise textures: square grayscale images of fBm, optionally tiling and as looping animations.

What ``worldgen texture`` and ``GET /v1/noise/{family}.png`` draw. Pixel (row j, column i) of a
``size`` x ``size`` texture samples the world point ``(i * frequency, j * frequency)``; the value
is fBm over ``octaves`` octaves (lacunarity 2, gain 1/2, octave k with seed ``seed + k``, the
sums of :mod:`worldgen.noise.fractal`), mapped from [-1, 1] to gray levels 0..255.

- ``period`` (pixels): the texture repeats every ``period`` pixels on both axes, so an image
  whose ``size`` is a multiple of it tiles seamlessly. Perlin and value noise use integer lattice
  periods (``period * frequency`` must be a whole number of cells); the OpenSimplex2 families
  sample their 4D noise on a torus (:mod:`worldgen.noise.tileable`), any period.
- ``frames``: a looping animation. Time runs once around a loop of ``LOOP_LENGTH`` world units:
  for Perlin and value noise as a third, periodic axis (so a texture can tile and loop at once),
  for OpenSimplex2 on a circle in the Z/W plane of the 4D noise, the image plane X/Y (which is
  why those cannot also tile: that would take six dimensions). Frame ``frames`` would be frame
  0 again, bit for bit, so the last frame leads into the first with no jump.

Everything is deterministic; PNG bytes come from Pillow's encoder.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import math
from collections.abc import Callable
from typing import Any

import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue, UnknownNoiseFamily
from worldgen.noise import opensimplex2f, opensimplex2s, perlin, tileable, value
from worldgen.noise.fractal import MAX_OCTAVES
from worldgen.noise.seeds import check_seed

LATTICE_FAMILIES = ("perlin", "value")
SIMPLEX_FAMILIES = ("opensimplex2s", "opensimplex2f")
FAMILIES = (*SIMPLEX_FAMILIES, *LATTICE_FAMILIES)
"""Texture families, by the names the CLI and the HTTP route take."""

MAX_SIZE = 4096
"""Largest texture edge in pixels (16 M samples per octave)."""
MAX_FRAMES = 360
"""Longest animation: 15 s at 24 frames per second."""
MIN_FREQUENCY = 1e-6
MAX_FREQUENCY = 1.0
"""World units per pixel: beyond 1 the noise aliases (more than one lattice cell per pixel)."""
LACUNARITY = 2.0
GAIN = 0.5
LOOP_LENGTH = 2
"""World units of time per animation loop (an integer: the Perlin time axis's lattice period)."""
FRAME_MILLISECONDS = 40
"""Animation frame duration: 25 frames per second."""
GRAY_SCALE = 127.5
"""Maps [-1, 1] onto [0, 255]."""


@dataclasses.dataclass(frozen=True)
class TextureSpec:
    """A checked texture request (see :func:`check_texture`)."""

    family: str
    seed: int
    size: int
    frequency: float
    octaves: int
    period: int | None
    frames: int | None


def _check_int(name: str, value: object, low: int, high: int) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InvalidArgumentType(
            f"{name} must be an int in [{low}, {high}], got {value!r}", parameter=name
        )
    if not low <= int(value) <= high:
        raise InvalidArgumentValue(
            f"{name} must be in [{low}, {high}], got {value}", parameter=name
        )
    return int(value)


def check_texture(
    family: object,
    seed: object,
    size: object,
    frequency: object,
    octaves: object = 1,
    period: object = None,
    frames: object = None,
) -> TextureSpec:
    """Validate a texture request; raise ``InvalidArgumentType``/``Value`` naming the parameter.

    family : one of :data:`FAMILIES` (else ``UnknownNoiseFamily``)
    seed : int in the signed 64-bit range
    size : edge in pixels, 1..MAX_SIZE
    frequency : world units per pixel, in [MIN_FREQUENCY, MAX_FREQUENCY]
    octaves : 1..16
    period : None, or pixels 1..MAX_SIZE; for Perlin and value noise ``period * frequency``
        must be a whole number
    frames : None, or 2..MAX_FRAMES (not with ``period`` for the OpenSimplex2 families)
    """
    if family not in FAMILIES:
        raise UnknownNoiseFamily(
            f"family must be one of {', '.join(FAMILIES)}, got {family!r}", parameter="family"
        )
    checked_seed = check_seed(seed)
    checked_size = _check_int("size", size, 1, MAX_SIZE)
    if isinstance(frequency, bool) or not isinstance(frequency, int | float | np.number):
        raise InvalidArgumentType(
            f"frequency must be a number, got {frequency!r}", parameter="frequency"
        )
    if not (math.isfinite(frequency) and MIN_FREQUENCY <= float(frequency) <= MAX_FREQUENCY):
        raise InvalidArgumentValue(
            f"frequency must be in [{MIN_FREQUENCY}, {MAX_FREQUENCY}] world units per pixel, "
            f"got {frequency}",
            parameter="frequency",
        )
    checked_octaves = _check_int("octaves", octaves, 1, MAX_OCTAVES)
    checked_period = None if period is None else _check_int("period", period, 1, MAX_SIZE)
    checked_frames = None if frames is None else _check_int("frames", frames, 2, MAX_FRAMES)
    if checked_period is not None and family in LATTICE_FAMILIES:
        cells = checked_period * float(frequency)
        if cells != math.floor(cells):
            raise InvalidArgumentValue(
                f"{family} noise tiles on its lattice: period * frequency must be a whole number "
                f"of cells, got {checked_period} * {frequency} = {cells!r} (try frequency "
                f"{max(1, round(cells))} / {checked_period})",
                parameter="period",
            )
    if checked_period is not None and checked_frames is not None and family in SIMPLEX_FAMILIES:
        raise InvalidArgumentValue(
            f"{family} textures cannot tile and loop at once (that would take 6D noise): "
            "drop period or frames, or use perlin or value",
            parameter="period",
        )
    return TextureSpec(
        family,
        checked_seed,
        checked_size,
        float(frequency),
        checked_octaves,
        checked_period,
        checked_frames,
    )


_LATTICE_NOISE: dict[str, tuple[Callable[..., Any], Callable[..., Any]]] = {
    "perlin": (perlin.noise2, perlin.noise3),
    "value": (value.noise2, value.noise3),
}
_SIMPLEX_NOISE: dict[str, tuple[Callable[..., Any], Callable[..., Any], Callable[..., Any]]] = {
    "opensimplex2s": (
        opensimplex2s.noise2,
        tileable.opensimplex2s_noise2,
        opensimplex2s.noise4_improve_xy_improve_zw,
    ),
    "opensimplex2f": (
        opensimplex2f.noise2,
        tileable.opensimplex2f_noise2,
        opensimplex2f.noise4_improve_xy_improve_zw,
    ),
}


def _octave(
    spec: TextureSpec, seed: int, scale: float, frame: int, axis: npt.NDArray[np.float64]
) -> Any:
    """One octave at frequency multiplier ``scale``: a (size, size) array, [row, column]."""
    x, y = axis[None, :], axis[:, None]
    # World units of one period and of one loop at this octave.
    period = None if spec.period is None else spec.period * spec.frequency * scale
    loop = LOOP_LENGTH * scale
    time = None if spec.frames is None else frame / spec.frames * loop
    if spec.family in LATTICE_FAMILIES:
        noise2, noise3 = _LATTICE_NOISE[spec.family]
        cells = None if period is None else round(period)
        if time is None:
            return noise2(seed, x, y, period=None if cells is None else (cells, cells))
        plane = cells if cells is not None else perlin.PERIOD
        return noise3(seed, x, y, time, period=(plane, plane, round(loop)))
    plain, tiled, noise4 = _SIMPLEX_NOISE[spec.family]
    if time is not None:
        z, w = tileable.torus(time, loop)
        return noise4(seed, x, y, z, w)
    if period is not None:
        return tiled(seed, x, y, period=(period, period))
    return plain(seed, x, y)


def render(spec: TextureSpec, frame: int = 0) -> npt.NDArray[np.float64]:
    """The fBm of one frame (0 for a still texture): (size, size) float64 in [-1, 1], [row, col].

    Octave sums as :mod:`worldgen.noise.fractal` (float64, seed + k wrapping at 64 bits), so a
    still texture without a period is ``fractal.fbm2`` of the family's ``noise2`` at the pixels.
    """
    axis = np.arange(spec.size, dtype=np.float64) * spec.frequency
    total = np.zeros((spec.size, spec.size))
    norm = 0.0
    scale = 1.0
    amplitude = 1.0
    for octave in range(spec.octaves):
        seed = (spec.seed + octave + 2**63) % 2**64 - 2**63
        total += amplitude * _octave(spec, seed, scale, frame, axis * scale)
        norm += amplitude
        scale *= LACUNARITY
        amplitude *= GAIN
    result: npt.NDArray[np.float64] = total / norm
    return result


def to_gray(values: npt.NDArray[np.float64]) -> npt.NDArray[np.uint8]:
    """Values in [-1, 1] as 8-bit gray levels (-1 black, 1 white), rounded to nearest."""
    return np.clip(np.rint((values + 1.0) * GRAY_SCALE), 0, 255).astype(np.uint8)


def texture_png(spec: TextureSpec) -> bytes:
    """The texture as PNG bytes: a grayscale still, or for ``spec.frames`` an animated PNG that
    loops forever at ``FRAME_MILLISECONDS`` per frame."""
    from PIL import Image  # Pillow is only needed for pictures

    count = spec.frames or 1
    images = [Image.fromarray(to_gray(render(spec, frame)), mode="L") for frame in range(count)]
    buffer = io.BytesIO()
    if count == 1:
        images[0].save(buffer, format="PNG")
    else:
        images[0].save(
            buffer,
            format="PNG",
            save_all=True,
            append_images=images[1:],
            duration=FRAME_MILLISECONDS,
            loop=0,
        )
    return buffer.getvalue()


@functools.cache
def _warm_textures() -> None:
    """Compile what a texture request runs for every family: a still, a tileable and an
    animated texture (frames evaluate the loop's torus one scalar at a time)."""
    for family in FAMILIES:
        for period, frames in ((None, None), (2, None), (None, 2)):
            render(check_texture(family, 0, 2, 0.5, 2, period, frames), frame=1)


_warmup.register(_warm_textures)
