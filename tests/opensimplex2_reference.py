"""KdotJPG's OpenSimplex2 Java reference for the tests: its input transforms, its domain, its data.

Written from the reference (``java/OpenSimplex2.java`` and ``java/OpenSimplex2S.java`` of the
OpenSimplex2 repository, commit 4cd120d), sharing no code or constants with ``worldgen.noise``.

Every public evaluator of the reference maps its inputs (x, y[, z[, w]]) to lattice space with a
few double operations, then calls a base function that floors (``fastFloor``) or, for
OpenSimplex2F in 3D, rounds (``fastRound``) each lattice coordinate into a Java ``int``. The
cast saturates beyond the int range, so the reference is defined only where those ints are
exact: :func:`lattice_coordinates` repeats the transforms operation for operation (numpy float64
ufuncs round like Java doubles and never fuse), :func:`defined_margin` says how far inside the
int range a point's lattice coordinates stay.

It also holds the reference's hash: the constants below and its gradient tables, which the
reference builds at class load and which ``opensimplex2_gradients.json.gz`` holds as the float
bits read from the running Java (:func:`gradient_table`).

Data (``tests/data/``): ``opensimplex2_reference.csv`` holds points within 50 of the origin,
``opensimplex2_far.csv.gz`` points far from it, up to the ends of the int range, and
``opensimplex2_beyond.csv.gz`` points beyond that range, with the values of the reference whose
``fastFloor`` and ``fastRound`` were widened to return a Java ``long`` (the port's documented
extension; see ``tests/data/README.md``). All have the columns
``family,variant,seed,x,y,z,w,value``.
"""

from __future__ import annotations

import csv
import functools
import gzip
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

DATA = Path(__file__).parent / "data"
NEAR_CSV = DATA / "opensimplex2_reference.csv"
FAR_CSV = DATA / "opensimplex2_far.csv.gz"
BEYOND_CSV = DATA / "opensimplex2_beyond.csv.gz"
GRADIENTS_JSON = DATA / "opensimplex2_gradients.json.gz"

FAMILIES = ("opensimplex2f", "opensimplex2s")
VARIANTS = (
    "noise2",
    "noise2_ImproveX",
    "noise3_ImproveXY",
    "noise3_ImproveXZ",
    "noise3_Fallback",
    "noise4_ImproveXYZ_ImproveXY",
    "noise4_ImproveXYZ_ImproveXZ",
    "noise4_ImproveXYZ",
    "noise4_ImproveXY_ImproveZW",
    "noise4_Fallback",
)

Floats = NDArray[np.float64]

# --- The reference's transform constants (Java doubles unless marked float) --------------------
ROOT2OVER2 = 0.7071067811865476
SKEW_2D = 0.366025403784439
UNSKEW_2D = -0.21132486540518713
ROOT3OVER3 = 0.577350269189626
FALLBACK_ROTATE_3D = 2.0 / 3.0
# The 4D improve-XYZ transforms write these as decimal literals in both classes.
XYZ_ORTHOGONALIZER_4D = -0.21132486540518699998
XYZ_DIAGONAL_4D = 0.28867513459481294226
XYZ_UNSKEW_4D = -0.57735026918962599998
DIAGONAL_TO_W_4D = -0.866025403784439
XYZ_CENTRE_4D = -0.16666666666666666


@dataclass(frozen=True)
class FamilyTransforms:
    """The transform constants in which the two classes differ."""

    xz_orthogonalizer_3d: float  # noise3_ImproveXZ's; OpenSimplex2S writes a shorter literal
    w_scale_4d: float  # W's share of every lattice axis in the improve-XYZ 4D transforms
    xy_zw_4d: tuple[float, float, float, float]  # s from XY, s from ZW, t from ZW, t from XY
    fallback_skew_4d: float  # noise4_Fallback's skew: a Java float, widened to double


FAMILY_TRANSFORMS = {
    "opensimplex2f": FamilyTransforms(
        xz_orthogonalizer_3d=UNSKEW_2D,
        w_scale_4d=0.2236067977499788,
        xy_zw_4d=(
            -0.178275657951399372,
            0.215623393288842828,
            -0.403949762580207112,
            -0.375199083010075342,
        ),
        fallback_skew_4d=float(np.float32(-0.138196601125011)),
    ),
    "opensimplex2s": FamilyTransforms(
        xz_orthogonalizer_3d=-0.211324865405187,
        w_scale_4d=1.118033988749894,
        xy_zw_4d=(
            -0.28522513987434876941,
            0.83897065470611435718,
            0.21939749883706435719,
            -0.48214856493302476942,
        ),
        fallback_skew_4d=float(np.float32(0.309016994374947)),
    ),
}

