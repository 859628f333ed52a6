"""Shared machinery of the square-lattice families (improved Perlin and value noise).

Both hash a lattice vertex through a 256-entry permutation table, as Ken Perlin's 2002
reference ``ImprovedNoise`` does: vertex (X, Y, Z) gets ``p[p[p[X] + Y] + Z]`` with each
coordinate reduced to 0..255 and ``p`` the table written twice (512 entries) so the sums
need no wrap. This module holds the table, the per-seed shuffle, the period checks, the cell
and fade helpers, and the decorator that turns table kernels into public evaluators.

**Seeds.** Seed ``REFERENCE_SEED`` (0) uses the reference permutation itself. Any other seed
shuffles it with a Fisher-Yates shuffle driven by SplitMix64::

    state = seed mod 2**64
    for i = 255, 254, ..., 1:
        state = (state + 0x9E3779B97F4A7C15) mod 2**64
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) mod 2**64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) mod 2**64
        z = z ^ (z >> 31)
        j = z mod (i + 1)
        swap table[i] and table[j]

(``z mod (i + 1)`` favours small j by less than 2**-55: invisible.) Worked example: seed 1
starts the table ``[92, 220, 68, 237, 109, 183, ...]`` (the tests check it). Kernels stay pure
functions of their arguments: they take the table, which :func:`permutation` computes from the
seed and memoises.

**Periods.** A lattice coordinate is reduced modulo its axis's period before it is hashed, so
with integer periods the noise repeats exactly: ``noise(x + px, y) == noise(x, y)`` wherever
``x + px`` is exact in float64. Without a period the reduction is modulo 256, which is what the
reference's ``& 255`` does: the reference itself repeats every 256 units on every axis.

**Precision.** The cell is ``floor(x)`` reduced in int64 (beyond 2**53, where every float64 is
an integer, by the exact ``fmod``), the offset ``x - floor(x)`` in float64, so values far from
the origin are as smooth as near it.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import Any, TypeVar

import numba
import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.noise._api import check_call
from worldgen.noise._grid import _to_broadcast_layout, separable_axes

F = TypeVar("F", bound=Callable[..., Any])
Table = npt.NDArray[np.int64]
"""A doubled permutation table, (512,) int64 (:func:`permutation`)."""
Floats = npt.NDArray[np.float64]
Out = npt.NDArray[np.float32]

REFERENCE_SEED = 0
"""The seed whose table is the reference permutation, unshuffled."""

# Ken Perlin's permutation of 0..255 from the 2002 ImprovedNoise reference, in its order.
REFERENCE_PERMUTATION = (
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225,
    140, 36, 103, 30, 69, 142, 8, 99, 37, 240, 21, 10, 23, 190, 6, 148,
    247, 120, 234, 75, 0, 26, 197, 62, 94, 252, 219, 203, 117, 35, 11, 32,
    57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168, 68, 175,
    74, 165, 71, 134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122,
    60, 211, 133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244, 102, 143, 54,
    65, 25, 63, 161, 1, 216, 80, 73, 209, 76, 132, 187, 208, 89, 18, 169,
    200, 196, 135, 130, 116, 188, 159, 86, 164, 100, 109, 198, 173, 186, 3, 64,
    52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126, 255, 82, 85, 212,
    207, 206, 59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213,
    119, 248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43, 172, 9,
    129, 22, 39, 253, 19, 98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104,
    218, 246, 97, 228, 251, 34, 242, 193, 238, 210, 144, 12, 191, 179, 162, 241,
    81, 51, 145, 235, 249, 14, 239, 107, 49, 192, 214, 31, 181, 199, 106, 157,
    184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254, 138, 236, 205, 93,
    222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180,
)  # fmt: skip
TABLE_SIZE = 256
"""Entries of the permutation; lattice coordinates are reduced to 0..TABLE_SIZE - 1."""
HASH_MASK = TABLE_SIZE - 1
REFERENCE_PERIOD = TABLE_SIZE
"""The period of every axis without ``period=``: the reference's ``& 255``."""
MAX_PERIOD = 2**53
"""Largest period: beyond it ``x + period`` is not exact in float64, so nothing could repeat."""
EXACT_INTEGER = 2.0**53
"""From this magnitude on every float64 is an integer and no longer fits the int64 fast path's
exactness guarantee; the cell is reduced with ``fmod`` instead (exact in IEEE arithmetic)."""

