"""The ladder points of the far-from-origin reference vectors in ``tests/data/``, and their merge.

The reference implementations are Java (KdotJPG's OpenSimplex2 and OpenSimplex2S, commit
4cd120d; Kurt Spencer's 2014 OpenSimplex v1.1; Ken Perlin's 2002 ``ImprovedNoise``) and are not
part of this repository, nor is the small driver that calls them: see ``tests/data/README.md``
for what the driver does. This script makes the driver's input and turns its output into the
data files::

    python scripts/reference_vectors.py points opensimplex2 > os2-in.csv
    python scripts/reference_vectors.py points opensimplex2-beyond > beyond-in.csv
    python scripts/reference_vectors.py points opensimplex2014 > os2014-in.csv
    python scripts/reference_vectors.py points perlin > perlin-in.csv
    python scripts/reference_vectors.py tables > perlin-tables.csv
    # ... the driver appends a column ``value`` to each row ...
    python scripts/reference_vectors.py merge opensimplex2 os2-out.csv
    ...

``opensimplex2-beyond`` is for the OpenSimplex2 classes with their floors widened to ``long``
(points past the int range; see the data README). ``merge`` checks that the driver's rows are
the points in order, keeps the rows ``opensimplex2_far.csv.gz`` and ``opensimplex2014_far.csv.gz``
already have (in their order and spelling) and appends the new ones; the Perlin and beyond
files are written whole. Writing is deterministic: the same rows give the same bytes.

The ladder: per evaluator, for each magnitude of :data:`MAGNITUDES`, 5 points (every axis on
the integer ``M``; every axis on ``M + 1/2``; mixed signs on integers and halves; fractions that
are multiples of 1/1024; one axis far and the others near the origin, the far axis cycling),
then 6 points at the very edge of the range where the reference is exact: along the all-plus,
all-minus and alternating sign patterns, the largest integer ``t`` (and ``t - 1/2``) whose
every int cast the reference makes is still exact. Points outside that range are left out
(so OpenSimplex2S 4D, whose range is a quarter of the others', has no 1e9 points). All 6 seeds
of :data:`SEEDS` for every point.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import importlib
import io
import math
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "tests" / "data"
OPENSIMPLEX2_FAR = DATA / "opensimplex2_far.csv.gz"
OPENSIMPLEX2_BEYOND = DATA / "opensimplex2_beyond.csv.gz"
OPENSIMPLEX2014_FAR = DATA / "opensimplex2014_far.csv.gz"
PERLIN_FAR = DATA / "perlin_far.csv.gz"

# Zero, -1 (all bits set), 42, the int64 extremes (Java's Long.MAX_VALUE and MIN_VALUE) and a
# mixed bit pattern: the seeds of the existing far vectors.
SEEDS = (0, -1, 42, 2**63 - 1, -(2**63), -0x61C8864680B583EB)
# From 1e3 on, across float32's 2**24 (beyond which float32 holds no fractions), negative 1e7,
# to 1e8 and -1e9 where the reference's int range allows.
MAGNITUDES = (1e3, 1e5, 1e6, 2.0**24 - 1, 2.0**24, 2.0**24 + 1, -1e7, 1e8, -1e9)
# Beyond the int range, for OpenSimplex2 with widened floors: just past 2**31, up to 2**50.
BEYOND_MAGNITUDES: tuple[float, ...] = (2.0**31 + 1, 2.0**32, -(2.0**33) - 0.5, 1e10, 2.0**40)
BEYOND_MAGNITUDES += (-(2.0**40), 1e12, 2.0**45, -(2.0**50))
FRACTIONS = (0.1875, -0.7109375, 0.4140625, -0.953125)  # multiples of 1/1024, exact up to 2**42
NEAR = (12.25, -7.5, 3.0625, -40.875)
INT_MIN, INT_MAX = -(2**31), 2**31 - 1
PERLIN_RANDOM_POINTS = 4

Floats = NDArray[np.float64]
Domain = Callable[[Sequence[Floats]], Floats]
"""Per point, > 0 where the reference's int casts are exact."""

