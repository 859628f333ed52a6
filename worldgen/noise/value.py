"""Value noise: random values at the lattice vertices, blended with Perlin's quintic fade.

The cheapest lattice noise and the baseline of the comparison in ``docs/noise.md``: vertex
(X, Y[, Z]) gets the value ``h * 2/255 - 1`` of its hash ``h = p[p[X] + Y]`` (2D) or
``h = p[p[p[X] + Y] + Z]`` (3D) through the same per-seed permutation table as
:mod:`worldgen.noise.perlin` (seed 0: Ken Perlin's reference permutation), and the noise is the
bi- or trilinear blend of its cell's vertex values with weights ``fade(offset)``, in float64,
rounded to float32. Values lie in [-1, 1] (a convex blend of values in [-1, 1]); the 256
possible vertex values are evenly spaced.

Same API as the Perlin family: ``noise2(seed, x, y, *, period=None)`` and ``noise3``, integer
periods tile exactly (see :mod:`worldgen.noise._lattice`), scalar kernels
``noise<d>_kernel(table, ...) -> float32`` for :mod:`worldgen.noise.fractal`.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from worldgen.noise._lattice import (
    HASH_MASK,
    REFERENCE_PERIOD,
    axis_cells,
    cell,
    fade,
    lattice_noise_function,
    lerp,
)

NoiseValue = float | NDArray[np.float32]
Table = NDArray[np.int64]
"""A seed's doubled permutation table, (512,) int64."""
Floats = NDArray[np.float64]
Out = NDArray[np.float32]

VALUE_SCALE = 2.0 / HASH_MASK
"""Maps a hash in 0..255 onto [0, 2]; minus 1 gives evenly spaced vertex values in [-1, 1]."""


@numba.njit(cache=True, nogil=True, inline="always")
def _vertex(hash_: int) -> float:
    return hash_ * VALUE_SCALE - 1.0