# SplitMix64 (Steele, Lea and Flood 2014): increment and output-mix multipliers.
SPLITMIX_GAMMA = 0x9E3779B97F4A7C15
SPLITMIX_MIX_1 = 0xBF58476D1CE4E5B9
SPLITMIX_MIX_2 = 0x94D049BB133111EB
_MASK64 = (1 << 64) - 1
PERMUTATION_CACHE_SIZE = 4096
"""Tables kept per process (4 KiB each): every octave of a few hundred fields."""


def _splitmix_next(state: int) -> tuple[int, int]:
    """Advance SplitMix64 ``state`` (an unsigned 64-bit int); return (new state, output)."""
    state = (state + SPLITMIX_GAMMA) & _MASK64
    z = state
    z = ((z ^ (z >> 30)) * SPLITMIX_MIX_1) & _MASK64
    z = ((z ^ (z >> 27)) * SPLITMIX_MIX_2) & _MASK64
    return state, z ^ (z >> 31)


@functools.lru_cache(maxsize=PERMUTATION_CACHE_SIZE)
def permutation(seed: int) -> npt.NDArray[np.int64]:
    """The doubled permutation table of ``seed`` (an int in the signed 64-bit range).

    Returns a read-only (512,) int64 array ``p`` with ``p[i] == p[i + 256]``: the reference
    permutation for ``REFERENCE_SEED``, else its shuffle by the module docstring's procedure.
    """
    table = list(REFERENCE_PERMUTATION)
    if seed != REFERENCE_SEED:
        state = seed & _MASK64
        for i in range(TABLE_SIZE - 1, 0, -1):
            state, z = _splitmix_next(state)
            j = z % (i + 1)
            table[i], table[j] = table[j], table[i]
    doubled = np.array(table + table, dtype=np.int64)
    doubled.setflags(write=False)
    return doubled


def permutations(seed: int, count: int) -> npt.NDArray[np.int64]:
    """The tables of seeds ``seed, seed + 1, ..., seed + count - 1`` (signed 64-bit wrap).

    Returns a read-only (count, 512) int64 array: row ``i`` is ``permutation(seed + i)``, the
    per-octave tables that :mod:`worldgen.noise.fractal` passes where other families pass seeds.
    """
    rows = [permutation((seed + i + 2**63) % 2**64 - 2**63) for i in range(count)]
    tables = np.stack(rows)
    tables.setflags(write=False)
    return tables


def check_period(period: object, dimensions: int) -> tuple[int, ...] | None:
    """Return ``period`` as a tuple of ``dimensions`` ints in [1, MAX_PERIOD], or None.

    Accepts None (no period beyond the reference's 256) or a sequence of ints, one per axis.
    Anything else raises ``InvalidArgumentType``; ints out of range or the wrong count raise
    ``InvalidArgumentValue``.
    """
    if period is None:
        return None
    if isinstance(period, str | bytes) or not hasattr(period, "__len__"):
        raise InvalidArgumentType(
            f"period must be a tuple of {dimensions} ints, one per axis, got {period!r}",
            parameter="period",
        )
    values = list(period)  # type: ignore[call-overload]
    if len(values) != dimensions:
        raise InvalidArgumentValue(
            f"period must have {dimensions} entries, one per axis, got {len(values)}",
            parameter="period",
        )
    checked = []
    for value in values:
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
            raise InvalidArgumentType(
                f"period entries must be ints in [1, {MAX_PERIOD}], got {value!r}",
                parameter="period",
            )
        if not 1 <= int(value) <= MAX_PERIOD:
            raise InvalidArgumentValue(
                f"period entries must be ints in [1, {MAX_PERIOD}], got {value}",
                parameter="period",
            )
        checked.append(int(value))
    return tuple(checked)


@numba.njit(cache=True, nogil=True, inline="always")
def cell(x: float, period: int) -> tuple[Any, Any, float]:
    """The lattice cell of ``x``: (hash index, next vertex's hash index, offset in [0, 1)).

    The cell ``floor(x)`` is reduced modulo ``period`` (Python's sign rule), its successor
    wraps to 0 at the period, and both are masked to the table (``& HASH_MASK``).
    """
    floor = np.floor(x)
    index: Any
    if abs(floor) < EXACT_INTEGER:
        index = np.int64(floor) % period
    else:
        index = np.int64(np.fmod(floor, period))
        if index < 0:
            index += period
    following = index + 1
    if following == period:
        following = 0
    return index & HASH_MASK, following & HASH_MASK, x - floor


@numba.njit(cache=True, nogil=True, inline="always")
def fade(t: float) -> float:
    """Perlin's quintic ``6t^5 - 15t^4 + 10t^3``, in the reference's operation order."""
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0)