INT_MIN = -(2**31)
INT_MAX = 2**31 - 1

# --- The reference's hash (both classes): seed ^ (lattice coordinate * prime) per axis, times
# HASH_MULTIPLIER, its top bits folded down, then masked to a gradient-table offset.
PRIME_X = 0x5205402B9270C86F
PRIME_Y = 0x598CD327003817B5
PRIME_Z = 0x5BCC226E9FA0BACB
PRIME_W = 0x56CC5227E58F554B
HASH_MULTIPLIER = 0x53A3F72DEEC546F5
SEED_FLIP_3D = -0x52D547B2E96ED629
SEED_OFFSET_4D = 0xE83DC3E0DA7164D  # OpenSimplex2F only
# Per dimension, as the reference writes them: 2**7, 2**8, 2**9 gradients of 2, 4 (3D padded)
# and 4 floats; the shift folds the top bits of the product into the masked offset bits.
HASH_SHIFTS = {2: 64 - 7 + 1, 3: 64 - 8 + 2, 4: 64 - 9 + 2}
GRADIENT_MASKS = {2: (2**7 - 1) << 1, 3: (2**8 - 1) << 2, 4: (2**9 - 1) << 2}


def wrap64(value: int) -> int:
    """A Python int as the Java ``long`` it wraps to."""
    return (value + 2**63) % 2**64 - 2**63


def gradient_offset(hash_: int, dimensions: int) -> int:
    """The table offset of the reference's ``grad``: multiply, fold the top bits, mask."""
    hashed = wrap64(hash_ * HASH_MULTIPLIER)
    hashed ^= hashed >> HASH_SHIFTS[dimensions]  # arithmetic shift, as Java's >>
    return hashed & GRADIENT_MASKS[dimensions]


@functools.cache
def gradient_table(family: str, dimensions: int) -> NDArray[np.float32]:
    """The reference's ``GRADIENTS_<d>D`` float table of one family, as the Java holds it."""
    with gzip.open(GRADIENTS_JSON, "rt") as file:
        words = json.load(file)[family][f"GRADIENTS_{dimensions}D"]
    table = np.array([int(word, 16) for word in words], dtype=np.uint32).view(np.float32)
    table.setflags(write=False)
    return table


def dimensions_of(variant: str) -> int:
    return int(variant[len("noise")])


def lattice_coordinates(family: str, variant: str, *c: Floats) -> list[Floats]:
    """The coordinates the reference's base function floors or rounds, in its operation order.

    For 3D the order is (xr, yr, zr) and for 4D (xs, ys, zs, ws), as the base function takes them.
    """
    k = FAMILY_TRANSFORMS[family]
    if variant == "noise2":
        s = SKEW_2D * (c[0] + c[1])
        return [c[0] + s, c[1] + s]
    if variant == "noise2_ImproveX":
        xx = c[0] * ROOT2OVER2
        yy = c[1] * (ROOT2OVER2 * (1 + 2 * SKEW_2D))
        return [yy + xx, yy - xx]
    if variant == "noise3_ImproveXY":
        x, y, z = c
        xy = x + y
        s2 = xy * UNSKEW_2D
        zz = z * ROOT3OVER3
        return [x + s2 + zz, y + s2 + zz, xy * -ROOT3OVER3 + zz]
    if variant == "noise3_ImproveXZ":
        x, y, z = c
        xz = x + z
        s2 = xz * k.xz_orthogonalizer_3d
        yy = y * ROOT3OVER3
        return [x + s2 + yy, xz * -ROOT3OVER3 + yy, z + s2 + yy]
    if variant == "noise3_Fallback":
        x, y, z = c
        r = FALLBACK_ROTATE_3D * (x + y + z)
        return [r - x, r - y, r - z]
    if variant in ("noise4_ImproveXYZ_ImproveXY", "noise4_ImproveXYZ_ImproveXZ"):
        # ImproveXZ is ImproveXY with y and z exchanged, in the inputs and in the result.
        x, y, z, w = c
        if variant.endswith("XZ"):
            y, z = z, y
        xy = x + y
        s2 = xy * XYZ_ORTHOGONALIZER_4D
        zz = z * XYZ_DIAGONAL_4D
        ww = w * k.w_scale_4d
        xr, yr = x + (zz + ww + s2), y + (zz + ww + s2)
        zr = xy * XYZ_UNSKEW_4D + (zz + ww)
        wr = z * DIAGONAL_TO_W_4D + ww
        return [xr, zr, yr, wr] if variant.endswith("XZ") else [xr, yr, zr, wr]
    if variant == "noise4_ImproveXYZ":
        x, y, z, w = c
        xyz = x + y + z
        ww = w * k.w_scale_4d
        s2 = xyz * XYZ_CENTRE_4D + ww
        return [x + s2, y + s2, z + s2, -0.5 * xyz + ww]
    if variant == "noise4_ImproveXY_ImproveZW":
        x, y, z, w = c
        s_xy, s_zw, t_zw, t_xy = k.xy_zw_4d
        s2 = (x + y) * s_xy + (z + w) * s_zw
        t2 = (z + w) * t_zw + (x + y) * t_xy
        return [x + s2, y + s2, z + t2, w + t2]
    if variant == "noise4_Fallback":
        s = k.fallback_skew_4d * (c[0] + c[1] + c[2] + c[3])
        return [v + s for v in c]
    raise ValueError(variant)


