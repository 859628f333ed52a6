"""Improved Perlin noise (Ken Perlin, 2002), value for value equal to the reference.

The reference is Perlin's ``ImprovedNoise`` (Java, double precision, 3D only): lattice vertex
hashes through his permutation table, the 12 cube-edge gradients (and 4 repeats) picked by
``hash & 15``, the quintic fade ``6t^5 - 15t^4 + 10t^3`` and trilinear blending of the eight
corner dot products. The kernels here do its operations in its order, in float64, and round
the result to float32, so ``noise3(0, x, y, z)`` is the reference's ``noise(x, y, z)`` rounded
to float32 for any ``x, y, z`` whose cells fit Java's ``int``.

- ``noise3(seed, x, y, z)``: the reference.
- ``noise2(seed, x, y)``: the reference on the plane ``z = 0`` (what the PyPI ``noise``
  package's ``pnoise2`` and most ports call 2D improved noise). Its gradients are the reference's
  projected onto the plane: (+-1, +-1) for 6 of 16 hashes, an axis for the other 10.
- ``noise4(seed, x, y, z, w)``: the same construction in 4D, which the reference lacks: the
  vertex hash ``p[p[p[p[X] + Y] + Z] + W]``, one of the 32 hypercube-edge gradients (one zero
  coordinate, three of +-1, :data:`GRADIENTS_4D`) by ``hash & 31``, quadrilinear blending, and
  the sum scaled by :data:`NORMALIZER_4D`.

Intended differences from the reference:

- Seeds (the reference has none): seed 0 is the reference permutation, other seeds shuffle it
  (:mod:`worldgen.noise._lattice` documents the shuffle).
- ``period=(px, py[, pz[, pw]])``: integer lattice periods, so the noise tiles exactly; without
  it the reference's own period of 256 applies.
- Cells are int64 and offsets float64 (the reference casts ``floor(x)`` to a Java ``int``,
  which saturates beyond 2**31), so coordinates far beyond 2**31 still give proper noise.

Range: the reference's values are not rescaled. Over 10^7 random points the extremes are
-0.9989 / +0.9967 (2D), -0.9902 / +0.9949 (3D) and -0.747 / +0.725 (4D, whose bound of 1 is
reached only where all 16 gradients point at a cell's centre); see ``docs/noise.md``.

Each public evaluator has a scalar numba kernel ``noise<d>_kernel(table, x, ...) -> float32``
taking the seed's permutation table (:func:`worldgen.noise._lattice.permutation`) and a
``noise<d>_periodic_kernel(table, x, ..., px, ...)``; :mod:`worldgen.noise.fractal` sums the
former octave by octave.
"""

from __future__ import annotations

import itertools

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from worldgen.noise._lattice import (
    REFERENCE_PERIOD,
    axis_cells,
    cell,
    fade,
    lattice_noise_function,
    lerp,
    permutations,
)
from worldgen.noise.seeds import check_seed

NoiseValue = float | NDArray[np.float32]
Table = NDArray[np.int64]
"""A seed's doubled permutation table, (512,) int64."""
Floats = NDArray[np.float64]
Out = NDArray[np.float32]


def permutation_tables(seed: int, count: int) -> NDArray[np.int64]:
    """The permutation tables of seeds ``seed .. seed + count - 1`` (64-bit wrap): a read-only
    (count, 512) int64 array, row ``i`` what the kernels take for octave ``i`` of a fractal
    sum (and for ``perlin.noise<d>(seed + i, ...)``)."""
    return permutations(check_seed(seed), count)


PERIOD = REFERENCE_PERIOD
"""The lattice period of every axis without ``period=``: 256, the reference's ``& 255``."""

GRADIENT_MASK_3D = 15
"""``hash & 15`` picks one of the reference's 16 gradient cases (12 cube edges, 4 repeated)."""
GRADIENT_MASK_4D = 31
"""``hash & 31`` picks one of the 32 hypercube-edge gradients."""