# The OpenSimplex2 evaluators' transforms and int casts, as the tests hold them.
sys.path.insert(0, str(ROOT / "tests"))
opensimplex2_reference: Any = importlib.import_module("opensimplex2_reference")


def ladder(
    dimensions: int, domain: Domain, magnitudes: Sequence[float] = MAGNITUDES, edge: bool = True
) -> list[tuple[float, ...]]:
    """The ladder points of one evaluator (see the module docstring), in order: the points of
    ``magnitudes`` where ``domain`` is positive, then (``edge``) those at the domain's edge."""
    points: list[tuple[float, ...]] = []
    signs = [(-1.0) ** k for k in range(dimensions)]
    for index, m in enumerate(magnitudes):
        far_axis = index % dimensions
        candidates = [
            tuple(m for _ in range(dimensions)),
            tuple(m + 0.5 for _ in range(dimensions)),
            tuple(s * m + 0.5 * (k % 2) for k, s in enumerate(signs)),
            tuple(m + f for f in FRACTIONS[:dimensions]),
            tuple(m + 0.3125 if k == far_axis else NEAR[k] for k in range(dimensions)),
        ]
        points += [p for p in candidates if _defined(domain, p)]
    if not edge:
        return points
    for pattern in ([1.0] * dimensions, [-1.0] * dimensions, signs):
        t = _edge(domain, pattern)
        points.append(tuple(c * t for c in pattern))
        points.append(tuple(c * (t - 0.5) for c in pattern))
    return points


def _defined(domain: Domain, point: Sequence[float]) -> bool:
    return bool(domain([np.array([c]) for c in point])[0] > 0)


def _edge(domain: Domain, pattern: Sequence[float]) -> float:
    """The largest integer t with ``t * pattern`` and ``(t - 1/2) * pattern`` both defined."""

    def ok(t: int) -> bool:
        return all(_defined(domain, [c * u for c in pattern]) for u in (t, t - 0.5))

    low, high = 1, 2**31
    assert ok(low)
    while ok(high):
        low, high = high, 2 * high
    while high - low > 1:
        middle = (low + high) // 2
        low, high = (middle, high) if ok(middle) else (low, middle)
    return float(low)


# --- Domains: where each reference's int casts are exact ---------------------------------------


def opensimplex2_domain(family: str, variant: str) -> Domain:
    def domain(columns: Sequence[Floats]) -> Floats:
        margin: Floats = opensimplex2_reference.defined_margin(family, variant, *columns)
        return margin

    return domain


def opensimplex2_beyond_domain(family: str, variant: str) -> Domain:
    """Beyond the reference's int range (some int cast saturates) yet where every lattice
    coordinate the widened reference floors stays below 2**52 (float64 still has a fraction)."""
    exact = opensimplex2_domain(family, variant)

    def domain(columns: Sequence[Floats]) -> Floats:
        casts = opensimplex2_reference.int_casts(family, variant, *columns)
        room: Floats = 2.0**52 - np.max(np.abs(casts), axis=0)
        return np.where(exact(columns) < 0, room, -1.0)

    return domain


# The 2014 Java's STRETCH_CONSTANT_<d>D.
STRETCH_2014 = {2: -0.211324865405187, 3: -1.0 / 6, 4: -0.138196601125011}


def opensimplex2014_domain(dimensions: int) -> Domain:
    """The 2014 Java floors ``c + (x + y + ...) * STRETCH`` into ints and adds them up (the
    squish offset): each floor and the sum must be exact ints."""

    def domain(columns: Sequence[Floats]) -> Floats:
        total = columns[0]
        for c in columns[1:]:
            total = total + c
        stretched = [c + total * STRETCH_2014[dimensions] for c in columns]
        floors = [np.floor(s) for s in stretched]
        ends = [np.minimum(f - INT_MIN + 1, INT_MAX - f + 1) for f in floors]
        floor_sum = sum(floors[1:], floors[0])
        ends.append(np.minimum(floor_sum - INT_MIN + 1, INT_MAX - floor_sum + 1))
        result: Floats = np.min(ends, axis=0)
        return result

    return domain