def int_casts(family: str, variant: str, *c: Floats) -> list[Floats]:
    """Every double the reference casts to a Java ``int`` on its way to the lattice base.

    ``fastFloor(t)`` is exact for t in [INT_MIN, INT_MAX + 1), ``fastRound(t)`` (OpenSimplex2F
    3D) for t in (INT_MIN - 0.5, INT_MAX + 0.5); OpenSimplex2S 4D also floors ``4 t`` to pick
    its lookup-table cell, which quarters its range.
    """
    lattice = lattice_coordinates(family, variant, *c)
    if family == "opensimplex2s" and dimensions_of(variant) == 4:
        lattice += [4 * t for t in lattice]
    return lattice


def defined_margin(family: str, variant: str, *c: Floats) -> Floats:
    """Per point, the distance (in lattice units) from its int casts to the end of the int range.

    Positive where the reference is defined: every cast lands on the exact integer.
    """
    rounds = family == "opensimplex2f" and dimensions_of(variant) == 3
    low, high = (INT_MIN - 0.5, INT_MAX + 0.5) if rounds else (INT_MIN, INT_MAX + 1)
    casts = int_casts(family, variant, *c)
    return np.min([np.minimum(t - low, high - t) for t in casts], axis=0)


@functools.cache
def _rows(path: Path) -> tuple[dict[str, str], ...]:
    opener = gzip.open if path.suffix == ".gz" else open
    with opener(path, "rt", newline="") as file:
        return tuple(csv.DictReader(file))


def vectors(
    family: str, variant: str, *, far: bool, beyond: bool = False
) -> tuple[NDArray[np.int64], list[Floats], NDArray[np.float32]]:
    """Seeds, coordinate columns and float32 values of one evaluator's rows: the near set, the
    far set (``far``) or the set beyond the int range (``beyond``, widened reference)."""
    path = BEYOND_CSV if beyond else FAR_CSV if far else NEAR_CSV
    rows = [row for row in _rows(path) if row["family"] == family and row["variant"] == variant]
    seeds = np.array([int(row["seed"]) for row in rows], dtype=np.int64)
    axes = "xyzw"[: dimensions_of(variant)]
    # Inputs are Java's Double.toString, which float() reads back exactly.
    coordinates = [np.array([float(row[axis]) for row in rows]) for axis in axes]
    # Java's Float.toString identifies the float32: the nearest float32 to it is the value.
    values = np.array([np.float32(row["value"]) for row in rows], dtype=np.float32)
    return seeds, coordinates, values


# The ladder of the far set (scripts/reference_vectors.py): magnitudes every evaluator's range
# holds, each with a point on the integer lattice of the inputs and one on their half-integers.
LADDER_MAGNITUDES = (1e3, 1e5, 1e6, 2.0**24 - 1, 2.0**24, 2.0**24 + 1, -1e7, 1e8)


def ladder_missing(columns: list[Floats]) -> list[str]:
    """The ladder points that ``columns`` (one evaluator's far set) lacks, as descriptions."""
    points = np.stack(columns, axis=1)
    missing = []
    for m in LADDER_MAGNITUDES:
        for offset in (0.0, 0.5):
            if not np.any(np.all(points == m + offset, axis=1)):
                missing.append(f"every coordinate {m + offset!r}")
    return missing