def _hypercube_edges() -> NDArray[np.float64]:
    """The 32 vectors with one zero coordinate and three of +-1: the zero's axis (x first),
    then the signs of the other three axes in order, + before - (binary counting)."""
    rows = []
    for zero_axis in range(4):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            row = list(signs)
            row.insert(zero_axis, 0.0)
            rows.append(row)
    table = np.array(rows, dtype=np.float64)
    table.setflags(write=False)
    return table


GRADIENTS_4D = _hypercube_edges()
"""(32, 4) float64: the 4D gradients, row ``hash & 31``."""
NORMALIZER_4D = 2.0 / 3.0
"""Scales 4D sums so a cell centre whose 16 gradients all point at it gives 1, as in 3D (a
centre's offsets are (+-1/2, ...), so a 4D edge gradient reaches 3/2 there, a 3D one 1)."""


@numba.njit(cache=True, nogil=True, inline="always")
def _grad3(hash_: int, x: float, y: float, z: float) -> float:
    """The reference's ``grad``: the dot product of gradient ``hash & 15`` with (x, y, z)."""
    h = hash_ & GRADIENT_MASK_3D
    u = x if h < 8 else y
    if h < 4:
        v = y
    elif h == 12 or h == 14:
        v = x
    else:
        v = z
    return (u if (h & 1) == 0 else -u) + (v if (h & 2) == 0 else -v)