def perlin_domain(columns: Sequence[Floats]) -> Floats:
    """``(int)Math.floor(c)`` is exact for c in [-2**31, 2**31)."""
    floors = [np.floor(c) for c in columns]
    result: Floats = np.min([np.minimum(f - INT_MIN + 1, INT_MAX - f + 1) for f in floors], axis=0)
    return result


# --- Perlin tables: seed 0 the reference's own, others the documented shuffle -------------------


PUBLISHED_PERMUTATION = (
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30,
    69, 142, 8, 99, 37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94,
    252, 219, 203, 117, 35, 11, 32, 57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171,
    168, 68, 175, 74, 165, 71, 134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122, 60,
    211, 133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244, 102, 143, 54, 65, 25, 63, 161, 1,
    216, 80, 73, 209, 76, 132, 187, 208, 89, 18, 169, 200, 196, 135, 130, 116, 188, 159, 86,
    164, 100, 109, 198, 173, 186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126,
    255, 82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213,
    119, 248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43, 172, 9, 129, 22, 39, 253,
    19, 98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104, 218, 246, 97, 228, 251, 34, 242,
    193, 238, 210, 144, 12, 191, 179, 162, 241, 81, 51, 145, 235, 249, 14, 239, 107, 49, 192,
    214, 31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254, 138,
    236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180,
)  # fmt: skip


def perlin_table(seed: int) -> list[int]:
    """The 256 entries of a seed's permutation, from worldgen.noise._lattice's docstring."""
    table = list(PUBLISHED_PERMUTATION)
    if seed == 0:
        return table
    mask = 2**64 - 1
    state = seed % 2**64
    for i in range(255, 0, -1):
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        z ^= z >> 31
        j = z % (i + 1)
        table[i], table[j] = table[j], table[i]
    return table


# --- Rows ----------------------------------------------------------------------------------------


def _coordinates(point: Sequence[float]) -> list[str]:
    return [repr(float(c)) for c in point] + [""] * (4 - len(point))


def opensimplex2_rows() -> Iterator[list[str]]:
    for family in opensimplex2_reference.FAMILIES:
        for variant in opensimplex2_reference.VARIANTS:
            dimensions = opensimplex2_reference.dimensions_of(variant)
            for point in ladder(dimensions, opensimplex2_domain(family, variant)):
                for seed in SEEDS:
                    yield [family, variant, str(seed), *_coordinates(point)]


def opensimplex2_beyond_rows() -> Iterator[list[str]]:
    """Points beyond the reference's int range, for the reference with its floors widened."""
    for family in opensimplex2_reference.FAMILIES:
        for variant in opensimplex2_reference.VARIANTS:
            dimensions = opensimplex2_reference.dimensions_of(variant)
            domain = opensimplex2_beyond_domain(family, variant)
            for point in ladder(dimensions, domain, BEYOND_MAGNITUDES, edge=False):
                for seed in SEEDS:
                    yield [family, variant, str(seed), *_coordinates(point)]


def opensimplex2014_rows() -> Iterator[list[str]]:
    for dimensions in (2, 3, 4):
        for point in ladder(dimensions, opensimplex2014_domain(dimensions)):
            for seed in SEEDS:
                yield [str(dimensions), str(seed), *_coordinates(point)]


def perlin_rows() -> Iterator[list[str]]:
    """2D (the reference's noise(x, y, 0)) and 3D; the Perlin domain is per axis, so the edge
    points are the int range's own ends: 2**31 - 1 and -2**31 (and the halves inside).

    Improved Perlin noise is 0 at every lattice point and often at cell centres, so the ladder
    alone says little here: per magnitude :data:`PERLIN_RANDOM_POINTS` more points have random
    signs, magnitudes between |M| / 2 and |M| per axis and fractions on a 1/4096 grid.
    """
    rng = np.random.default_rng(2002)
    for dimensions in (2, 3):
        points = ladder(dimensions, perlin_domain)
        # The largest double below 2**31 (its floor is INT_MAX) on every axis.
        points.append(tuple(math.nextafter(2.0**31, 0.0) for _ in range(dimensions)))
        for m in MAGNITUDES:
            size = (PERLIN_RANDOM_POINTS, dimensions)
            scaled = rng.choice([-1.0, 1.0], size=size) * rng.uniform(0.5, 1.0, size=size) * m
            points += [tuple(float(c) for c in p) for p in np.round(scaled * 4096) / 4096]
        for seed in SEEDS:
            for point in points:
                yield [str(dimensions), str(seed), *_coordinates(point)[:3]]


