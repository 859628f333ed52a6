"""Tileable 2D OpenSimplex2 noise: the 4D noise sampled on a torus.

The simplex lattices have no integer period, so a texture that tiles is made the standard way:
each image axis is wrapped onto a circle of circumference ``period`` in its own plane of 4D
space, and the 4D noise is sampled on the product of the two circles (a flat torus)::

    phase_x = x / px - floor(x / px)                     in [0, 1)
    (a, b)  = (px / 2 pi) * (cos 2 pi phase_x, sin 2 pi phase_x)
    (c, d)  = the same for y with py
    value   = noise4_improve_xy_improve_zw(seed, a, b, c, d)

The radius ``period / 2 pi`` keeps distances along an axis as in the plane (a unit step in x
moves about one unit in 4D), so features have their usual size; the XY/ZW-improved 4D variant
is the one whose planes are the circles' planes. Any ``x`` and ``x + k * px`` reduce to the
same phase where the division is exact, so ``x = 0`` and ``x = px`` give the same bits: the
opposite edges of a tile are equal. Unlike the square-lattice families (``period=`` on
:mod:`worldgen.noise.perlin`), the period is any positive number of world units.

Trigonometry runs in numba (the C library's ``cos``/``sin``), not numpy, whose SIMD kernels
differ between CPUs: the same call gives the same bits on every machine this runs on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.noise import opensimplex2f, opensimplex2s
from worldgen.noise._api import check_call

NoiseValue = float | npt.NDArray[np.float32]

TAU = 2.0 * math.pi
MAX_PERIOD = 2.0**40
"""Largest period in world units: the 4D coordinates reach period / 2 pi, and the OpenSimplex2
kernels keep their precision to about 2**40 (see their docstrings)."""


@numba.njit(cache=True, nogil=True)
def torus(x: float, period: float) -> tuple[float, float]:
    """The point of the circle of circumference ``period`` that coordinate ``x`` maps to."""
    phase = x / period
    phase -= math.floor(phase)
    radius = period / TAU
    angle = TAU * phase
    return radius * math.cos(angle), radius * math.sin(angle)


@numba.njit(cache=True, nogil=True)
def _torus_array(
    xs: npt.NDArray[np.float64], period: float
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """:func:`torus` of every element of ``xs``: two float64 arrays of its shape."""
    flat = xs.ravel()
    first = np.empty(flat.size)  # every element written below
    second = np.empty(flat.size)
    for i in range(flat.size):
        first[i], second[i] = torus(flat[i], period)
    return first.reshape(xs.shape), second.reshape(xs.shape)


def check_torus_period(period: object) -> tuple[float, float]:
    """Return ``period`` as two floats in (0, MAX_PERIOD], or raise naming what is allowed."""
    if isinstance(period, str | bytes) or not hasattr(period, "__len__"):
        raise InvalidArgumentType(
            f"period must be a pair (px, py) of positive numbers, got {period!r}",
            parameter="period",
        )
    values = list(period)  # type: ignore[call-overload]
    if len(values) != 2:
        raise InvalidArgumentValue(
            f"period must have 2 entries (px, py), got {len(values)}", parameter="period"
        )
    checked = []
    for value in values:
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
            raise InvalidArgumentType(
                f"period entries must be numbers in (0, {MAX_PERIOD:g}], got {value!r}",
                parameter="period",
            )
        if not (math.isfinite(float(value)) and 0.0 < float(value) <= MAX_PERIOD):
            raise InvalidArgumentValue(
                f"period entries must be numbers in (0, {MAX_PERIOD:g}], got {value}",
                parameter="period",
            )
        checked.append(float(value))
    return checked[0], checked[1]


def _tileable(
    name: str, noise4: Callable[..., Any], seed: object, x: object, y: object, period: object
) -> NoiseValue:
    checked_seed, (xs, ys), scalar = check_call(name, 2, seed, (x, y))
    px, py = check_torus_period(period)
    # Each axis maps onto its circle once per element of its own array; the 4D evaluator then
    # broadcasts the two pairs (a grid costs one cos/sin pair per row and per column).
    a, b = _torus_array(xs, px)
    c, d = _torus_array(ys, py)
    if scalar:
        return float(noise4(checked_seed, float(a), float(b), float(c), float(d)))
    result: npt.NDArray[np.float32] = noise4(checked_seed, a, b, c, d)
    return result


def opensimplex2s_noise2(
    seed: int, x: npt.ArrayLike, y: npt.ArrayLike, *, period: tuple[float, float]
) -> NoiseValue:
    """2D OpenSimplex2S noise that repeats every ``period = (px, py)`` world units.

    Parameters
    ----------
    seed : int in [-2**63, 2**63 - 1]
    x, y : float or array_like of float, broadcast against each other
    period : (px, py), positive numbers up to 2**40

    Returns
    -------
    float for all-scalar input, else a float32 array of the broadcast shape, in [-1, 1].
    """
    return _tileable(
        "opensimplex2s_noise2",
        opensimplex2s.noise4_improve_xy_improve_zw,
        seed,
        x,
        y,
        period,
    )


def opensimplex2f_noise2(
    seed: int, x: npt.ArrayLike, y: npt.ArrayLike, *, period: tuple[float, float]
) -> NoiseValue:
    """2D OpenSimplex2 (fast) noise that repeats every ``period = (px, py)`` world units.

    Parameters
    ----------
    seed : int in [-2**63, 2**63 - 1]
    x, y : float or array_like of float, broadcast against each other
    period : (px, py), positive numbers up to 2**40

    Returns
    -------
    float for all-scalar input, else a float32 array of the broadcast shape, in [-1, 1].
    """
    return _tileable(
        "opensimplex2f_noise2",
        opensimplex2f.noise4_improve_xy_improve_zw,
        seed,
        x,
        y,
        period,
    )


@_warmup.register
def _compile() -> None:
    for evaluate in (opensimplex2s_noise2, opensimplex2f_noise2):
        evaluate(0, 0.5, 0.5, period=(1.0, 1.0))
        evaluate(0, np.zeros(2), np.zeros(2), period=(1.0, 1.0))
