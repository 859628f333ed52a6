"""Fractal sums and domain warping over any 2D or 3D evaluator of this package.

Each function exists twice: a numba kernel that other kernels call per sample
(``fbm3_kernel(kernel, seed, x, y, z, octaves, lacunarity, gain)``, where ``kernel`` is an
evaluator's scalar kernel such as ``opensimplex2s.noise3_improve_xz_kernel``), and a Python
function that takes the public evaluator itself and broadcasts array coordinates
(``fbm3(opensimplex2s.noise3_improve_xz, seed, x, y, z, octaves=4)``).

Octaves: octave ``i`` (from 0) samples ``kernel(seed_i, x * f_i, ...)`` with frequency
``f_0 = 1, f_i = f_(i-1) * lacunarity`` and amplitude ``a_0 = 1, a_i = a_(i-1) * gain``
(repeated products in float64, not ``pow``: a port must multiply step by step to get the
same bits for lacunarities that are not powers of two), and the per-octave seed is
``seed_i = seed + i`` with signed 64-bit wrap-around (so octaves are independent fields and a
client can reproduce them with any evaluator port). The table families (:mod:`perlin
<worldgen.noise.perlin>`, :mod:`value <worldgen.noise.value>`) take a permutation table where
the others take a seed: their kernels get, in the ``seed`` argument, the (octaves, 512) tables of
seeds ``seed + i`` (``perlin.noise2.permutation_tables(seed, octaves)``), and octave ``i`` uses
row ``i``, so it is again ``perlin.noise2(seed + i, ...)``. Sums are taken in float64 and normalised
by ``sum(a_i)``, so:

- ``fbm``: ``sum(a_i * n_i) / sum(a_i)``, in [-1, 1].
- ``ridged``: ``sum(a_i * (1 - |n_i|)) / sum(a_i)``, in [0, 1]; sharp crests where a noise
  crosses zero (mountain ridges, river valleys).
- ``billow``: ``sum(a_i * (2 |n_i| - 1)) / sum(a_i)``, in [-1, 1]; rounded hills.
- ``warp2`` / ``warp3``: the coordinates displaced by ``amplitude`` times one noise per axis,
  axis ``k`` sampled with seed ``seed + k`` at ``frequency`` times the coordinates.

The kernels are inlined into their callers (numba ``inline="always"``): a kernel passed on as
a value into a call that stays a call would be a process-local address, and the caller could not
be cached on disk; inlined, every call is direct. The values are the same either way.

Results of the Python functions are float64 arrays of the broadcast shape, or a Python float
for scalar input. Everything is deterministic: no fastmath, fixed summation order.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from numba import types
from numba.extending import overload

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.noise._api import as_coordinates
from worldgen.noise.seeds import check_seed

Evaluator = Callable[..., Any]
"""A public evaluator of this package (it carries its scalar numba kernel as ``.kernel``)."""

FractalResult = Any
"""A Python float for scalar coordinates, else a float64 array of the broadcast shape."""

MAX_OCTAVES = 16
"""More octaves than this add detail below float32 resolution at any useful frequency."""


def _octave_seed(seed, octave):  # unannotated: numba matches it against the overloads
    """The key of octave ``octave``: ``seed + octave`` (int64, wrapping), or row ``octave`` of
    a table family's (octaves, 512) permutation tables (numba picks by the argument's type)."""
    raise NotImplementedError("called from numba kernels only")


@overload(_octave_seed)
def _octave_seed_overload(seed, octave):
    if isinstance(seed, types.Array):
        return lambda seed, octave: seed[octave]
    # int64 + int64 wraps at 2**63 (numba has no overflow check), as the docstring promises.
    return lambda seed, octave: np.int64(seed) + np.int64(octave)


@numba.njit(cache=True, nogil=True)
def _identity(value):
    return value


@numba.njit(cache=True, nogil=True)
def _ridge(value):
    return 1.0 - abs(value)


@numba.njit(cache=True, nogil=True)
def _billow(value):
    return 2.0 * abs(value) - 1.0


@numba.njit(cache=True, nogil=True, inline="always")  # inlined: see the module docstring
def _octave_sum2(kernel, shape, seed, x, y, octaves, lacunarity, gain):
    """``sum(a_i * shape(n_i)) / sum(a_i)`` over the octaves of a 2D kernel (module doc)."""
    total = 0.0
    norm = 0.0
    frequency = 1.0
    amplitude = 1.0
    for octave in range(octaves):
        value = kernel(_octave_seed(seed, octave), x * frequency, y * frequency)
        total += amplitude * shape(value)
        norm += amplitude
        frequency *= lacunarity
        amplitude *= gain
    return total / norm


@numba.njit(cache=True, nogil=True, inline="always")
def _octave_sum3(kernel, shape, seed, x, y, z, octaves, lacunarity, gain):
    """``sum(a_i * shape(n_i)) / sum(a_i)`` over the octaves of a 3D kernel (module doc)."""
    total = 0.0
    norm = 0.0
    frequency = 1.0
    amplitude = 1.0
    for octave in range(octaves):
        value = kernel(_octave_seed(seed, octave), x * frequency, y * frequency, z * frequency)
        total += amplitude * shape(value)
        norm += amplitude
        frequency *= lacunarity
        amplitude *= gain
    return total / norm


@numba.njit(cache=True, nogil=True, inline="always")
def fbm2_kernel(kernel, seed, x, y, octaves, lacunarity, gain):
    """fBm of a 2D evaluator kernel at (x, y): float64 in [-1, 1]."""
    return _octave_sum2(kernel, _identity, seed, x, y, octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True, inline="always")
def fbm3_kernel(kernel, seed, x, y, z, octaves, lacunarity, gain):
    """fBm of a 3D evaluator kernel at (x, y, z): float64 in [-1, 1]."""
    return _octave_sum3(kernel, _identity, seed, x, y, z, octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True, inline="always")
def ridged2_kernel(kernel, seed, x, y, octaves, lacunarity, gain):
    """Ridged multi-octave noise of a 2D kernel at (x, y): float64 in [0, 1]."""
    return _octave_sum2(kernel, _ridge, seed, x, y, octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True, inline="always")
def ridged3_kernel(kernel, seed, x, y, z, octaves, lacunarity, gain):
    """Ridged multi-octave noise of a 3D kernel at (x, y, z): float64 in [0, 1]."""
    return _octave_sum3(kernel, _ridge, seed, x, y, z, octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True, inline="always")
def billow2_kernel(kernel, seed, x, y, octaves, lacunarity, gain):
    """Billow noise of a 2D kernel at (x, y): float64 in [-1, 1]."""
    return _octave_sum2(kernel, _billow, seed, x, y, octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True, inline="always")
def billow3_kernel(kernel, seed, x, y, z, octaves, lacunarity, gain):
    """Billow noise of a 3D kernel at (x, y, z): float64 in [-1, 1]."""
    return _octave_sum3(kernel, _billow, seed, x, y, z, octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True, inline="always")
def warp2_kernel(kernel, seed, x, y, amplitude, frequency):
    """Domain-warped coordinates (x', y'): each axis displaced by ``amplitude`` times a noise."""
    dx = kernel(_octave_seed(seed, 0), x * frequency, y * frequency)
    dy = kernel(_octave_seed(seed, 1), x * frequency, y * frequency)
    return x + amplitude * dx, y + amplitude * dy


@numba.njit(cache=True, nogil=True, inline="always")
def warp3_kernel(kernel, seed, x, y, z, amplitude, frequency):
    """Domain-warped (x', y', z'): each axis displaced by ``amplitude`` times a noise."""
    fx = x * frequency
    fy = y * frequency
    fz = z * frequency
    dx = kernel(_octave_seed(seed, 0), fx, fy, fz)
    dy = kernel(_octave_seed(seed, 1), fx, fy, fz)
    dz = kernel(_octave_seed(seed, 2), fx, fy, fz)
    return x + amplitude * dx, y + amplitude * dy, z + amplitude * dz


@numba.njit(cache=True, nogil=True)
def _octaves2_array(fractal, kernel, seed, xs, ys, octaves, lacunarity, gain, out):
    for i in range(out.size):
        out[i] = fractal(kernel, seed, xs[i], ys[i], octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True)
def _octaves3_array(fractal, kernel, seed, xs, ys, zs, octaves, lacunarity, gain, out):
    for i in range(out.size):
        out[i] = fractal(kernel, seed, xs[i], ys[i], zs[i], octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True)
def _warp2_array(kernel, seed, xs, ys, amplitude, frequency, out):
    for i in range(xs.size):
        out[0, i], out[1, i] = warp2_kernel(kernel, seed, xs[i], ys[i], amplitude, frequency)


@numba.njit(cache=True, nogil=True)
def _warp3_array(kernel, seed, xs, ys, zs, amplitude, frequency, out):
    for i in range(xs.size):
        out[0, i], out[1, i], out[2, i] = warp3_kernel(
            kernel, seed, xs[i], ys[i], zs[i], amplitude, frequency
        )


def _octave_keys(evaluator: Callable[..., Any], seed: int, count: int) -> Any:
    """What the kernels take as ``seed``: the int64 seed, or for a table family (evaluators
    carrying ``permutation_tables``: Perlin, value noise) the tables of seeds seed..seed+count-1."""
    tables = getattr(evaluator, "permutation_tables", None)
    return np.int64(seed) if tables is None else tables(seed, count)


def _kernel_of(evaluator: Callable[..., Any], dimensions: int) -> Any:
    kernel = getattr(evaluator, "kernel", None)
    if kernel is None:
        raise InvalidArgumentType(
            f"noise must be a {dimensions}D evaluator of worldgen.noise "
            f"(e.g. opensimplex2s.noise{dimensions}...), got {evaluator!r}",
            parameter="noise",
        )
    return kernel


def _check_octaves(octaves: object, lacunarity: object, gain: object) -> tuple[int, float, float]:
    if isinstance(octaves, bool) or not isinstance(octaves, int | np.integer):
        raise InvalidArgumentType(
            f"octaves must be an int in [1, {MAX_OCTAVES}], got {octaves!r}", parameter="octaves"
        )
    if not 1 <= int(octaves) <= MAX_OCTAVES:
        raise InvalidArgumentValue(
            f"octaves must be in [1, {MAX_OCTAVES}], got {octaves}", parameter="octaves"
        )
    checked = []
    for name, value in (("lacunarity", lacunarity), ("gain", gain)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            raise InvalidArgumentType(
                f"{name} must be a real number, got {value!r}", parameter=name
            )
        if not (np.isfinite(value) and 0.0 < float(value) <= 16.0):
            raise InvalidArgumentValue(f"{name} must be in (0, 16], got {value}", parameter=name)
        checked.append(float(value))
    return int(octaves), checked[0], checked[1]


def _flat_broadcast(arrays: list[npt.NDArray[np.float64]]) -> tuple[list[Any], tuple[int, ...]]:
    shape = np.broadcast_shapes(*(a.shape for a in arrays))
    return [np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in arrays], shape


def _octaves(
    fractal: Any,
    dimensions: int,
    evaluator: Callable[..., Any],
    seed: object,
    coordinates: tuple[object, ...],
    octaves: object,
    lacunarity: object,
    gain: object,
) -> Any:
    kernel = _kernel_of(evaluator, dimensions)
    checked_seed = check_seed(seed)
    count, lac, gn = _check_octaves(octaves, lacunarity, gain)
    keys = _octave_keys(evaluator, checked_seed, count)
    arrays, scalar = as_coordinates(coordinates)
    flat, shape = _flat_broadcast(arrays)
    out = np.empty(flat[0].size, dtype=np.float64)  # every element written by the loop
    array_loop = _octaves2_array if dimensions == 2 else _octaves3_array
    # numba's Dispatcher stub does not model star-arguments
    array_loop(fractal, kernel, keys, *flat, count, lac, gn, out)  # type: ignore[call-arg]
    return float(out[0]) if scalar else out.reshape(shape)


def fbm2(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    octaves: int = 4,
    lacunarity: float = 2.0,
    gain: float = 0.5,
) -> FractalResult:
    """fBm of the 2D evaluator ``noise`` (e.g. ``opensimplex2s.noise2``); float64 in [-1, 1]."""
    return _octaves(fbm2_kernel, 2, noise, seed, (x, y), octaves, lacunarity, gain)


def fbm3(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    z: npt.ArrayLike,
    *,
    octaves: int = 4,
    lacunarity: float = 2.0,
    gain: float = 0.5,
) -> FractalResult:
    """fBm of the 3D evaluator ``noise``; float64 in [-1, 1]."""
    return _octaves(fbm3_kernel, 3, noise, seed, (x, y, z), octaves, lacunarity, gain)


def ridged2(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    octaves: int = 4,
    lacunarity: float = 2.0,
    gain: float = 0.5,
) -> FractalResult:
    """Ridged noise of the 2D evaluator ``noise``; float64 in [0, 1]."""
    return _octaves(ridged2_kernel, 2, noise, seed, (x, y), octaves, lacunarity, gain)


def ridged3(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    z: npt.ArrayLike,
    *,
    octaves: int = 4,
    lacunarity: float = 2.0,
    gain: float = 0.5,
) -> FractalResult:
    """Ridged noise of the 3D evaluator ``noise``; float64 in [0, 1]."""
    return _octaves(ridged3_kernel, 3, noise, seed, (x, y, z), octaves, lacunarity, gain)


def billow2(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    octaves: int = 4,
    lacunarity: float = 2.0,
    gain: float = 0.5,
) -> FractalResult:
    """Billow noise of the 2D evaluator ``noise``; float64 in [-1, 1]."""
    return _octaves(billow2_kernel, 2, noise, seed, (x, y), octaves, lacunarity, gain)


def billow3(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    z: npt.ArrayLike,
    *,
    octaves: int = 4,
    lacunarity: float = 2.0,
    gain: float = 0.5,
) -> FractalResult:
    """Billow noise of the 3D evaluator ``noise``; float64 in [-1, 1]."""
    return _octaves(billow3_kernel, 3, noise, seed, (x, y, z), octaves, lacunarity, gain)


def _check_warp(amplitude: object, frequency: object) -> tuple[float, float]:
    checked = []
    for name, value in (("amplitude", amplitude), ("frequency", frequency)):
        if isinstance(value, bool) or not isinstance(value, int | float | np.number):
            raise InvalidArgumentType(
                f"{name} must be a real number, got {value!r}", parameter=name
            )
        if not np.isfinite(value):
            raise InvalidArgumentValue(f"{name} must be finite, got {value}", parameter=name)
        checked.append(float(value))
    return checked[0], checked[1]


def warp2(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    *,
    amplitude: float = 1.0,
    frequency: float = 1.0,
) -> Any:
    """Domain-warped 2D coordinates: a (2, *shape) float64 array, or a tuple for scalars."""
    kernel = _kernel_of(noise, 2)
    keys = _octave_keys(noise, check_seed(seed), 2)
    amp, freq = _check_warp(amplitude, frequency)
    arrays, scalar = as_coordinates((x, y))
    flat, shape = _flat_broadcast(arrays)
    out = np.empty((2, flat[0].size), dtype=np.float64)  # every element written by the loop
    _warp2_array(kernel, keys, *flat, amp, freq, out)  # type: ignore[call-arg]
    return (float(out[0, 0]), float(out[1, 0])) if scalar else out.reshape((2, *shape))


def warp3(
    noise: Evaluator,
    seed: int,
    x: npt.ArrayLike,
    y: npt.ArrayLike,
    z: npt.ArrayLike,
    *,
    amplitude: float = 1.0,
    frequency: float = 1.0,
) -> Any:
    """Domain-warped 3D coordinates: a (3, *shape) float64 array, or a tuple for scalars."""
    kernel = _kernel_of(noise, 3)
    keys = _octave_keys(noise, check_seed(seed), 3)
    amp, freq = _check_warp(amplitude, frequency)
    arrays, scalar = as_coordinates((x, y, z))
    flat, shape = _flat_broadcast(arrays)
    out = np.empty((3, flat[0].size), dtype=np.float64)  # every element written by the loop
    _warp3_array(kernel, keys, *flat, amp, freq, out)  # type: ignore[call-arg]
    if scalar:
        return float(out[0, 0]), float(out[1, 0]), float(out[2, 0])
    return out.reshape((3, *shape))