@numba.njit(cache=True, nogil=True, inline="always")
def lerp(t: float, a: float, b: float) -> float:
    """``a + t * (b - a)``, the reference's interpolation."""
    return a + t * (b - a)


@numba.njit(cache=True, nogil=True)
def axis_cells(
    values: npt.NDArray[np.float64], period: int
) -> tuple[
    npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64]
]:
    """:func:`cell` and :func:`fade` of every value of a grid axis, computed once per axis.

    Returns (index, next index, offset, faded offset), each of ``values``' length.
    """
    n = values.size
    index = np.empty(n, dtype=np.int64)  # every element written below
    following = np.empty(n, dtype=np.int64)
    offset = np.empty(n)
    faded = np.empty(n)
    for i in range(n):
        index[i], following[i], offset[i] = cell(values[i], period)
        faded[i] = fade(offset[i])
    return index, following, offset, faded


# The grid kernels' output layouts: [y, x] in 2D, the terrain's [y, z, x] in 3D.
GRID_LAYOUTS = {2: (1, 0), 3: (1, 2, 0)}


def lattice_noise_function(
    kernel: Any, periodic_kernel: Any, flat_kernel: Any, grid_kernel: Any, dimensions: int
) -> Callable[[F], F]:
    """Decorate a stub into a public evaluator ``(seed, x, y[, z[, w]], *, period=None)``.

    kernel : numba ``(table, x, y[, z[, w]]) -> float64`` with the reference period (what
        fractal sums call per sample).
    periodic_kernel : the same with one int period per axis appended; with every period 256
        it gives ``kernel``'s bits.
    flat_kernel : numba ``(table, xs, ys[, zs[, ws]], period_x, ..., out)`` writing
        ``periodic_kernel`` at each point of flat float64 arrays into a float32 ``out``. (Each
        family writes its own loop: a cached numba function that takes a kernel as an argument
        cannot always save its cache index when several processes warm up at once.)
    grid_kernel : None, or numba ``(table, axis_x, axis_y[, axis_z], period_x, ..., out)``
        filling a float32 ``out`` laid out as ``GRID_LAYOUTS[dimensions]`` for separable
        input, with the scalar kernel's bits.
    dimensions : 2, 3 or 4.

    The evaluator returns a Python float for all-scalar input, else a float32 array of the
    broadcast shape. It carries ``.kernel`` and ``.permutation_tables`` (see
    :func:`permutations`) for :mod:`worldgen.noise.fractal`.
    """

    def decorate(stub: F) -> F:
        @functools.wraps(stub)
        def evaluate(seed: object, *coordinates: object, period: object = None) -> Any:
            seed_int, arrays, scalar = check_call(stub.__name__, dimensions, seed, coordinates)
            periods = check_period(period, dimensions)
            table = permutation(seed_int)
            if scalar:
                points = [float(a) for a in arrays]
                if periods is None:
                    return float(np.float32(kernel(table, *points)))
                return float(np.float32(periodic_kernel(table, *points, *periods)))
            wraps = periods or (REFERENCE_PERIOD,) * dimensions
            separable = separable_axes(arrays) if grid_kernel is not None else None
            if separable is not None:
                axes, result_dimensions = separable
                layout = GRID_LAYOUTS[dimensions]
                out = np.empty([axes[c].size for c in layout], dtype=np.float32)  # all written
                grid_kernel(table, *axes, *wraps, out)
                return _to_broadcast_layout(out, layout, result_dimensions, arrays)
            shape = np.broadcast_shapes(*(a.shape for a in arrays))
            flat = [np.ascontiguousarray(np.broadcast_to(a, shape)).ravel() for a in arrays]
            out = np.empty(flat[0].size, dtype=np.float32)  # every element written by the loop
            flat_kernel(table, *flat, *wraps, out)
            return out.reshape(shape)

        def compile_all() -> None:
            evaluate(0, *([0.5] * dimensions))
            evaluate(0, *([0.5] * dimensions), period=(3,) * dimensions)
            evaluate(0, *([np.zeros(2)] * dimensions))
            if grid_kernel is not None:
                evaluate(
                    0,
                    *(
                        np.zeros(2).reshape([-1 if i == k else 1 for i in range(dimensions)])
                        for k in range(dimensions)
                    ),
                )

        _warmup.register(compile_all)
        evaluate.kernel = kernel  # type: ignore[attr-defined]
        evaluate.periodic_kernel = periodic_kernel  # type: ignore[attr-defined]
        evaluate.permutation_tables = permutations  # type: ignore[attr-defined]
        return evaluate  # type: ignore[return-value]

    return decorate