HEADERS = {
    "opensimplex2": ["family", "variant", "seed", "x", "y", "z", "w"],
    "opensimplex2-beyond": ["family", "variant", "seed", "x", "y", "z", "w"],
    "opensimplex2014": ["dimensions", "seed", "x", "y", "z", "w"],
    "perlin": ["dimensions", "seed", "x", "y", "z"],
}
ROWS = {
    "opensimplex2": opensimplex2_rows,
    "opensimplex2-beyond": opensimplex2_beyond_rows,
    "opensimplex2014": opensimplex2014_rows,
    "perlin": perlin_rows,
}
FILES = {
    "opensimplex2": OPENSIMPLEX2_FAR,
    "opensimplex2-beyond": OPENSIMPLEX2_BEYOND,
    "opensimplex2014": OPENSIMPLEX2014_FAR,
    "perlin": PERLIN_FAR,
}


def write_points(family: str, out: io.TextIOBase | Any) -> None:
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(HEADERS[family])
    writer.writerows(ROWS[family]())


def write_tables(out: io.TextIOBase | Any) -> None:
    """``seed,p0,...,p255``: the tables the Perlin driver writes into ImprovedNoise.p."""
    writer = csv.writer(out, lineterminator="\n")
    for seed in SEEDS:
        writer.writerow([seed, *perlin_table(seed)])


def merge(family: str, values: Path) -> int:
    """Append the driver's output rows (the points of ``points`` and their values) to the data
    file; returns the number of rows added."""
    with values.open(newline="") as file:
        computed = list(csv.reader(file))
    expected = [HEADERS[family], *ROWS[family]()]
    if [row[: len(expected[0])] for row in computed] != expected:
        raise SystemExit(f"{values}: not the rows of `points {family}`")
    new = [row[: len(expected[0]) + 1] for row in computed[1:]]
    if family not in ("opensimplex2", "opensimplex2-beyond"):
        # Java doubles as Python's shortest repr (Java 17's Double.toString writes 1.0E-4 and
        # is not always the shortest); OpenSimplex2's floats stay Float.toString, as before.
        new = [[*row[:-1], repr(float(row[-1]))] for row in new]
    path = FILES[family]
    old: list[list[str]] = []
    if family in ("opensimplex2", "opensimplex2014") and path.exists():
        with gzip.open(path, "rt", newline="") as file:
            old = list(csv.reader(file))
    header = old[0] if old else [*HEADERS[family], "value"]
    kept = old[1:]
    seen = {tuple(row[:-1]) for row in kept}
    added = [row for row in new if tuple(row[:-1]) not in seen]
    text = io.StringIO()
    csv.writer(text, lineterminator="\n").writerows([header, *kept, *added])
    # mtime 0: the same rows give the same bytes.
    with path.open("wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0) as file:
        file.write(text.getvalue().encode())
    return len(added)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    commands = parser.add_subparsers(dest="command", required=True)
    points = commands.add_parser("points", help="the driver's input rows, to stdout")
    points.add_argument("family", choices=sorted(ROWS))
    commands.add_parser("tables", help="the Perlin seeds' permutation tables, to stdout")
    merging = commands.add_parser("merge", help="write the driver's output into tests/data")
    merging.add_argument("family", choices=sorted(ROWS))
    merging.add_argument("values", type=Path)
    args = parser.parse_args(argv)
    if args.command == "points":
        write_points(args.family, sys.stdout)
    elif args.command == "tables":
        write_tables(sys.stdout)
    else:
        print(f"{FILES[args.family].name}: {merge(args.family, args.values)} new rows")


if __name__ == "__main__":
    main()