@numba.njit(cache=True, nogil=True, inline="always")
def _blend2(table: Table, X: int, X1: int, Y: int, Y1: int, u: float, v: float) -> float:
    """The bilinear blend (weights u, v) of the four vertex values of one cell."""
    A = table[X]
    B = table[X1]
    return lerp(
        v,
        lerp(u, _vertex(table[A + Y]), _vertex(table[B + Y])),
        lerp(u, _vertex(table[A + Y1]), _vertex(table[B + Y1])),
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _blend3(
    table: Table,
    X: int,
    X1: int,
    Y: int,
    Y1: int,
    Z: int,
    Z1: int,
    u: float,
    v: float,
    w: float,
) -> float:
    """The trilinear blend (weights u, v, w) of the eight vertex values of one cell."""
    AA = table[table[X] + Y]
    AB = table[table[X] + Y1]
    BA = table[table[X1] + Y]
    BB = table[table[X1] + Y1]
    return lerp(
        w,
        lerp(
            v,
            lerp(u, _vertex(table[AA + Z]), _vertex(table[BA + Z])),
            lerp(u, _vertex(table[AB + Z]), _vertex(table[BB + Z])),
        ),
        lerp(
            v,
            lerp(u, _vertex(table[AA + Z1]), _vertex(table[BA + Z1])),
            lerp(u, _vertex(table[AB + Z1]), _vertex(table[BB + Z1])),
        ),
    )


@numba.njit(cache=True, nogil=True)
def noise2_periodic_kernel(table: Table, x: float, y: float, px: int, py: int) -> np.float32:
    """2D value noise at (x, y) with integer lattice periods px, py."""
    X, X1, xo = cell(x, px)
    Y, Y1, yo = cell(y, py)
    return np.float32(_blend2(table, X, X1, Y, Y1, fade(xo), fade(yo)))


@numba.njit(cache=True, nogil=True)
def noise2_kernel(table: Table, x: float, y: float) -> np.float32:
    """2D value noise at (x, y)."""
    return noise2_periodic_kernel(table, x, y, REFERENCE_PERIOD, REFERENCE_PERIOD)


@numba.njit(cache=True, nogil=True)
def noise3_periodic_kernel(
    table: Table, x: float, y: float, z: float, px: int, py: int, pz: int
) -> np.float32:
    """3D value noise at (x, y, z) with integer lattice periods."""
    X, X1, xo = cell(x, px)
    Y, Y1, yo = cell(y, py)
    Z, Z1, zo = cell(z, pz)
    return np.float32(_blend3(table, X, X1, Y, Y1, Z, Z1, fade(xo), fade(yo), fade(zo)))


@numba.njit(cache=True, nogil=True)
def noise3_kernel(table: Table, x: float, y: float, z: float) -> np.float32:
    """3D value noise at (x, y, z)."""
    return noise3_periodic_kernel(
        table, x, y, z, REFERENCE_PERIOD, REFERENCE_PERIOD, REFERENCE_PERIOD
    )


@numba.njit(cache=True, nogil=True)
def _noise2_grid(table: Table, xs: Floats, ys: Floats, px: int, py: int, out: Out) -> None:
    """``out[j, i]`` = value noise at (xs[i], ys[j])."""
    X, X1, _, u = axis_cells(xs, px)
    Y, Y1, _, v = axis_cells(ys, py)
    for j in range(ys.size):
        for i in range(xs.size):
            out[j, i] = _blend2(table, X[i], X1[i], Y[j], Y1[j], u[i], v[j])


@numba.njit(cache=True, nogil=True)
def _noise3_grid(
    table: Table, xs: Floats, ys: Floats, zs: Floats, px: int, py: int, pz: int, out: Out
) -> None:
    """``out[j, k, i]`` = value noise at (xs[i], ys[j], zs[k])."""
    X, X1, _, u = axis_cells(xs, px)
    Y, Y1, _, v = axis_cells(ys, py)
    Z, Z1, _, w = axis_cells(zs, pz)
    for j in range(ys.size):
        for k in range(zs.size):
            for i in range(xs.size):
                out[j, k, i] = _blend3(
                    table, X[i], X1[i], Y[j], Y1[j], Z[k], Z1[k], u[i], v[j], w[k]
                )


@numba.njit(cache=True, nogil=True)
def _noise2_flat(table: Table, xs: Floats, ys: Floats, px: int, py: int, out: Out) -> None:
    """``out[i]`` = :func:`noise2_periodic_kernel` at point i of the flat coordinate arrays."""
    for i in range(out.size):
        out[i] = noise2_periodic_kernel(table, xs[i], ys[i], px, py)


@numba.njit(cache=True, nogil=True)
def _noise3_flat(
    table: Table, xs: Floats, ys: Floats, zs: Floats, px: int, py: int, pz: int, out: Out
) -> None:
    """``out[i]`` = :func:`noise3_periodic_kernel` at point i of the flat coordinate arrays."""
    for i in range(out.size):
        out[i] = noise3_periodic_kernel(table, xs[i], ys[i], zs[i], px, py, pz)


@lattice_noise_function(
    noise2_kernel, noise2_periodic_kernel, _noise2_flat, _noise2_grid, dimensions=2
)
def noise2(seed: int, x: ArrayLike, y: ArrayLike, *, period: object = None) -> NoiseValue:
    """2D value noise.

    Parameters
    ----------
    seed : int in [-2**63, 2**63 - 1]
    x, y : float or array_like of float, broadcast against each other
    period : None, or (px, py) ints in [1, 2**53]: the noise repeats every px along x and py
        along y (without it, every 256)

    Returns
    -------
    float for all-scalar input, else a float32 array of the broadcast shape, in [-1, 1].
    """
    raise NotImplementedError


@lattice_noise_function(
    noise3_kernel, noise3_periodic_kernel, _noise3_flat, _noise3_grid, dimensions=3
)
def noise3(
    seed: int, x: ArrayLike, y: ArrayLike, z: ArrayLike, *, period: object = None
) -> NoiseValue:
    """3D value noise.

    Parameters
    ----------
    seed : int in [-2**63, 2**63 - 1]
    x, y, z : float or array_like of float, broadcast against each other
    period : None, or (px, py, pz) ints in [1, 2**53] (see :func:`noise2`)

    Returns
    -------
    float for all-scalar input, else a float32 array of the broadcast shape, in [-1, 1].
    """
    raise NotImplementedError