@numba.njit(cache=True, nogil=True, inline="always")
def _grad4(hash_: int, x: float, y: float, z: float, w: float) -> float:
    """The dot product of gradient ``hash & 31`` with (x, y, z, w)."""
    g = hash_ & GRADIENT_MASK_4D
    return float(
        GRADIENTS_4D[g, 0] * x
        + GRADIENTS_4D[g, 1] * y
        + GRADIENTS_4D[g, 2] * z
        + GRADIENTS_4D[g, 3] * w
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _blend2(
    table: Table, X: int, X1: int, Y: int, Y1: int, x: float, y: float, u: float, v: float
) -> float:
    """Noise in the cell with corner hash indices X, X1, Y, Y1, offsets x, y, fades u, v."""
    # The reference's A = p[X] + Y and B = p[X + 1] + Y, then AA = p[A] + Z (Z = 0 here);
    # its "A + 1" is the next row Y1, so periods wrap it.
    AA = table[table[X] + Y]
    AB = table[table[X] + Y1]
    BA = table[table[X1] + Y]
    BB = table[table[X1] + Y1]
    return lerp(
        v,
        lerp(u, _grad3(table[AA], x, y, 0.0), _grad3(table[BA], x - 1, y, 0.0)),
        lerp(u, _grad3(table[AB], x, y - 1, 0.0), _grad3(table[BB], x - 1, y - 1, 0.0)),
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
    x: float,
    y: float,
    z: float,
    u: float,
    v: float,
    w: float,
) -> float:
    """The reference's trilinear blend of the eight corner gradients of one cell."""
    AA = table[table[X] + Y]
    AB = table[table[X] + Y1]
    BA = table[table[X1] + Y]
    BB = table[table[X1] + Y1]
    return lerp(
        w,
        lerp(
            v,
            lerp(u, _grad3(table[AA + Z], x, y, z), _grad3(table[BA + Z], x - 1, y, z)),
            lerp(u, _grad3(table[AB + Z], x, y - 1, z), _grad3(table[BB + Z], x - 1, y - 1, z)),
        ),
        lerp(
            v,
            lerp(u, _grad3(table[AA + Z1], x, y, z - 1), _grad3(table[BA + Z1], x - 1, y, z - 1)),
            lerp(
                u,
                _grad3(table[AB + Z1], x, y - 1, z - 1),
                _grad3(table[BB + Z1], x - 1, y - 1, z - 1),
            ),
        ),
    )


@numba.njit(cache=True, nogil=True)
def noise2_periodic_kernel(table: Table, x: float, y: float, px: int, py: int) -> np.float32:
    """2D improved Perlin noise at (x, y) with integer lattice periods px, py."""
    X, X1, xo = cell(x, px)
    Y, Y1, yo = cell(y, py)
    return np.float32(_blend2(table, X, X1, Y, Y1, xo, yo, fade(xo), fade(yo)))


@numba.njit(cache=True, nogil=True)
def noise2_kernel(table: Table, x: float, y: float) -> np.float32:
    """2D improved Perlin noise at (x, y): the reference's ``noise(x, y, 0)`` as float32."""
    return noise2_periodic_kernel(table, x, y, REFERENCE_PERIOD, REFERENCE_PERIOD)


@numba.njit(cache=True, nogil=True)
def noise3_periodic_kernel(
    table: Table, x: float, y: float, z: float, px: int, py: int, pz: int
) -> np.float32:
    """3D improved Perlin noise at (x, y, z) with integer lattice periods."""
    X, X1, xo = cell(x, px)
    Y, Y1, yo = cell(y, py)
    Z, Z1, zo = cell(z, pz)
    return np.float32(_blend3(table, X, X1, Y, Y1, Z, Z1, xo, yo, zo, fade(xo), fade(yo), fade(zo)))


@numba.njit(cache=True, nogil=True)
def noise3_kernel(table: Table, x: float, y: float, z: float) -> np.float32:
    """3D improved Perlin noise at (x, y, z): the reference's ``noise(x, y, z)`` as float32."""
    return noise3_periodic_kernel(
        table, x, y, z, REFERENCE_PERIOD, REFERENCE_PERIOD, REFERENCE_PERIOD
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _edge4(
    table: Table,
    X: int,
    X1: int,
    Y: int,
    Z: int,
    W: int,
    x: float,
    y: float,
    z: float,
    w: float,
    u: float,
) -> float:
    """The x-lerp of corners (X, Y, Z, W) and (X1, Y, Z, W), hash ``p[p[p[p[X] + Y] + Z] + W]``."""
    return lerp(
        u,
        _grad4(table[table[table[table[X] + Y] + Z] + W], x, y, z, w),
        _grad4(table[table[table[table[X1] + Y] + Z] + W], x - 1, y, z, w),
    )


@numba.njit(cache=True, nogil=True)
def noise4_periodic_kernel(
    table: Table,
    x: float,
    y: float,
    z: float,
    w: float,
    px: int,
    py: int,
    pz: int,
    pw: int,
) -> np.float32:
    """4D improved Perlin noise at (x, y, z, w) with integer lattice periods."""
    X, X1, xo = cell(x, px)
    Y, Y1, yo = cell(y, py)
    Z, Z1, zo = cell(z, pz)
    W, W1, wo = cell(w, pw)
    u, v, s, t = fade(xo), fade(yo), fade(zo), fade(wo)
    # Blend x first, then y, z and w, as the reference does in 3D.
    near_w = lerp(
        s,
        lerp(
            v,
            _edge4(table, X, X1, Y, Z, W, xo, yo, zo, wo, u),
            _edge4(table, X, X1, Y1, Z, W, xo, yo - 1, zo, wo, u),
        ),
        lerp(
            v,
            _edge4(table, X, X1, Y, Z1, W, xo, yo, zo - 1, wo, u),
            _edge4(table, X, X1, Y1, Z1, W, xo, yo - 1, zo - 1, wo, u),
        ),
    )
    far_w = lerp(
        s,
        lerp(
            v,
            _edge4(table, X, X1, Y, Z, W1, xo, yo, zo, wo - 1, u),
            _edge4(table, X, X1, Y1, Z, W1, xo, yo - 1, zo, wo - 1, u),
        ),
        lerp(
            v,
            _edge4(table, X, X1, Y, Z1, W1, xo, yo, zo - 1, wo - 1, u),
            _edge4(table, X, X1, Y1, Z1, W1, xo, yo - 1, zo - 1, wo - 1, u),
        ),
    )
    return np.float32(lerp(t, near_w, far_w) * NORMALIZER_4D)


@numba.njit(cache=True, nogil=True)
def noise4_kernel(table: Table, x: float, y: float, z: float, w: float) -> np.float32:
    """4D improved Perlin noise at (x, y, z, w)."""
    return noise4_periodic_kernel(
        table, x, y, z, w, REFERENCE_PERIOD, REFERENCE_PERIOD, REFERENCE_PERIOD, REFERENCE_PERIOD
    )


@numba.njit(cache=True, nogil=True)
def _noise2_grid(table: Table, xs: Floats, ys: Floats, px: int, py: int, out: Out) -> None:
    """``out[j, i]`` = noise at (xs[i], ys[j]): each axis's cells and fades computed once."""
    X, X1, xo, u = axis_cells(xs, px)
    Y, Y1, yo, v = axis_cells(ys, py)
    for j in range(ys.size):
        for i in range(xs.size):
            out[j, i] = _blend2(table, X[i], X1[i], Y[j], Y1[j], xo[i], yo[j], u[i], v[j])


@numba.njit(cache=True, nogil=True)
def _noise3_grid(
    table: Table, xs: Floats, ys: Floats, zs: Floats, px: int, py: int, pz: int, out: Out
) -> None:
    """``out[j, k, i]`` = noise at (xs[i], ys[j], zs[k]) ([y, z, x], the terrain's layout)."""
    X, X1, xo, u = axis_cells(xs, px)
    Y, Y1, yo, v = axis_cells(ys, py)
    Z, Z1, zo, w = axis_cells(zs, pz)
    for j in range(ys.size):
        for k in range(zs.size):
            for i in range(xs.size):
                out[j, k, i] = _blend3(
                    table,
                    X[i], X1[i], Y[j], Y1[j], Z[k], Z1[k],
                    xo[i], yo[j], zo[k], u[i], v[j], w[k],
                )  # fmt: skip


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


@numba.njit(cache=True, nogil=True)
def _noise4_flat(
    table: Table,
    xs: Floats,
    ys: Floats,
    zs: Floats,
    ws: Floats,
    px: int,
    py: int,
    pz: int,
    pw: int,
    out: Out,
) -> None:
    """``out[i]`` = :func:`noise4_periodic_kernel` at point i of the flat coordinate arrays."""
    for i in range(out.size):
        out[i] = noise4_periodic_kernel(table, xs[i], ys[i], zs[i], ws[i], px, py, pz, pw)


# --- Public evaluators -------------------------------------------------------------------------
@lattice_noise_function(
    noise2_kernel, noise2_periodic_kernel, _noise2_flat, _noise2_grid, dimensions=2
)
def noise2(seed: int, x: ArrayLike, y: ArrayLike, *, period: object = None) -> NoiseValue:
    """2D improved Perlin noise (the reference on the plane z = 0).

    Parameters
    ----------
    seed : int in [-2**63, 2**63 - 1]; 0 is the reference permutation
    x, y : float or array_like of float, broadcast against each other
    period : None, or (px, py) ints in [1, 2**53]: the noise repeats every px along x and py
        along y (without it, every 256, as the reference)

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
    """3D improved Perlin noise, Ken Perlin's 2002 reference.

    Parameters
    ----------
    seed : int in [-2**63, 2**63 - 1]; 0 is the reference permutation
    x, y, z : float or array_like of float, broadcast against each other
    period : None, or (px, py, pz) ints in [1, 2**53] (see :func:`noise2`)

    Returns
    -------
    float for all-scalar input, else a float32 array of the broadcast shape, in [-1, 1].
    """
    raise NotImplementedError


@lattice_noise_function(noise4_kernel, noise4_periodic_kernel, _noise4_flat, None, dimensions=4)
def noise4(
    seed: int, x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike, *, period: object = None
) -> NoiseValue:
    """4D improved Perlin noise (the reference's construction over 32 hypercube-edge gradients).

    Parameters
    ----------
    seed : int in [-2**63, 2**63 - 1]; 0 is the reference permutation
    x, y, z, w : float or array_like of float, broadcast against each other
    period : None, or (px, py, pz, pw) ints in [1, 2**53] (see :func:`noise2`)

    Returns
    -------
    float for all-scalar input, else a float32 array of the broadcast shape, in [-1, 1].
    """
    raise NotImplementedError
