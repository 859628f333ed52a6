"""The 2014 OpenSimplex noise (Kurt Spencer's ``OpenSimplexNoise.java``, v1.1), value for value.

The seed is a signed 64-bit integer turned into two 256-entry permutation tables exactly as
the Java constructor ``OpenSimplexNoise(long seed)`` does (a 64-bit LCG driving a
Fisher-Yates shuffle); :func:`tables` computes them once per seed and caches them. The
evaluators follow the Java arithmetic step for step and in the same order (no fused or
reassociated operations), so values match the reference to the last bit wherever the
reference itself is well defined:

- ``noise2(seed, x, y)``, ``noise3(seed, x, y, z)``, ``noise4(seed, x, y, z, w)`` take Python
  numbers or numpy arrays that broadcast together. All-scalar input returns a Python float;
  otherwise a float64 array of the broadcast shape. Values lie in about [-1, 1].
- ``noise2_kernel(perm, perm_grad_index_3d, x, y)`` (and the 3D and 4D ones) are the scalar
  numba kernels, for other kernels to call with the arrays from :func:`tables`.

Far from the origin: the Java floors with ``fastFloor``, which returns a 32-bit ``int``, and
keeps the lattice coordinates in ``int``; beyond ``|coordinate| ~ 2**31`` its ``(int)`` cast
saturates and the Java output is meaningless. Here the lattice coordinates are int64, so the
noise keeps its intended value (the same formula with exact integer lattice coordinates) up to
about 2**52, where float64 runs out of fractional bits. Below 2**31 both agree bit for bit: the
tables are indexed by the low 8 bits of the lattice sums, which 32-bit wrap-around and int64
give alike.
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike, NDArray

from worldgen import _warmup
from worldgen.errors import InvalidArgumentType
from worldgen.noise._api import as_coordinates
from worldgen.noise.seeds import check_seed

# Skew and unskew factors of the simplectic lattices, to the digits the reference uses.
STRETCH_2D = -0.211324865405187  # (1 / sqrt(2 + 1) - 1) / 2
SQUISH_2D = 0.366025403784439  # (sqrt(2 + 1) - 1) / 2
STRETCH_3D = -1.0 / 6  # (1 / sqrt(3 + 1) - 1) / 3
SQUISH_3D = 1.0 / 3  # (sqrt(3 + 1) - 1) / 3
STRETCH_4D = -0.138196601125011  # (1 / sqrt(4 + 1) - 1) / 4
SQUISH_4D = 0.309016994374947  # (sqrt(4 + 1) - 1) / 4

# Divisors that bring each dimension's output into about [-1, 1] (the reference's values).
NORM_2D = 47.0
NORM_3D = 103.0
NORM_4D = 30.0

# Radius squared of each lattice point's contribution: attenuation is (2 - |d|^2)^4.
CONTRIBUTION_RADIUS_SQUARED = 2.0

# Gradient sets of v1.1, as float64 (the reference's bytes, converted exactly once).
# 2D: 8 directions towards the vertices of an octagon.
GRADIENTS_2D = np.array(
    [5, 2, 2, 5, -5, 2, -2, 5, 5, -2, 2, -5, -5, -2, -2, -5],
    dtype=np.float64,
)
# 3D: 24 directions towards the vertices of a rhombicuboctahedron, skewed so the triangular and
# square facets are inscribed in circles of the same radius.
GRADIENTS_3D = np.array(
    [
        [-11, 4, 4], [-4, 11, 4], [-4, 4, 11],
        [11, 4, 4], [4, 11, 4], [4, 4, 11],
        [-11, -4, 4], [-4, -11, 4], [-4, -4, 11],
        [11, -4, 4], [4, -11, 4], [4, -4, 11],
        [-11, 4, -4], [-4, 11, -4], [-4, 4, -11],
        [11, 4, -4], [4, 11, -4], [4, 4, -11],
        [-11, -4, -4], [-4, -11, -4], [-4, -4, -11],
        [11, -4, -4], [4, -11, -4], [4, -4, -11],
    ],
    dtype=np.float64,
).reshape(-1)  # fmt: skip
# 4D: 64 directions towards the vertices of a disprismatotesseractihexadecachoron: every sign
# combination of the four permutations of (3, 1, 1, 1).
GRADIENTS_4D = np.array(
    [
        [sx * 3, sy, sz, sw] if axis == 0
        else [sx, sy * 3, sz, sw] if axis == 1
        else [sx, sy, sz * 3, sw] if axis == 2
        else [sx, sy, sz, sw * 3]
        for sw in (1, -1)
        for sz in (1, -1)
        for sy in (1, -1)
        for sx in (1, -1)
        for axis in range(4)
    ],
    dtype=np.float64,
).reshape(-1)  # fmt: skip
for _table in (GRADIENTS_2D, GRADIENTS_3D, GRADIENTS_4D):
    _table.setflags(write=False)

# Hash masks of the reference: 8 bits of lattice coordinate per table lookup, and the bits of a
# permutation entry that pick a 2D (x2 components) or 4D (x4 components) gradient.
PERM_MASK = 0xFF
GRADIENT_2D_INDEX_MASK = 0x0E
GRADIENT_4D_INDEX_MASK = 0xFC
PERM_SIZE = 256
GRADIENT_3D_COUNT = GRADIENTS_3D.size // 3

# The seed shuffle: Knuth's MMIX LCG, advanced three times before the shuffle starts, and a
# fixed offset added to the state before each modulo, all as in the Java constructor.
LCG_MULTIPLIER = 6364136223846793005
LCG_INCREMENT = 1442695040888963407
LCG_WARMUP_STEPS = 3
SHUFFLE_OFFSET = 31

# Seeds whose tables stay cached. A seed's two tables take 4 KiB, so the bound caps the cache
# at 4 MiB, while covering far more worlds than one process serves at once; a miss costs about
# 0.2 ms of Python, negligible next to generating one chunk.
TABLE_CACHE_SIZE = 1024

_INT64_MODULUS = 2**64
_INT64_MIN = -(2**63)


def _wrap_int64(value: int) -> int:
    """Return ``value`` wrapped to a signed 64-bit integer, as Java ``long`` arithmetic does."""
    return (value - _INT64_MIN) % _INT64_MODULUS + _INT64_MIN


def _java_remainder(dividend: int, divisor: int) -> int:
    """Return Java's ``dividend % divisor`` (truncated division: the sign of the dividend)."""
    remainder = abs(dividend) % divisor
    return -remainder if dividend < 0 else remainder


def _build_tables(seed: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Run the Java constructor's shuffle for ``seed``; see :func:`tables`."""
    state = seed
    for _ in range(LCG_WARMUP_STEPS):
        state = _wrap_int64(state * LCG_MULTIPLIER + LCG_INCREMENT)
    source = list(range(PERM_SIZE))
    perm = [0] * PERM_SIZE
    for i in range(PERM_SIZE - 1, -1, -1):
        state = _wrap_int64(state * LCG_MULTIPLIER + LCG_INCREMENT)
        # Java: r = (int)((seed + 31) % (i + 1)); if (r < 0) r += i + 1; with a wrapping add.
        r = _java_remainder(_wrap_int64(state + SHUFFLE_OFFSET), i + 1)
        if r < 0:
            r += i + 1
        perm[i] = source[r]
        source[r] = source[i]
    perm_array = np.array(perm, dtype=np.int64)
    # 3D has 24 gradients, so a bit mask cannot pick one: precompute index modulo 24, times 3.
    grad_index_3d = (perm_array % GRADIENT_3D_COUNT) * 3
    perm_array.setflags(write=False)
    grad_index_3d.setflags(write=False)
    return perm_array, grad_index_3d


_table_cache: OrderedDict[int, tuple[NDArray[np.int64], NDArray[np.int64]]] = OrderedDict()
_table_lock = threading.Lock()


def tables(seed: int) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Return the permutation tables of ``seed``, computed once and cached (thread-safe).

    Parameters
    ----------
    seed : int
        A signed 64-bit integer.

    Returns
    -------
    perm : (256,) int64, read-only
        The Java ``perm`` array: a permutation of 0..255.
    perm_grad_index_3d : (256,) int64, read-only
        The Java ``permGradIndex3D``: ``(perm % 24) * 3``, an offset into the 3D gradients.
    """
    checked = check_seed(seed)
    with _table_lock:
        cached = _table_cache.get(checked)
        if cached is None:
            cached = _build_tables(checked)
            _table_cache[checked] = cached
            if len(_table_cache) > TABLE_CACHE_SIZE:
                _table_cache.popitem(last=False)
        else:
            _table_cache.move_to_end(checked)
        return cached


kernel = numba.njit(cache=True, nogil=True)


@kernel
def _fast_floor(value: float) -> int:
    """The reference's ``fastFloor``, returning int64 instead of a 32-bit int."""
    truncated = int(value)
    return truncated - 1 if value < truncated else truncated


@kernel
def _extrapolate2(perm: Any, xsv: int, ysv: int, dx: float, dy: float) -> float:
    """Dot product of the lattice point's hashed 2D gradient with the offset (dx, dy)."""
    index = perm[(perm[xsv & PERM_MASK] + ysv) & PERM_MASK] & GRADIENT_2D_INDEX_MASK
    return GRADIENTS_2D[index] * dx + GRADIENTS_2D[index + 1] * dy


@kernel
def _extrapolate3(
    perm: Any, grad_index: Any, xsv: int, ysv: int, zsv: int, dx: float, dy: float, dz: float
) -> float:
    """Dot product of the lattice point's hashed 3D gradient with the offset (dx, dy, dz)."""
    index = grad_index[(perm[(perm[xsv & PERM_MASK] + ysv) & PERM_MASK] + zsv) & PERM_MASK]
    return GRADIENTS_3D[index] * dx + GRADIENTS_3D[index + 1] * dy + GRADIENTS_3D[index + 2] * dz


@kernel
def _extrapolate4(
    perm: Any,
    xsv: int,
    ysv: int,
    zsv: int,
    wsv: int,
    dx: float,
    dy: float,
    dz: float,
    dw: float,
) -> float:
    """Dot product of the lattice point's hashed 4D gradient with the offset (dx, dy, dz, dw)."""
    hash_xy = perm[(perm[xsv & PERM_MASK] + ysv) & PERM_MASK]
    hash_xyz = perm[(hash_xy + zsv) & PERM_MASK]
    index = perm[(hash_xyz + wsv) & PERM_MASK] & GRADIENT_4D_INDEX_MASK
    return (
        GRADIENTS_4D[index] * dx
        + GRADIENTS_4D[index + 1] * dy
        + GRADIENTS_4D[index + 2] * dz
        + GRADIENTS_4D[index + 3] * dw
    )


@kernel
def _contribution2(perm: Any, xsv: int, ysv: int, dx: float, dy: float) -> float:
    """Attenuated contribution of lattice point (xsv, ysv) at offset (dx, dy), or +-0.

    The reference skips ``value += ...`` when the attenuation is not positive; clamping it to 0
    and always adding gives the same bits (adding +-0.0 to the sum, which starts at +0.0,
    changes no float) without a hard-to-predict branch: about 1.2x faster on dense grids.
    """
    attn = CONTRIBUTION_RADIUS_SQUARED - dx * dx - dy * dy
    attn = attn if attn > 0 else 0.0
    attn *= attn
    return attn * attn * _extrapolate2(perm, xsv, ysv, dx, dy)


@kernel
def _contribution3(
    perm: Any, grad_index: Any, xsv: int, ysv: int, zsv: int, dx: float, dy: float, dz: float
) -> float:
    """Attenuated contribution of lattice point (xsv, ysv, zsv) at offset (dx, dy, dz), or +-0."""
    attn = CONTRIBUTION_RADIUS_SQUARED - dx * dx - dy * dy - dz * dz
    attn = attn if attn > 0 else 0.0
    attn *= attn
    return attn * attn * _extrapolate3(perm, grad_index, xsv, ysv, zsv, dx, dy, dz)


@kernel
def _contribution4(
    perm: Any,
    xsv: int,
    ysv: int,
    zsv: int,
    wsv: int,
    dx: float,
    dy: float,
    dz: float,
    dw: float,
) -> float:
    """Attenuated contribution of a 4D lattice point at offset (dx, dy, dz, dw), or +-0."""
    attn = CONTRIBUTION_RADIUS_SQUARED - dx * dx - dy * dy - dz * dz - dw * dw
    attn = attn if attn > 0 else 0.0
    attn *= attn
    return attn * attn * _extrapolate4(perm, xsv, ysv, zsv, wsv, dx, dy, dz, dw)


@kernel
def noise2_kernel(perm: Any, perm_grad_index_3d: Any, x: float, y: float) -> float:
    """2D OpenSimplex at (x, y) with the tables of :func:`tables` (the second is unused in 2D).

    Four lattice points contribute: the three of the triangle holding the point and one more.
    """
    # Skew onto the square lattice and find the rhombus (two triangles) holding the point.
    stretch_offset = (x + y) * STRETCH_2D
    xs = x + stretch_offset
    ys = y + stretch_offset
    xsb = _fast_floor(xs)
    ysb = _fast_floor(ys)
    squish_offset = (xsb + ysb) * SQUISH_2D
    xb = xsb + squish_offset
    yb = ysb + squish_offset
    xins = xs - xsb
    yins = ys - ysb
    in_sum = xins + yins
    dx0 = x - xb
    dy0 = y - yb

    # Vertices (1,0) and (0,1) belong to both triangles.
    dx1 = dx0 - 1 - SQUISH_2D
    dy1 = dy0 - SQUISH_2D
    value = 0.0
    value += _contribution2(perm, xsb + 1, ysb, dx1, dy1)
    dx2 = dx0 - SQUISH_2D
    dy2 = dy0 - 1 - SQUISH_2D
    value += _contribution2(perm, xsb, ysb + 1, dx2, dy2)

    if in_sum <= 1:
        # Triangle at (0,0): the extra vertex depends on the closest two of its vertices.
        zins = 1 - in_sum
        if zins > xins or zins > yins:
            if xins > yins:
                xsv_ext, ysv_ext = xsb + 1, ysb - 1
                dx_ext, dy_ext = dx0 - 1, dy0 + 1
            else:
                xsv_ext, ysv_ext = xsb - 1, ysb + 1
                dx_ext, dy_ext = dx0 + 1, dy0 - 1
        else:
            xsv_ext, ysv_ext = xsb + 1, ysb + 1
            dx_ext = dx0 - 1 - 2 * SQUISH_2D
            dy_ext = dy0 - 1 - 2 * SQUISH_2D
    else:
        # Triangle at (1,1).
        zins = 2 - in_sum
        if zins < xins or zins < yins:
            if xins > yins:
                xsv_ext, ysv_ext = xsb + 2, ysb
                dx_ext = dx0 - 2 - 2 * SQUISH_2D
                dy_ext = dy0 - 2 * SQUISH_2D
            else:
                xsv_ext, ysv_ext = xsb, ysb + 2
                dx_ext = dx0 - 2 * SQUISH_2D
                dy_ext = dy0 - 2 - 2 * SQUISH_2D
        else:
            xsv_ext, ysv_ext = xsb, ysb
            dx_ext, dy_ext = dx0, dy0
        xsb += 1
        ysb += 1
        dx0 = dx0 - 1 - 2 * SQUISH_2D
        dy0 = dy0 - 1 - 2 * SQUISH_2D

    # The triangle's own corner, (0,0) or (1,1), then the extra vertex.
    value += _contribution2(perm, xsb, ysb, dx0, dy0)
    value += _contribution2(perm, xsv_ext, ysv_ext, dx_ext, dy_ext)
    return value / NORM_2D


@kernel
def _tetrahedron_at_origin3(
    perm: Any,
    grad_index: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    xins: float,
    yins: float,
    zins: float,
    in_sum: float,
    dx0: float,
    dy0: float,
    dz0: float,
) -> float:
    """Sum of the 3D contributions when the point lies in the tetrahedron at (0,0,0)."""
    # The two closest of (1,0,0), (0,1,0), (0,0,1), as bit sets of their coordinates.
    a_point, a_score = 0x01, xins
    b_point, b_score = 0x02, yins
    if a_score >= b_score and zins > b_score:
        b_point, b_score = 0x04, zins
    elif a_score < b_score and zins > a_score:
        a_point, a_score = 0x04, zins

    # The two lattice points outside the tetrahedron that may contribute.
    wins = 1 - in_sum
    if wins > a_score or wins > b_score:
        # (0,0,0) is one of the closest two vertices; the other is the closer of a and b.
        c = b_point if b_score > a_score else a_point
        if (c & 0x01) == 0:
            xsv_ext0, xsv_ext1 = xsb - 1, xsb
            dx_ext0, dx_ext1 = dx0 + 1, dx0
        else:
            xsv_ext0 = xsv_ext1 = xsb + 1
            dx_ext0 = dx_ext1 = dx0 - 1
        if (c & 0x02) == 0:
            ysv_ext0 = ysv_ext1 = ysb
            dy_ext0 = dy_ext1 = dy0
            if (c & 0x01) == 0:
                ysv_ext1 -= 1
                dy_ext1 += 1
            else:
                ysv_ext0 -= 1
                dy_ext0 += 1
        else:
            ysv_ext0 = ysv_ext1 = ysb + 1
            dy_ext0 = dy_ext1 = dy0 - 1
        if (c & 0x04) == 0:
            zsv_ext0, zsv_ext1 = zsb, zsb - 1
            dz_ext0, dz_ext1 = dz0, dz0 + 1
        else:
            zsv_ext0 = zsv_ext1 = zsb + 1
            dz_ext0 = dz_ext1 = dz0 - 1
    else:
        # (0,0,0) is not among the closest two: they decide both extra vertices.
        c = a_point | b_point
        if (c & 0x01) == 0:
            xsv_ext0, xsv_ext1 = xsb, xsb - 1
            dx_ext0 = dx0 - 2 * SQUISH_3D
            dx_ext1 = dx0 + 1 - SQUISH_3D
        else:
            xsv_ext0 = xsv_ext1 = xsb + 1
            dx_ext0 = dx0 - 1 - 2 * SQUISH_3D
            dx_ext1 = dx0 - 1 - SQUISH_3D
        if (c & 0x02) == 0:
            ysv_ext0, ysv_ext1 = ysb, ysb - 1
            dy_ext0 = dy0 - 2 * SQUISH_3D
            dy_ext1 = dy0 + 1 - SQUISH_3D
        else:
            ysv_ext0 = ysv_ext1 = ysb + 1
            dy_ext0 = dy0 - 1 - 2 * SQUISH_3D
            dy_ext1 = dy0 - 1 - SQUISH_3D
        if (c & 0x04) == 0:
            zsv_ext0, zsv_ext1 = zsb, zsb - 1
            dz_ext0 = dz0 - 2 * SQUISH_3D
            dz_ext1 = dz0 + 1 - SQUISH_3D
        else:
            zsv_ext0 = zsv_ext1 = zsb + 1
            dz_ext0 = dz0 - 1 - 2 * SQUISH_3D
            dz_ext1 = dz0 - 1 - SQUISH_3D

    # The tetrahedron's four vertices: (0,0,0), (1,0,0), (0,1,0), (0,0,1).
    value = 0.0
    value += _contribution3(perm, grad_index, xsb, ysb, zsb, dx0, dy0, dz0)
    dx1 = dx0 - 1 - SQUISH_3D
    dy1 = dy0 - SQUISH_3D
    dz1 = dz0 - SQUISH_3D
    value += _contribution3(perm, grad_index, xsb + 1, ysb, zsb, dx1, dy1, dz1)
    dx2 = dx0 - SQUISH_3D
    dy2 = dy0 - 1 - SQUISH_3D
    value += _contribution3(perm, grad_index, xsb, ysb + 1, zsb, dx2, dy2, dz1)
    dz3 = dz0 - 1 - SQUISH_3D
    value += _contribution3(perm, grad_index, xsb, ysb, zsb + 1, dx2, dy1, dz3)

    # The two extra vertices.
    value += _contribution3(
        perm, grad_index, xsv_ext0, ysv_ext0, zsv_ext0, dx_ext0, dy_ext0, dz_ext0
    )
    value += _contribution3(
        perm, grad_index, xsv_ext1, ysv_ext1, zsv_ext1, dx_ext1, dy_ext1, dz_ext1
    )
    return value


@kernel
def _tetrahedron_at_far_corner3(
    perm: Any,
    grad_index: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    xins: float,
    yins: float,
    zins: float,
    in_sum: float,
    dx0: float,
    dy0: float,
    dz0: float,
) -> float:
    """Sum of the 3D contributions when the point lies in the tetrahedron at (1,1,1)."""
    # The two closest of (1,1,0), (1,0,1), (0,1,1), as bit sets of their coordinates.
    a_point, a_score = 0x06, xins
    b_point, b_score = 0x05, yins
    if a_score <= b_score and zins < b_score:
        b_point, b_score = 0x03, zins
    elif a_score > b_score and zins < a_score:
        a_point, a_score = 0x03, zins

    # The two lattice points outside the tetrahedron that may contribute.
    wins = 3 - in_sum
    if wins < a_score or wins < b_score:
        # (1,1,1) is one of the closest two vertices; the other is the closer of a and b.
        c = b_point if b_score < a_score else a_point
        if (c & 0x01) != 0:
            xsv_ext0, xsv_ext1 = xsb + 2, xsb + 1
            dx_ext0 = dx0 - 2 - 3 * SQUISH_3D
            dx_ext1 = dx0 - 1 - 3 * SQUISH_3D
        else:
            xsv_ext0 = xsv_ext1 = xsb
            dx_ext0 = dx_ext1 = dx0 - 3 * SQUISH_3D
        if (c & 0x02) != 0:
            ysv_ext0 = ysv_ext1 = ysb + 1
            dy_ext0 = dy_ext1 = dy0 - 1 - 3 * SQUISH_3D
            if (c & 0x01) != 0:
                ysv_ext1 += 1
                dy_ext1 -= 1
            else:
                ysv_ext0 += 1
                dy_ext0 -= 1
        else:
            ysv_ext0 = ysv_ext1 = ysb
            dy_ext0 = dy_ext1 = dy0 - 3 * SQUISH_3D
        if (c & 0x04) != 0:
            zsv_ext0, zsv_ext1 = zsb + 1, zsb + 2
            dz_ext0 = dz0 - 1 - 3 * SQUISH_3D
            dz_ext1 = dz0 - 2 - 3 * SQUISH_3D
        else:
            zsv_ext0 = zsv_ext1 = zsb
            dz_ext0 = dz_ext1 = dz0 - 3 * SQUISH_3D
    else:
        # (1,1,1) is not among the closest two: they decide both extra vertices.
        c = a_point & b_point
        if (c & 0x01) != 0:
            xsv_ext0, xsv_ext1 = xsb + 1, xsb + 2
            dx_ext0 = dx0 - 1 - SQUISH_3D
            dx_ext1 = dx0 - 2 - 2 * SQUISH_3D
        else:
            xsv_ext0 = xsv_ext1 = xsb
            dx_ext0 = dx0 - SQUISH_3D
            dx_ext1 = dx0 - 2 * SQUISH_3D
        if (c & 0x02) != 0:
            ysv_ext0, ysv_ext1 = ysb + 1, ysb + 2
            dy_ext0 = dy0 - 1 - SQUISH_3D
            dy_ext1 = dy0 - 2 - 2 * SQUISH_3D
        else:
            ysv_ext0 = ysv_ext1 = ysb
            dy_ext0 = dy0 - SQUISH_3D
            dy_ext1 = dy0 - 2 * SQUISH_3D
        if (c & 0x04) != 0:
            zsv_ext0, zsv_ext1 = zsb + 1, zsb + 2
            dz_ext0 = dz0 - 1 - SQUISH_3D
            dz_ext1 = dz0 - 2 - 2 * SQUISH_3D
        else:
            zsv_ext0 = zsv_ext1 = zsb
            dz_ext0 = dz0 - SQUISH_3D
            dz_ext1 = dz0 - 2 * SQUISH_3D

    # The tetrahedron's four vertices: (1,1,0), (1,0,1), (0,1,1), (1,1,1).
    value = 0.0
    dx3 = dx0 - 1 - 2 * SQUISH_3D
    dy3 = dy0 - 1 - 2 * SQUISH_3D
    dz3 = dz0 - 2 * SQUISH_3D
    value += _contribution3(perm, grad_index, xsb + 1, ysb + 1, zsb, dx3, dy3, dz3)
    dy2 = dy0 - 2 * SQUISH_3D
    dz2 = dz0 - 1 - 2 * SQUISH_3D
    value += _contribution3(perm, grad_index, xsb + 1, ysb, zsb + 1, dx3, dy2, dz2)
    dx1 = dx0 - 2 * SQUISH_3D
    value += _contribution3(perm, grad_index, xsb, ysb + 1, zsb + 1, dx1, dy3, dz2)
    dx0 = dx0 - 1 - 3 * SQUISH_3D
    dy0 = dy0 - 1 - 3 * SQUISH_3D
    dz0 = dz0 - 1 - 3 * SQUISH_3D
    value += _contribution3(perm, grad_index, xsb + 1, ysb + 1, zsb + 1, dx0, dy0, dz0)

    # The two extra vertices.
    value += _contribution3(
        perm, grad_index, xsv_ext0, ysv_ext0, zsv_ext0, dx_ext0, dy_ext0, dz_ext0
    )
    value += _contribution3(
        perm, grad_index, xsv_ext1, ysv_ext1, zsv_ext1, dx_ext1, dy_ext1, dz_ext1
    )
    return value


@kernel
def _octahedron3(
    perm: Any,
    grad_index: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    xins: float,
    yins: float,
    zins: float,
    dx0: float,
    dy0: float,
    dz0: float,
) -> float:
    """Sum of the 3D contributions when the point lies in the octahedron between them."""
    # Closer of (0,0,1) and (1,1,0), then closer of (0,1,0) and (1,0,1); "further side" means
    # on the (1,1,1) side.
    p1 = xins + yins
    if p1 > 1:
        a_score, a_point, a_is_further_side = p1 - 1, 0x03, True
    else:
        a_score, a_point, a_is_further_side = 1 - p1, 0x04, False
    p2 = xins + zins
    if p2 > 1:
        b_score, b_point, b_is_further_side = p2 - 1, 0x05, True
    else:
        b_score, b_point, b_is_further_side = 1 - p2, 0x02, False

    # The closer of (1,0,0) and (0,1,1) replaces the further of a and b, if closer.
    p3 = yins + zins
    if p3 > 1:
        score = p3 - 1
        if a_score <= b_score and a_score < score:
            a_score, a_point, a_is_further_side = score, 0x06, True
        elif a_score > b_score and b_score < score:
            b_score, b_point, b_is_further_side = score, 0x06, True
    else:
        score = 1 - p3
        if a_score <= b_score and a_score < score:
            a_score, a_point, a_is_further_side = score, 0x01, False
        elif a_score > b_score and b_score < score:
            b_score, b_point, b_is_further_side = score, 0x01, False

    # Where the closest two points lie decides the two extra vertices.
    if a_is_further_side == b_is_further_side:
        if a_is_further_side:
            # Both on the (1,1,1) side: one extra vertex is (1,1,1), the other lies along the
            # axis the two share.
            dx_ext0 = dx0 - 1 - 3 * SQUISH_3D
            dy_ext0 = dy0 - 1 - 3 * SQUISH_3D
            dz_ext0 = dz0 - 1 - 3 * SQUISH_3D
            xsv_ext0, ysv_ext0, zsv_ext0 = xsb + 1, ysb + 1, zsb + 1
            c = a_point & b_point
            if (c & 0x01) != 0:
                dx_ext1 = dx0 - 2 - 2 * SQUISH_3D
                dy_ext1 = dy0 - 2 * SQUISH_3D
                dz_ext1 = dz0 - 2 * SQUISH_3D
                xsv_ext1, ysv_ext1, zsv_ext1 = xsb + 2, ysb, zsb
            elif (c & 0x02) != 0:
                dx_ext1 = dx0 - 2 * SQUISH_3D
                dy_ext1 = dy0 - 2 - 2 * SQUISH_3D
                dz_ext1 = dz0 - 2 * SQUISH_3D
                xsv_ext1, ysv_ext1, zsv_ext1 = xsb, ysb + 2, zsb
            else:
                dx_ext1 = dx0 - 2 * SQUISH_3D
                dy_ext1 = dy0 - 2 * SQUISH_3D
                dz_ext1 = dz0 - 2 - 2 * SQUISH_3D
                xsv_ext1, ysv_ext1, zsv_ext1 = xsb, ysb, zsb + 2
        else:
            # Both on the (0,0,0) side: one extra vertex is (0,0,0), the other lies along the
            # axis both omit.
            dx_ext0, dy_ext0, dz_ext0 = dx0, dy0, dz0
            xsv_ext0, ysv_ext0, zsv_ext0 = xsb, ysb, zsb
            c = a_point | b_point
            if (c & 0x01) == 0:
                dx_ext1 = dx0 + 1 - SQUISH_3D
                dy_ext1 = dy0 - 1 - SQUISH_3D
                dz_ext1 = dz0 - 1 - SQUISH_3D
                xsv_ext1, ysv_ext1, zsv_ext1 = xsb - 1, ysb + 1, zsb + 1
            elif (c & 0x02) == 0:
                dx_ext1 = dx0 - 1 - SQUISH_3D
                dy_ext1 = dy0 + 1 - SQUISH_3D
                dz_ext1 = dz0 - 1 - SQUISH_3D
                xsv_ext1, ysv_ext1, zsv_ext1 = xsb + 1, ysb - 1, zsb + 1
            else:
                dx_ext1 = dx0 - 1 - SQUISH_3D
                dy_ext1 = dy0 - 1 - SQUISH_3D
                dz_ext1 = dz0 + 1 - SQUISH_3D
                xsv_ext1, ysv_ext1, zsv_ext1 = xsb + 1, ysb + 1, zsb - 1
    else:
        # One on each side: c1 on the (1,1,1) side, c2 on the (0,0,0) side.
        if a_is_further_side:
            c1, c2 = a_point, b_point
        else:
            c1, c2 = b_point, a_point
        # One extra vertex is a permutation of (1,1,-1).
        if (c1 & 0x01) == 0:
            dx_ext0 = dx0 + 1 - SQUISH_3D
            dy_ext0 = dy0 - 1 - SQUISH_3D
            dz_ext0 = dz0 - 1 - SQUISH_3D
            xsv_ext0, ysv_ext0, zsv_ext0 = xsb - 1, ysb + 1, zsb + 1
        elif (c1 & 0x02) == 0:
            dx_ext0 = dx0 - 1 - SQUISH_3D
            dy_ext0 = dy0 + 1 - SQUISH_3D
            dz_ext0 = dz0 - 1 - SQUISH_3D
            xsv_ext0, ysv_ext0, zsv_ext0 = xsb + 1, ysb - 1, zsb + 1
        else:
            dx_ext0 = dx0 - 1 - SQUISH_3D
            dy_ext0 = dy0 - 1 - SQUISH_3D
            dz_ext0 = dz0 + 1 - SQUISH_3D
            xsv_ext0, ysv_ext0, zsv_ext0 = xsb + 1, ysb + 1, zsb - 1
        # The other is a permutation of (0,0,2).
        dx_ext1 = dx0 - 2 * SQUISH_3D
        dy_ext1 = dy0 - 2 * SQUISH_3D
        dz_ext1 = dz0 - 2 * SQUISH_3D
        xsv_ext1, ysv_ext1, zsv_ext1 = xsb, ysb, zsb
        if (c2 & 0x01) != 0:
            dx_ext1 -= 2
            xsv_ext1 += 2
        elif (c2 & 0x02) != 0:
            dy_ext1 -= 2
            ysv_ext1 += 2
        else:
            dz_ext1 -= 2
            zsv_ext1 += 2

    # The octahedron's six vertices: (1,0,0), (0,1,0), (0,0,1), (1,1,0), (1,0,1), (0,1,1).
    value = 0.0
    dx1 = dx0 - 1 - SQUISH_3D
    dy1 = dy0 - SQUISH_3D
    dz1 = dz0 - SQUISH_3D
    value += _contribution3(perm, grad_index, xsb + 1, ysb, zsb, dx1, dy1, dz1)
    dx2 = dx0 - SQUISH_3D
    dy2 = dy0 - 1 - SQUISH_3D
    value += _contribution3(perm, grad_index, xsb, ysb + 1, zsb, dx2, dy2, dz1)
    dz3 = dz0 - 1 - SQUISH_3D
    value += _contribution3(perm, grad_index, xsb, ysb, zsb + 1, dx2, dy1, dz3)
    dx4 = dx0 - 1 - 2 * SQUISH_3D
    dy4 = dy0 - 1 - 2 * SQUISH_3D
    dz4 = dz0 - 2 * SQUISH_3D
    value += _contribution3(perm, grad_index, xsb + 1, ysb + 1, zsb, dx4, dy4, dz4)
    dy5 = dy0 - 2 * SQUISH_3D
    dz5 = dz0 - 1 - 2 * SQUISH_3D
    value += _contribution3(perm, grad_index, xsb + 1, ysb, zsb + 1, dx4, dy5, dz5)
    dx6 = dx0 - 2 * SQUISH_3D
    value += _contribution3(perm, grad_index, xsb, ysb + 1, zsb + 1, dx6, dy4, dz5)

    # The two extra vertices.
    value += _contribution3(
        perm, grad_index, xsv_ext0, ysv_ext0, zsv_ext0, dx_ext0, dy_ext0, dz_ext0
    )
    value += _contribution3(
        perm, grad_index, xsv_ext1, ysv_ext1, zsv_ext1, dx_ext1, dy_ext1, dz_ext1
    )
    return value


@kernel
def noise3_kernel(perm: Any, perm_grad_index_3d: Any, x: float, y: float, z: float) -> float:
    """3D OpenSimplex at (x, y, z) with the tables of :func:`tables`.

    The skewed cube holding the point splits into two tetrahedra and an octahedron; the
    region's vertices and two extra lattice points contribute.
    """
    # Skew onto the cubic lattice and find the rhombohedron (skewed cube) holding the point.
    stretch_offset = (x + y + z) * STRETCH_3D
    xs = x + stretch_offset
    ys = y + stretch_offset
    zs = z + stretch_offset
    xsb = _fast_floor(xs)
    ysb = _fast_floor(ys)
    zsb = _fast_floor(zs)
    squish_offset = (xsb + ysb + zsb) * SQUISH_3D
    dx0 = x - (xsb + squish_offset)
    dy0 = y - (ysb + squish_offset)
    dz0 = z - (zsb + squish_offset)
    xins = xs - xsb
    yins = ys - ysb
    zins = zs - zsb
    in_sum = xins + yins + zins

    # The region of the rhombohedron decides which lattice points contribute.
    if in_sum <= 1:
        value = _tetrahedron_at_origin3(
            perm, perm_grad_index_3d, xsb, ysb, zsb, xins, yins, zins, in_sum, dx0, dy0, dz0
        )
    elif in_sum >= 2:
        value = _tetrahedron_at_far_corner3(
            perm, perm_grad_index_3d, xsb, ysb, zsb, xins, yins, zins, in_sum, dx0, dy0, dz0
        )
    else:
        value = _octahedron3(
            perm, perm_grad_index_3d, xsb, ysb, zsb, xins, yins, zins, dx0, dy0, dz0
        )
    return value / NORM_3D


@kernel
def _keep_two_largest(
    a_score: float,
    a_point: int,
    a_is_bigger_side: bool,
    b_score: float,
    b_point: int,
    b_is_bigger_side: bool,
    score: float,
    point: int,
    is_bigger_side: bool,
) -> tuple[float, int, bool, float, int, bool]:
    """Replace the lower-scored of candidates a and b by ``point`` if it scores higher.

    Ties resolve as in the reference: b is replaced when a and b score the same.
    """
    if a_score >= b_score and score > b_score:
        return a_score, a_point, a_is_bigger_side, score, point, is_bigger_side
    if a_score < b_score and score > a_score:
        return score, point, is_bigger_side, b_score, b_point, b_is_bigger_side
    return a_score, a_point, a_is_bigger_side, b_score, b_point, b_is_bigger_side


@kernel
def _keep_two_smallest(
    a_score: float,
    a_point: int,
    a_is_bigger_side: bool,
    b_score: float,
    b_point: int,
    b_is_bigger_side: bool,
    score: float,
    point: int,
    is_bigger_side: bool,
) -> tuple[float, int, bool, float, int, bool]:
    """Replace the higher-scored of candidates a and b by ``point`` if it scores lower.

    Ties resolve as in the reference: b is replaced when a and b score the same.
    """
    if a_score <= b_score and score < b_score:
        return a_score, a_point, a_is_bigger_side, score, point, is_bigger_side
    if a_score > b_score and score < a_score:
        return score, point, is_bigger_side, b_score, b_point, b_is_bigger_side
    return a_score, a_point, a_is_bigger_side, b_score, b_point, b_is_bigger_side


@kernel
def _add_one_unit_vertices4(
    value: float,
    perm: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> float:
    """Add, in the reference's order, the contributions of (1,0,0,0) ... (0,0,0,1)."""
    dx1 = dx0 - 1 - SQUISH_4D
    dy1 = dy0 - SQUISH_4D
    dz1 = dz0 - SQUISH_4D
    dw1 = dw0 - SQUISH_4D
    value += _contribution4(perm, xsb + 1, ysb, zsb, wsb, dx1, dy1, dz1, dw1)
    dx2 = dx0 - SQUISH_4D
    dy2 = dy0 - 1 - SQUISH_4D
    value += _contribution4(perm, xsb, ysb + 1, zsb, wsb, dx2, dy2, dz1, dw1)
    dz3 = dz0 - 1 - SQUISH_4D
    value += _contribution4(perm, xsb, ysb, zsb + 1, wsb, dx2, dy1, dz3, dw1)
    dw4 = dw0 - 1 - SQUISH_4D
    value += _contribution4(perm, xsb, ysb, zsb, wsb + 1, dx2, dy1, dz1, dw4)
    return value


@kernel
def _add_two_unit_vertices4(
    value: float,
    perm: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> float:
    """Add, in the reference's order, the contributions of (1,1,0,0) ... (0,0,1,1)."""
    dx_one = dx0 - 1 - 2 * SQUISH_4D
    dy_one = dy0 - 1 - 2 * SQUISH_4D
    dz_one = dz0 - 1 - 2 * SQUISH_4D
    dw_one = dw0 - 1 - 2 * SQUISH_4D
    dx_zero = dx0 - 2 * SQUISH_4D
    dy_zero = dy0 - 2 * SQUISH_4D
    dz_zero = dz0 - 2 * SQUISH_4D
    dw_zero = dw0 - 2 * SQUISH_4D
    value += _contribution4(perm, xsb + 1, ysb + 1, zsb, wsb, dx_one, dy_one, dz_zero, dw_zero)
    value += _contribution4(perm, xsb + 1, ysb, zsb + 1, wsb, dx_one, dy_zero, dz_one, dw_zero)
    value += _contribution4(perm, xsb + 1, ysb, zsb, wsb + 1, dx_one, dy_zero, dz_zero, dw_one)
    value += _contribution4(perm, xsb, ysb + 1, zsb + 1, wsb, dx_zero, dy_one, dz_one, dw_zero)
    value += _contribution4(perm, xsb, ysb + 1, zsb, wsb + 1, dx_zero, dy_one, dz_zero, dw_one)
    value += _contribution4(perm, xsb, ysb, zsb + 1, wsb + 1, dx_zero, dy_zero, dz_one, dw_one)
    return value


@kernel
def _add_three_unit_vertices4(
    value: float,
    perm: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> float:
    """Add, in the reference's order, the contributions of (1,1,1,0) ... (0,1,1,1)."""
    dx4 = dx0 - 1 - 3 * SQUISH_4D
    dy4 = dy0 - 1 - 3 * SQUISH_4D
    dz4 = dz0 - 1 - 3 * SQUISH_4D
    dw4 = dw0 - 3 * SQUISH_4D
    value += _contribution4(perm, xsb + 1, ysb + 1, zsb + 1, wsb, dx4, dy4, dz4, dw4)
    dz3 = dz0 - 3 * SQUISH_4D
    dw3 = dw0 - 1 - 3 * SQUISH_4D
    value += _contribution4(perm, xsb + 1, ysb + 1, zsb, wsb + 1, dx4, dy4, dz3, dw3)
    dy2 = dy0 - 3 * SQUISH_4D
    value += _contribution4(perm, xsb + 1, ysb, zsb + 1, wsb + 1, dx4, dy2, dz4, dw3)
    dx1 = dx0 - 3 * SQUISH_4D
    value += _contribution4(perm, xsb, ysb + 1, zsb + 1, wsb + 1, dx1, dy4, dz4, dw3)
    return value


@kernel
def _pentachoron_at_origin4(
    perm: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    xins: float,
    yins: float,
    zins: float,
    wins: float,
    in_sum: float,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> float:
    """Sum of the 4D contributions when the point lies in the pentachoron at (0,0,0,0)."""
    # The two closest of (1,0,0,0) ... (0,0,0,1), as bit sets of their coordinates.
    a_score, a_point, _, b_score, b_point, _ = _keep_two_largest(
        xins, 0x01, True, yins, 0x02, True, zins, 0x04, True
    )
    a_score, a_point, _, b_score, b_point, _ = _keep_two_largest(
        a_score, a_point, True, b_score, b_point, True, wins, 0x08, True
    )

    # The three lattice points outside the pentachoron that may contribute.
    uins = 1 - in_sum
    if uins > a_score or uins > b_score:
        # (0,0,0,0) is one of the closest two vertices; the other is the closer of a and b.
        c = b_point if b_score > a_score else a_point
        if (c & 0x01) == 0:
            xsv_ext0 = xsb - 1
            xsv_ext1 = xsv_ext2 = xsb
            dx_ext0 = dx0 + 1
            dx_ext1 = dx_ext2 = dx0
        else:
            xsv_ext0 = xsv_ext1 = xsv_ext2 = xsb + 1
            dx_ext0 = dx_ext1 = dx_ext2 = dx0 - 1
        if (c & 0x02) == 0:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb
            dy_ext0 = dy_ext1 = dy_ext2 = dy0
            if (c & 0x01) == 0x01:
                ysv_ext0 -= 1
                dy_ext0 += 1
            else:
                ysv_ext1 -= 1
                dy_ext1 += 1
        else:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb + 1
            dy_ext0 = dy_ext1 = dy_ext2 = dy0 - 1
        if (c & 0x04) == 0:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb
            dz_ext0 = dz_ext1 = dz_ext2 = dz0
            if (c & 0x03) != 0:
                if (c & 0x03) == 0x03:
                    zsv_ext0 -= 1
                    dz_ext0 += 1
                else:
                    zsv_ext1 -= 1
                    dz_ext1 += 1
            else:
                zsv_ext2 -= 1
                dz_ext2 += 1
        else:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb + 1
            dz_ext0 = dz_ext1 = dz_ext2 = dz0 - 1
        if (c & 0x08) == 0:
            wsv_ext0 = wsv_ext1 = wsb
            wsv_ext2 = wsb - 1
            dw_ext0 = dw_ext1 = dw0
            dw_ext2 = dw0 + 1
        else:
            wsv_ext0 = wsv_ext1 = wsv_ext2 = wsb + 1
            dw_ext0 = dw_ext1 = dw_ext2 = dw0 - 1
    else:
        # (0,0,0,0) is not among the closest two: they decide the three extra vertices.
        c = a_point | b_point
        if (c & 0x01) == 0:
            xsv_ext0 = xsv_ext2 = xsb
            xsv_ext1 = xsb - 1
            dx_ext0 = dx0 - 2 * SQUISH_4D
            dx_ext1 = dx0 + 1 - SQUISH_4D
            dx_ext2 = dx0 - SQUISH_4D
        else:
            xsv_ext0 = xsv_ext1 = xsv_ext2 = xsb + 1
            dx_ext0 = dx0 - 1 - 2 * SQUISH_4D
            dx_ext1 = dx_ext2 = dx0 - 1 - SQUISH_4D
        if (c & 0x02) == 0:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb
            dy_ext0 = dy0 - 2 * SQUISH_4D
            dy_ext1 = dy_ext2 = dy0 - SQUISH_4D
            if (c & 0x01) == 0x01:
                ysv_ext1 -= 1
                dy_ext1 += 1
            else:
                ysv_ext2 -= 1
                dy_ext2 += 1
        else:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb + 1
            dy_ext0 = dy0 - 1 - 2 * SQUISH_4D
            dy_ext1 = dy_ext2 = dy0 - 1 - SQUISH_4D
        if (c & 0x04) == 0:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb
            dz_ext0 = dz0 - 2 * SQUISH_4D
            dz_ext1 = dz_ext2 = dz0 - SQUISH_4D
            if (c & 0x03) == 0x03:
                zsv_ext1 -= 1
                dz_ext1 += 1
            else:
                zsv_ext2 -= 1
                dz_ext2 += 1
        else:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb + 1
            dz_ext0 = dz0 - 1 - 2 * SQUISH_4D
            dz_ext1 = dz_ext2 = dz0 - 1 - SQUISH_4D
        if (c & 0x08) == 0:
            wsv_ext0 = wsv_ext1 = wsb
            wsv_ext2 = wsb - 1
            dw_ext0 = dw0 - 2 * SQUISH_4D
            dw_ext1 = dw0 - SQUISH_4D
            dw_ext2 = dw0 + 1 - SQUISH_4D
        else:
            wsv_ext0 = wsv_ext1 = wsv_ext2 = wsb + 1
            dw_ext0 = dw0 - 1 - 2 * SQUISH_4D
            dw_ext1 = dw_ext2 = dw0 - 1 - SQUISH_4D

    # The pentachoron's five vertices, then the three extra ones.
    value = 0.0
    value += _contribution4(perm, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    value = _add_one_unit_vertices4(value, perm, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    value += _contribution4(
        perm, xsv_ext0, ysv_ext0, zsv_ext0, wsv_ext0, dx_ext0, dy_ext0, dz_ext0, dw_ext0
    )
    value += _contribution4(
        perm, xsv_ext1, ysv_ext1, zsv_ext1, wsv_ext1, dx_ext1, dy_ext1, dz_ext1, dw_ext1
    )
    value += _contribution4(
        perm, xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2
    )
    return value


@kernel
def _pentachoron_at_far_corner4(
    perm: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    xins: float,
    yins: float,
    zins: float,
    wins: float,
    in_sum: float,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> float:
    """Sum of the 4D contributions when the point lies in the pentachoron at (1,1,1,1)."""
    # The two closest of (1,1,1,0) ... (0,1,1,1), as bit sets of their coordinates.
    a_score, a_point, _, b_score, b_point, _ = _keep_two_smallest(
        xins, 0x0E, True, yins, 0x0D, True, zins, 0x0B, True
    )
    a_score, a_point, _, b_score, b_point, _ = _keep_two_smallest(
        a_score, a_point, True, b_score, b_point, True, wins, 0x07, True
    )

    # The three lattice points outside the pentachoron that may contribute.
    uins = 4 - in_sum
    if uins < a_score or uins < b_score:
        # (1,1,1,1) is one of the closest two vertices; the other is the closer of a and b.
        c = b_point if b_score < a_score else a_point
        if (c & 0x01) != 0:
            xsv_ext0 = xsb + 2
            xsv_ext1 = xsv_ext2 = xsb + 1
            dx_ext0 = dx0 - 2 - 4 * SQUISH_4D
            dx_ext1 = dx_ext2 = dx0 - 1 - 4 * SQUISH_4D
        else:
            xsv_ext0 = xsv_ext1 = xsv_ext2 = xsb
            dx_ext0 = dx_ext1 = dx_ext2 = dx0 - 4 * SQUISH_4D
        if (c & 0x02) != 0:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb + 1
            dy_ext0 = dy_ext1 = dy_ext2 = dy0 - 1 - 4 * SQUISH_4D
            if (c & 0x01) != 0:
                ysv_ext1 += 1
                dy_ext1 -= 1
            else:
                ysv_ext0 += 1
                dy_ext0 -= 1
        else:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb
            dy_ext0 = dy_ext1 = dy_ext2 = dy0 - 4 * SQUISH_4D
        if (c & 0x04) != 0:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb + 1
            dz_ext0 = dz_ext1 = dz_ext2 = dz0 - 1 - 4 * SQUISH_4D
            if (c & 0x03) != 0x03:
                if (c & 0x03) == 0:
                    zsv_ext0 += 1
                    dz_ext0 -= 1
                else:
                    zsv_ext1 += 1
                    dz_ext1 -= 1
            else:
                zsv_ext2 += 1
                dz_ext2 -= 1
        else:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb
            dz_ext0 = dz_ext1 = dz_ext2 = dz0 - 4 * SQUISH_4D
        if (c & 0x08) != 0:
            wsv_ext0 = wsv_ext1 = wsb + 1
            wsv_ext2 = wsb + 2
            dw_ext0 = dw_ext1 = dw0 - 1 - 4 * SQUISH_4D
            dw_ext2 = dw0 - 2 - 4 * SQUISH_4D
        else:
            wsv_ext0 = wsv_ext1 = wsv_ext2 = wsb
            dw_ext0 = dw_ext1 = dw_ext2 = dw0 - 4 * SQUISH_4D
    else:
        # (1,1,1,1) is not among the closest two: they decide the three extra vertices.
        c = a_point & b_point
        if (c & 0x01) != 0:
            xsv_ext0 = xsv_ext2 = xsb + 1
            xsv_ext1 = xsb + 2
            dx_ext0 = dx0 - 1 - 2 * SQUISH_4D
            dx_ext1 = dx0 - 2 - 3 * SQUISH_4D
            dx_ext2 = dx0 - 1 - 3 * SQUISH_4D
        else:
            xsv_ext0 = xsv_ext1 = xsv_ext2 = xsb
            dx_ext0 = dx0 - 2 * SQUISH_4D
            dx_ext1 = dx_ext2 = dx0 - 3 * SQUISH_4D
        if (c & 0x02) != 0:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb + 1
            dy_ext0 = dy0 - 1 - 2 * SQUISH_4D
            dy_ext1 = dy_ext2 = dy0 - 1 - 3 * SQUISH_4D
            if (c & 0x01) != 0:
                ysv_ext2 += 1
                dy_ext2 -= 1
            else:
                ysv_ext1 += 1
                dy_ext1 -= 1
        else:
            ysv_ext0 = ysv_ext1 = ysv_ext2 = ysb
            dy_ext0 = dy0 - 2 * SQUISH_4D
            dy_ext1 = dy_ext2 = dy0 - 3 * SQUISH_4D
        if (c & 0x04) != 0:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb + 1
            dz_ext0 = dz0 - 1 - 2 * SQUISH_4D
            dz_ext1 = dz_ext2 = dz0 - 1 - 3 * SQUISH_4D
            if (c & 0x03) != 0:
                zsv_ext2 += 1
                dz_ext2 -= 1
            else:
                zsv_ext1 += 1
                dz_ext1 -= 1
        else:
            zsv_ext0 = zsv_ext1 = zsv_ext2 = zsb
            dz_ext0 = dz0 - 2 * SQUISH_4D
            dz_ext1 = dz_ext2 = dz0 - 3 * SQUISH_4D
        if (c & 0x08) != 0:
            wsv_ext0 = wsv_ext1 = wsb + 1
            wsv_ext2 = wsb + 2
            dw_ext0 = dw0 - 1 - 2 * SQUISH_4D
            dw_ext1 = dw0 - 1 - 3 * SQUISH_4D
            dw_ext2 = dw0 - 2 - 3 * SQUISH_4D
        else:
            wsv_ext0 = wsv_ext1 = wsv_ext2 = wsb
            dw_ext0 = dw0 - 2 * SQUISH_4D
            dw_ext1 = dw_ext2 = dw0 - 3 * SQUISH_4D

    # The pentachoron's five vertices, then the three extra ones.
    value = _add_three_unit_vertices4(0.0, perm, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    value += _contribution4(
        perm,
        xsb + 1,
        ysb + 1,
        zsb + 1,
        wsb + 1,
        dx0 - 1 - 4 * SQUISH_4D,
        dy0 - 1 - 4 * SQUISH_4D,
        dz0 - 1 - 4 * SQUISH_4D,
        dw0 - 1 - 4 * SQUISH_4D,
    )
    value += _contribution4(
        perm, xsv_ext0, ysv_ext0, zsv_ext0, wsv_ext0, dx_ext0, dy_ext0, dz_ext0, dw_ext0
    )
    value += _contribution4(
        perm, xsv_ext1, ysv_ext1, zsv_ext1, wsv_ext1, dx_ext1, dy_ext1, dz_ext1, dw_ext1
    )
    value += _contribution4(
        perm, xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2
    )
    return value


@kernel
def _zeros_to_minus_one4(
    c: int,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> tuple[
    int, int, int, int, float, float, float, float, int, int, int, int, float, float, float, float
]:
    """Two extra 4D vertices: vertex ``c`` (a bit set) with each 0 replaced by -1.

    Returns the lattice coordinates and offsets of both, in the reference's arithmetic.
    """
    if (c & 0x01) == 0:
        xsv0, xsv1 = xsb - 1, xsb
        dx_0 = dx0 + 1 - SQUISH_4D
        dx_1 = dx0 - SQUISH_4D
    else:
        xsv0 = xsv1 = xsb + 1
        dx_0 = dx_1 = dx0 - 1 - SQUISH_4D
    if (c & 0x02) == 0:
        ysv0 = ysv1 = ysb
        dy_0 = dy_1 = dy0 - SQUISH_4D
        if (c & 0x01) == 0x01:
            ysv0 -= 1
            dy_0 += 1
        else:
            ysv1 -= 1
            dy_1 += 1
    else:
        ysv0 = ysv1 = ysb + 1
        dy_0 = dy_1 = dy0 - 1 - SQUISH_4D
    if (c & 0x04) == 0:
        zsv0 = zsv1 = zsb
        dz_0 = dz_1 = dz0 - SQUISH_4D
        if (c & 0x03) == 0x03:
            zsv0 -= 1
            dz_0 += 1
        else:
            zsv1 -= 1
            dz_1 += 1
    else:
        zsv0 = zsv1 = zsb + 1
        dz_0 = dz_1 = dz0 - 1 - SQUISH_4D
    if (c & 0x08) == 0:
        wsv0, wsv1 = wsb, wsb - 1
        dw_0 = dw0 - SQUISH_4D
        dw_1 = dw0 + 1 - SQUISH_4D
    else:
        wsv0 = wsv1 = wsb + 1
        dw_0 = dw_1 = dw0 - 1 - SQUISH_4D
    return (
        xsv0, ysv0, zsv0, wsv0, dx_0, dy_0, dz_0, dw_0,
        xsv1, ysv1, zsv1, wsv1, dx_1, dy_1, dz_1, dw_1,
    )  # fmt: skip


@kernel
def _ones_to_two4(
    c: int,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> tuple[
    int, int, int, int, float, float, float, float, int, int, int, int, float, float, float, float
]:
    """Two extra 4D vertices: vertex ``c`` (a bit set) with each 1 replaced by 2.

    Returns the lattice coordinates and offsets of both, in the reference's arithmetic.
    """
    if (c & 0x01) != 0:
        xsv0, xsv1 = xsb + 2, xsb + 1
        dx_0 = dx0 - 2 - 3 * SQUISH_4D
        dx_1 = dx0 - 1 - 3 * SQUISH_4D
    else:
        xsv0 = xsv1 = xsb
        dx_0 = dx_1 = dx0 - 3 * SQUISH_4D
    if (c & 0x02) != 0:
        ysv0 = ysv1 = ysb + 1
        dy_0 = dy_1 = dy0 - 1 - 3 * SQUISH_4D
        if (c & 0x01) == 0:
            ysv0 += 1
            dy_0 -= 1
        else:
            ysv1 += 1
            dy_1 -= 1
    else:
        ysv0 = ysv1 = ysb
        dy_0 = dy_1 = dy0 - 3 * SQUISH_4D
    if (c & 0x04) != 0:
        zsv0 = zsv1 = zsb + 1
        dz_0 = dz_1 = dz0 - 1 - 3 * SQUISH_4D
        if (c & 0x03) == 0:
            zsv0 += 1
            dz_0 -= 1
        else:
            zsv1 += 1
            dz_1 -= 1
    else:
        zsv0 = zsv1 = zsb
        dz_0 = dz_1 = dz0 - 3 * SQUISH_4D
    if (c & 0x08) != 0:
        wsv0, wsv1 = wsb + 1, wsb + 2
        dw_0 = dw0 - 1 - 3 * SQUISH_4D
        dw_1 = dw0 - 2 - 3 * SQUISH_4D
    else:
        wsv0 = wsv1 = wsb
        dw_0 = dw_1 = dw0 - 3 * SQUISH_4D
    return (
        xsv0, ysv0, zsv0, wsv0, dx_0, dy_0, dz_0, dw_0,
        xsv1, ysv1, zsv1, wsv1, dx_1, dy_1, dz_1, dw_1,
    )  # fmt: skip


@kernel
def _zero_to_two4(
    c: int,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> tuple[int, int, int, int, float, float, float, float]:
    """The extra 4D vertex (0,0,0,2) permuted onto the first axis set in ``c``."""
    xsv, ysv, zsv, wsv = xsb, ysb, zsb, wsb
    dx = dx0 - 2 * SQUISH_4D
    dy = dy0 - 2 * SQUISH_4D
    dz = dz0 - 2 * SQUISH_4D
    dw = dw0 - 2 * SQUISH_4D
    if (c & 0x01) != 0:
        xsv += 2
        dx -= 2
    elif (c & 0x02) != 0:
        ysv += 2
        dy -= 2
    elif (c & 0x04) != 0:
        zsv += 2
        dz -= 2
    else:
        wsv += 2
        dw -= 2
    return xsv, ysv, zsv, wsv, dx, dy, dz, dw


@kernel
def _one_to_minus_one4(
    c: int,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> tuple[int, int, int, int, float, float, float, float]:
    """The extra 4D vertex (1,1,1,-1) permuted onto the first axis missing from ``c``."""
    xsv, ysv, zsv, wsv = xsb + 1, ysb + 1, zsb + 1, wsb + 1
    dx = dx0 - 1 - 2 * SQUISH_4D
    dy = dy0 - 1 - 2 * SQUISH_4D
    dz = dz0 - 1 - 2 * SQUISH_4D
    dw = dw0 - 1 - 2 * SQUISH_4D
    if (c & 0x01) == 0:
        xsv -= 2
        dx += 2
    elif (c & 0x02) == 0:
        ysv -= 2
        dy += 2
    elif (c & 0x04) == 0:
        zsv -= 2
        dz += 2
    else:
        wsv -= 2
        dw += 2
    return xsv, ysv, zsv, wsv, dx, dy, dz, dw


@kernel
def _first_dispentachoron4(
    perm: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    xins: float,
    yins: float,
    zins: float,
    wins: float,
    in_sum: float,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> float:
    """Sum of the 4D contributions in the first rectified 4-simplex (1 < in_sum <= 2)."""
    # The two closest vertices, starting from the closer of each opposite pair of
    # two-unit vertices ("bigger side"); each one-unit vertex may then replace one.
    if xins + yins > zins + wins:
        a_score, a_point = xins + yins, 0x03
    else:
        a_score, a_point = zins + wins, 0x0C
    if xins + zins > yins + wins:
        b_score, b_point = xins + zins, 0x05
    else:
        b_score, b_point = yins + wins, 0x0A
    if xins + wins > yins + zins:
        score, point = xins + wins, 0x09
    else:
        score, point = yins + zins, 0x06
    candidates = _keep_two_largest(
        a_score, a_point, True, b_score, b_point, True, score, point, True
    )
    candidates = _keep_two_largest(*candidates, 2 - in_sum + xins, 0x01, False)
    candidates = _keep_two_largest(*candidates, 2 - in_sum + yins, 0x02, False)
    candidates = _keep_two_largest(*candidates, 2 - in_sum + zins, 0x04, False)
    candidates = _keep_two_largest(*candidates, 2 - in_sum + wins, 0x08, False)
    _, a_point, a_is_bigger_side, _, b_point, b_is_bigger_side = candidates

    # Where the closest two points lie decides the three extra vertices.
    if a_is_bigger_side == b_is_bigger_side:
        if a_is_bigger_side:
            # Both on the bigger side: two extra vertices from their union, one of the form
            # (0,0,0,2) along their shared axis.
            c1 = a_point | b_point
            c2 = a_point & b_point
            if (c1 & 0x01) == 0:
                xsv_ext0, xsv_ext1 = xsb, xsb - 1
                dx_ext0 = dx0 - 3 * SQUISH_4D
                dx_ext1 = dx0 + 1 - 2 * SQUISH_4D
            else:
                xsv_ext0 = xsv_ext1 = xsb + 1
                dx_ext0 = dx0 - 1 - 3 * SQUISH_4D
                dx_ext1 = dx0 - 1 - 2 * SQUISH_4D
            if (c1 & 0x02) == 0:
                ysv_ext0, ysv_ext1 = ysb, ysb - 1
                dy_ext0 = dy0 - 3 * SQUISH_4D
                dy_ext1 = dy0 + 1 - 2 * SQUISH_4D
            else:
                ysv_ext0 = ysv_ext1 = ysb + 1
                dy_ext0 = dy0 - 1 - 3 * SQUISH_4D
                dy_ext1 = dy0 - 1 - 2 * SQUISH_4D
            if (c1 & 0x04) == 0:
                zsv_ext0, zsv_ext1 = zsb, zsb - 1
                dz_ext0 = dz0 - 3 * SQUISH_4D
                dz_ext1 = dz0 + 1 - 2 * SQUISH_4D
            else:
                zsv_ext0 = zsv_ext1 = zsb + 1
                dz_ext0 = dz0 - 1 - 3 * SQUISH_4D
                dz_ext1 = dz0 - 1 - 2 * SQUISH_4D
            if (c1 & 0x08) == 0:
                wsv_ext0, wsv_ext1 = wsb, wsb - 1
                dw_ext0 = dw0 - 3 * SQUISH_4D
                dw_ext1 = dw0 + 1 - 2 * SQUISH_4D
            else:
                wsv_ext0 = wsv_ext1 = wsb + 1
                dw_ext0 = dw0 - 1 - 3 * SQUISH_4D
                dw_ext1 = dw0 - 1 - 2 * SQUISH_4D
            xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2 = (
                _zero_to_two4(c2, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
            )
        else:
            # Both on the smaller side: one extra vertex is (0,0,0,0), the other two come
            # from the axes both omit.
            xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2 = xsb, ysb, zsb, wsb
            dx_ext2, dy_ext2, dz_ext2, dw_ext2 = dx0, dy0, dz0, dw0
            c = a_point | b_point
            (
                xsv_ext0,
                ysv_ext0,
                zsv_ext0,
                wsv_ext0,
                dx_ext0,
                dy_ext0,
                dz_ext0,
                dw_ext0,
                xsv_ext1,
                ysv_ext1,
                zsv_ext1,
                wsv_ext1,
                dx_ext1,
                dy_ext1,
                dz_ext1,
                dw_ext1,
            ) = _zeros_to_minus_one4(c, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    else:
        # One on each side: c1 on the bigger side, c2 on the smaller.
        if a_is_bigger_side:
            c1, c2 = a_point, b_point
        else:
            c1, c2 = b_point, a_point
        # Two extra vertices are c1 with each 0 replaced by -1.
        (
            xsv_ext0,
            ysv_ext0,
            zsv_ext0,
            wsv_ext0,
            dx_ext0,
            dy_ext0,
            dz_ext0,
            dw_ext0,
            xsv_ext1,
            ysv_ext1,
            zsv_ext1,
            wsv_ext1,
            dx_ext1,
            dy_ext1,
            dz_ext1,
            dw_ext1,
        ) = _zeros_to_minus_one4(c1, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
        # One is a permutation of (0,0,0,2) along c2's axis.
        xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2 = _zero_to_two4(
            c2, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0
        )

    # The ten vertices of the rectified simplex, then the three extra ones.
    value = _add_one_unit_vertices4(0.0, perm, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    value = _add_two_unit_vertices4(value, perm, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    value += _contribution4(
        perm, xsv_ext0, ysv_ext0, zsv_ext0, wsv_ext0, dx_ext0, dy_ext0, dz_ext0, dw_ext0
    )
    value += _contribution4(
        perm, xsv_ext1, ysv_ext1, zsv_ext1, wsv_ext1, dx_ext1, dy_ext1, dz_ext1, dw_ext1
    )
    value += _contribution4(
        perm, xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2
    )
    return value


@kernel
def _second_dispentachoron4(
    perm: Any,
    xsb: int,
    ysb: int,
    zsb: int,
    wsb: int,
    xins: float,
    yins: float,
    zins: float,
    wins: float,
    in_sum: float,
    dx0: float,
    dy0: float,
    dz0: float,
    dw0: float,
) -> float:
    """Sum of the 4D contributions in the second rectified 4-simplex (2 < in_sum < 3)."""
    # The two closest vertices, starting from the closer of each opposite pair of
    # two-unit vertices ("bigger side"); each three-unit vertex may then replace one.
    if xins + yins < zins + wins:
        a_score, a_point = xins + yins, 0x0C
    else:
        a_score, a_point = zins + wins, 0x03
    if xins + zins < yins + wins:
        b_score, b_point = xins + zins, 0x0A
    else:
        b_score, b_point = yins + wins, 0x05
    if xins + wins < yins + zins:
        score, point = xins + wins, 0x06
    else:
        score, point = yins + zins, 0x09
    candidates = _keep_two_smallest(
        a_score, a_point, True, b_score, b_point, True, score, point, True
    )
    candidates = _keep_two_smallest(*candidates, 3 - in_sum + xins, 0x0E, False)
    candidates = _keep_two_smallest(*candidates, 3 - in_sum + yins, 0x0D, False)
    candidates = _keep_two_smallest(*candidates, 3 - in_sum + zins, 0x0B, False)
    candidates = _keep_two_smallest(*candidates, 3 - in_sum + wins, 0x07, False)
    _, a_point, a_is_bigger_side, _, b_point, b_is_bigger_side = candidates

    # Where the closest two points lie decides the three extra vertices.
    if a_is_bigger_side == b_is_bigger_side:
        if a_is_bigger_side:
            # Both on the bigger side: permutations of (0,0,0,1) and (0,0,0,2) along their
            # shared axis, and of (1,1,1,-1) along the axis both omit.
            c1 = a_point & b_point
            c2 = a_point | b_point
            xsv_ext0 = xsv_ext1 = xsb
            ysv_ext0 = ysv_ext1 = ysb
            zsv_ext0 = zsv_ext1 = zsb
            wsv_ext0 = wsv_ext1 = wsb
            dx_ext0 = dx0 - SQUISH_4D
            dy_ext0 = dy0 - SQUISH_4D
            dz_ext0 = dz0 - SQUISH_4D
            dw_ext0 = dw0 - SQUISH_4D
            dx_ext1 = dx0 - 2 * SQUISH_4D
            dy_ext1 = dy0 - 2 * SQUISH_4D
            dz_ext1 = dz0 - 2 * SQUISH_4D
            dw_ext1 = dw0 - 2 * SQUISH_4D
            if (c1 & 0x01) != 0:
                xsv_ext0 += 1
                dx_ext0 -= 1
                xsv_ext1 += 2
                dx_ext1 -= 2
            elif (c1 & 0x02) != 0:
                ysv_ext0 += 1
                dy_ext0 -= 1
                ysv_ext1 += 2
                dy_ext1 -= 2
            elif (c1 & 0x04) != 0:
                zsv_ext0 += 1
                dz_ext0 -= 1
                zsv_ext1 += 2
                dz_ext1 -= 2
            else:
                wsv_ext0 += 1
                dw_ext0 -= 1
                wsv_ext1 += 2
                dw_ext1 -= 2
            xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2 = (
                _one_to_minus_one4(c2, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
            )
        else:
            # Both on the smaller side: one extra vertex is (1,1,1,1), the other two come
            # from the axes both share.
            xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2 = xsb + 1, ysb + 1, zsb + 1, wsb + 1
            dx_ext2 = dx0 - 1 - 4 * SQUISH_4D
            dy_ext2 = dy0 - 1 - 4 * SQUISH_4D
            dz_ext2 = dz0 - 1 - 4 * SQUISH_4D
            dw_ext2 = dw0 - 1 - 4 * SQUISH_4D
            c = a_point & b_point
            (
                xsv_ext0,
                ysv_ext0,
                zsv_ext0,
                wsv_ext0,
                dx_ext0,
                dy_ext0,
                dz_ext0,
                dw_ext0,
                xsv_ext1,
                ysv_ext1,
                zsv_ext1,
                wsv_ext1,
                dx_ext1,
                dy_ext1,
                dz_ext1,
                dw_ext1,
            ) = _ones_to_two4(c, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    else:
        # One on each side: c1 on the bigger side, c2 on the smaller.
        if a_is_bigger_side:
            c1, c2 = a_point, b_point
        else:
            c1, c2 = b_point, a_point
        # Two extra vertices are c1 with each 1 replaced by 2.
        (
            xsv_ext0,
            ysv_ext0,
            zsv_ext0,
            wsv_ext0,
            dx_ext0,
            dy_ext0,
            dz_ext0,
            dw_ext0,
            xsv_ext1,
            ysv_ext1,
            zsv_ext1,
            wsv_ext1,
            dx_ext1,
            dy_ext1,
            dz_ext1,
            dw_ext1,
        ) = _ones_to_two4(c1, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
        # One is a permutation of (1,1,1,-1) along the axis c2 omits.
        xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2 = (
            _one_to_minus_one4(c2, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
        )

    # The ten vertices of the rectified simplex, then the three extra ones.
    value = _add_three_unit_vertices4(0.0, perm, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    value = _add_two_unit_vertices4(value, perm, xsb, ysb, zsb, wsb, dx0, dy0, dz0, dw0)
    value += _contribution4(
        perm, xsv_ext0, ysv_ext0, zsv_ext0, wsv_ext0, dx_ext0, dy_ext0, dz_ext0, dw_ext0
    )
    value += _contribution4(
        perm, xsv_ext1, ysv_ext1, zsv_ext1, wsv_ext1, dx_ext1, dy_ext1, dz_ext1, dw_ext1
    )
    value += _contribution4(
        perm, xsv_ext2, ysv_ext2, zsv_ext2, wsv_ext2, dx_ext2, dy_ext2, dz_ext2, dw_ext2
    )
    return value


@kernel
def noise4_kernel(
    perm: Any, perm_grad_index_3d: Any, x: float, y: float, z: float, w: float
) -> float:
    """4D OpenSimplex at (x, y, z, w) with the tables of :func:`tables` (the second unused).

    The skewed hypercube holding the point splits into two pentachora and two rectified
    pentachora; the region's vertices and three extra lattice points contribute.
    """
    # Skew onto the hypercubic lattice and find the skewed hypercube holding the point.
    stretch_offset = (x + y + z + w) * STRETCH_4D
    xs = x + stretch_offset
    ys = y + stretch_offset
    zs = z + stretch_offset
    ws = w + stretch_offset
    xsb = _fast_floor(xs)
    ysb = _fast_floor(ys)
    zsb = _fast_floor(zs)
    wsb = _fast_floor(ws)
    squish_offset = (xsb + ysb + zsb + wsb) * SQUISH_4D
    dx0 = x - (xsb + squish_offset)
    dy0 = y - (ysb + squish_offset)
    dz0 = z - (zsb + squish_offset)
    dw0 = w - (wsb + squish_offset)
    xins = xs - xsb
    yins = ys - ysb
    zins = zs - zsb
    wins = ws - wsb
    in_sum = xins + yins + zins + wins

    # The region of the hypercube decides which lattice points contribute.
    if in_sum <= 1:
        value = _pentachoron_at_origin4(
            perm, xsb, ysb, zsb, wsb, xins, yins, zins, wins, in_sum, dx0, dy0, dz0, dw0
        )
    elif in_sum >= 3:
        value = _pentachoron_at_far_corner4(
            perm, xsb, ysb, zsb, wsb, xins, yins, zins, wins, in_sum, dx0, dy0, dz0, dw0
        )
    elif in_sum <= 2:
        value = _first_dispentachoron4(
            perm, xsb, ysb, zsb, wsb, xins, yins, zins, wins, in_sum, dx0, dy0, dz0, dw0
        )
    else:
        value = _second_dispentachoron4(
            perm, xsb, ysb, zsb, wsb, xins, yins, zins, wins, in_sum, dx0, dy0, dz0, dw0
        )
    return value / NORM_4D


# Array dispatch: a numba gufunc per dimension, taking the seed's tables as core-dimension
# arrays so numpy broadcasts the coordinates (a dense grid from 1-D axes costs no copies). Built
# on first use, never at import, and cached on disk by numba.
_GUFUNC_LAYOUT = {
    2: "(n),(n),(),()->()",
    3: "(n),(n),(),(),()->()",
    4: "(n),(n),(),(),(),()->()",
}
_SCALAR_KERNELS: dict[int, Any] = {2: noise2_kernel, 3: noise3_kernel, 4: noise4_kernel}
_gufunc_lock = threading.Lock()


def _gufunc_body2(perm: Any, grad_index: Any, x: float, y: float, out: Any) -> None:
    out[0] = noise2_kernel(perm, grad_index, x, y)


def _gufunc_body3(perm: Any, grad_index: Any, x: float, y: float, z: float, out: Any) -> None:
    out[0] = noise3_kernel(perm, grad_index, x, y, z)


def _gufunc_body4(
    perm: Any, grad_index: Any, x: float, y: float, z: float, w: float, out: Any
) -> None:
    out[0] = noise4_kernel(perm, grad_index, x, y, z, w)


_GUFUNC_BODIES: dict[int, Any] = {2: _gufunc_body2, 3: _gufunc_body3, 4: _gufunc_body4}


@functools.cache
def _gufunc(dimensions: int) -> np.ufunc:
    """The array evaluator for ``dimensions`` (compiled on first call, thread-safe)."""
    with _gufunc_lock:
        coordinates = ", ".join(["float64"] * dimensions)
        signature = f"void(int64[:], int64[:], {coordinates}, float64[:])"
        gufunc: np.ufunc = numba.guvectorize(
            [signature], _GUFUNC_LAYOUT[dimensions], nopython=True, cache=True
        )(_GUFUNC_BODIES[dimensions])
        return gufunc


def _evaluate(dimensions: int, seed: object, coordinates: tuple[object, ...]) -> Any:
    """Check the arguments, then run the scalar kernel or the gufunc of ``dimensions``."""
    if len(coordinates) != dimensions:
        raise InvalidArgumentType(
            f"noise{dimensions} takes a seed and {dimensions} coordinates, "
            f"got {len(coordinates)} coordinates"
        )
    perm, grad_index = tables(check_seed(seed))
    arrays, scalar = as_coordinates(coordinates)
    if scalar:
        return float(_SCALAR_KERNELS[dimensions](perm, grad_index, *(float(a) for a in arrays)))
    result: npt.NDArray[np.float64] = _gufunc(dimensions)(perm, grad_index, *arrays)
    return result


def noise2(seed: int, x: ArrayLike, y: ArrayLike) -> float | NDArray[np.float64]:
    """2D OpenSimplex (2014), equal to the Java ``new OpenSimplexNoise(seed).eval(x, y)``.

    Parameters
    ----------
    seed : int
        Signed 64-bit seed; it selects the permutation tables (see :func:`tables`).
    x, y : float or array_like of float
        Coordinates; arrays broadcast against each other.

    Returns
    -------
    float or ndarray of float64
        A Python float for all-scalar input, else an array of the broadcast shape; values in
        about [-1, 1].
    """
    result: float | NDArray[np.float64] = _evaluate(2, seed, (x, y))
    return result


def noise3(seed: int, x: ArrayLike, y: ArrayLike, z: ArrayLike) -> float | NDArray[np.float64]:
    """3D OpenSimplex (2014), equal to the Java ``new OpenSimplexNoise(seed).eval(x, y, z)``.

    Parameters
    ----------
    seed : int
        Signed 64-bit seed; it selects the permutation tables (see :func:`tables`).
    x, y, z : float or array_like of float
        Coordinates; arrays broadcast against each other, so
        ``noise3(seed, xs[None, None, :], ys[None, :, None], zs[:, None, None])`` samples a
        dense (z, y, x) grid without copies.

    Returns
    -------
    float or ndarray of float64
        A Python float for all-scalar input, else an array of the broadcast shape; values in
        about [-1, 1].
    """
    result: float | NDArray[np.float64] = _evaluate(3, seed, (x, y, z))
    return result


def noise4(
    seed: int, x: ArrayLike, y: ArrayLike, z: ArrayLike, w: ArrayLike
) -> float | NDArray[np.float64]:
    """4D OpenSimplex (2014), equal to the Java ``new OpenSimplexNoise(seed).eval(x, y, z, w)``.

    Parameters
    ----------
    seed : int
        Signed 64-bit seed; it selects the permutation tables (see :func:`tables`).
    x, y, z, w : float or array_like of float
        Coordinates; arrays broadcast against each other.

    Returns
    -------
    float or ndarray of float64
        A Python float for all-scalar input, else an array of the broadcast shape; values in
        about [-1, 1].
    """
    result: float | NDArray[np.float64] = _evaluate(4, seed, (x, y, z, w))
    return result


@_warmup.register
def _compile_all() -> None:
    """Compile (or load from numba's cache) the scalar kernels and the gufuncs."""
    for dimensions in _SCALAR_KERNELS:
        _evaluate(dimensions, 0, (0.5,) * dimensions)
        _evaluate(dimensions, 0, (np.zeros(1),) * dimensions)
