"""Milliseconds per chunk (density + materials), by stage, against a naive generator's minimum.

Run ``python bench/chunk.py``. One thread (``NUMBA_NUM_THREADS=1`` is set before numba is
imported), kernels compiled before timing. For each kind of chunk:

- **surface**: at least 100 distinct ``default`` chunks (N = 32) that hold both solid and air
  voxels, found by scanning random columns (the search is not timed);
- **sky**: chunks above every possible surface, which the generator proves uniform;
- **deep**: chunks far below the surface (caves reach down to the bottom of ``default``);

the median of ``world.chunk(cx, cy, cz)`` (density and materials, with their halos) is
reported, and for surface chunks the share of each stage (columns, lattice, interpolation,
materials), timed by wrapping the stage functions (the wrappers cost about a microsecond).

The peer is the least work a naive generator does: pyfastnoiselite's OpenSimplex2S 4-octave
fBm evaluated at the same 33^3 points (its coordinate array built before the clock starts).

Targets (issue 3): a surface chunk in at most 1.5 ms on one thread, at least 3x faster than the
fBm alone; sky chunks at most 0.05 ms.

Levels of detail (issue 10): for each level k, at least ``LOD_CHUNKS`` distinct top-surface
chunks of that level (the highest chunk of a random column holding both solid and air
samples), the median of ``world.chunk(cx, cy, cz, lod=k)`` (density and materials), of that
plus ``face_density`` (what a transition mesher needs), and of the body with its
marching-cubes mesh (``Chunk.mesh``, the mesher there is today), each as a ratio to a LOD-0
surface chunk (the median above). Targets: a body at most 1.3x, with transitions at most 2x
(the issue counts meshing in both). The work per chunk is counted too: lattice columns
(four 2D fBm each) and lattice points (up to four 3D fBm each, fewer where the noise
provably cannot change the clamped value).
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported

import functools
import pathlib
import platform
import random
import statistics
import time
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
from pyfastnoiselite.pyfastnoiselite import FastNoiseLite, FractalType, NoiseType

import worldgen
from worldgen import World
from worldgen.terrain import density as density_field
from worldgen.terrain import world as world_module
from worldgen.terrain.lod import MAX_LOD

SEED = 42
SURFACE_CHUNKS = 120
LOD_CHUNKS = 40
LOD_REPEATS = 3
TARGET_LOD_BODY = 1.3
TARGET_LOD_TRANSITIONS = 2.0
UNIFORM_CHUNKS = 200
REPEATS = 7
TARGET_SURFACE_MS = 1.5
TARGET_SKY_MS = 0.05
TARGET_RATIO = 3.0
STAGES = {
    "columns": (density_field, "column_grid"),
    "lattice": (density_field, "lattice_grid"),
    "interpolation": (density_field, "interpolate"),
    "materials": (world_module, "assign_materials"),
}
SPARSE_STAGES = {
    "columns": (density_field, "sparse_column_grid"),
    "lattice": (density_field, "sparse_lattice_grid"),
    "interpolation": (density_field, "sparse_interpolate"),
    "materials": (world_module, "assign_materials"),
}


def surface_chunks(world: World, count: int) -> list[tuple[int, int, int]]:
    """``count`` distinct chunks holding both solid and air voxels."""
    rng = random.Random(7)
    found: set[tuple[int, int, int]] = set()
    while len(found) < count:
        cx, cz = rng.randrange(-200, 200), rng.randrange(-200, 200)
        for cy in range(-2, 6):
            chunk = world.chunk(cx, cy, cz)
            solid = chunk.density[:-1, :-1, :-1] > 0
            if solid.any() and not solid.all():
                found.add((cx, cy, cz))
                break
    return sorted(found)


def lod_surface_chunks(world: World, lod: int, count: int) -> list[tuple[int, int, int]]:
    """``count`` distinct top-surface chunks of level ``lod`` (or as many as the area holds)."""
    rng = random.Random(7 + lod)
    span = world.chunk_size << lod
    low, high = world.config.min_y // span, -(-world.config.max_y // span)
    reach = max(200 >> lod, 4)
    found: set[tuple[int, int, int]] = set()
    for _ in range(count * 4):
        if len(found) >= count:
            break
        cx, cz = rng.randrange(-reach, reach), rng.randrange(-reach, reach)
        for cy in range(high - 1, low - 1, -1):
            density = world.chunk(cx, cy, cz, lod=lod).density
            if (density > 0).any() and (density <= 0).any():
                found.add((cx, cy, cz))
                break
    return sorted(found)


def median_ms(
    world: World, coords: list[tuple[int, int, int]], *, lod: int = 0, work: str = "body"
) -> float:
    """Median over the chunks of the best of REPEATS runs of ``work`` on each.

    work: ``body`` (density and materials), ``faces`` (that and ``face_density``) or
    ``mesh`` (the body and its marching-cubes mesh).
    """

    def run(c: tuple[int, int, int]) -> None:
        chunk = world.chunk(*c, lod=lod)
        if work == "faces":
            _ = chunk.face_density
        elif work == "mesh":
            chunk.mesh()

    repeats = REPEATS if lod == 0 else LOD_REPEATS
    per_chunk = [min(_time(functools.partial(run, c)) for _ in range(repeats)) for c in coords]
    return statistics.median(per_chunk) * 1000.0


def lattice_work(world: World, coords: tuple[int, int, int], lod: int) -> tuple[int, int]:
    """(lattice columns, lattice points) the body of a chunk evaluates (before shortcuts)."""
    config = world.config
    s = 1 << lod
    origin = (
        coords[0] * world.chunk_size * s,
        coords[1] * world.chunk_size * s,
        coords[2] * world.chunk_size * s,
    )
    if lod == 0:
        fine_origin, (ny, nz, nx) = world._fine_extent(origin)
        axes = [
            fine_origin[a] + np.arange(count, dtype=np.int64)
            for a, count in ((0, nx), (1, ny), (2, nz))
        ]
    else:
        axes = list(world.sample_axes(origin, s))
    counts = [
        density_field.axis_cells(points, cell)[0].size
        for points, cell in zip(
            axes, (config.cell_width, config.cell_height, config.cell_width), strict=True
        )
    ]
    return counts[0] * counts[2], counts[0] * counts[1] * counts[2]


def _time(run: Callable[[], Any]) -> float:
    started = time.perf_counter()
    run()
    return time.perf_counter() - started


def stage_shares(
    world: World, coords: list[tuple[int, int, int]], *, lod: int = 0
) -> dict[str, float]:
    """Milliseconds per chunk spent in each stage (median chunk), by wrapping the stages."""
    stages = STAGES if lod == 0 else SPARSE_STAGES
    spent: dict[str, list[float]] = {name: [] for name in stages}
    originals = {name: getattr(module, attr) for name, (module, attr) in stages.items()}

    def timed(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any) -> Any:
            started = time.perf_counter()
            result = function(*args)
            spent[name][-1] += time.perf_counter() - started
            return result

        return wrapper

    try:
        for name, (module, attr) in stages.items():
            setattr(module, attr, timed(name, originals[name]))
        for c in coords:
            for name in stages:
                spent[name].append(0.0)
            world.chunk(*c, lod=lod)
    finally:
        for name, (module, attr) in stages.items():
            setattr(module, attr, originals[name])
    return {name: statistics.median(values) * 1000.0 for name, values in spent.items()}


def fastnoise_fbm_ms(origin: tuple[int, int, int]) -> float:
    """pyfastnoiselite OpenSimplex2S 4-octave fBm over the 33^3 points of one chunk."""
    generator = FastNoiseLite(SEED)
    generator.noise_type = NoiseType.NoiseType_OpenSimplex2S
    generator.fractal_type = FractalType.FractalType_FBm
    generator.fractal_octaves = 4
    generator.frequency = 1 / 64
    axis = np.arange(33, dtype=np.float32)
    y, z, x = np.meshgrid(axis + origin[1], axis + origin[2], axis + origin[0], indexing="ij")
    coords = np.ascontiguousarray(np.stack([x.ravel(), y.ravel(), z.ravel()]), dtype=np.float32)
    generator.gen_from_coords(coords)
    runs = [_time(lambda: generator.gen_from_coords(coords)) for _ in range(REPEATS * 5)]
    return statistics.median(runs) * 1000.0


def main() -> None:
    worldgen.warmup()
    world = World(SEED, "default")
    surface = surface_chunks(world, SURFACE_CHUNKS)
    top = world.config.max_y // 32 - 1
    sky = [
        (x, top - (x % 3), z)
        for x, z in zip(range(UNIFORM_CHUNKS), range(0, 3 * UNIFORM_CHUNKS, 3), strict=True)
    ]
    bottom = world.config.min_y // 32
    deep = [(x, bottom + (x % 2), -x) for x in range(100)]
    assert all(world.chunk(*c).uniform is not None for c in sky), "sky chunks must be uniform"

    surface_ms = median_ms(world, surface)
    sky_ms = median_ms(world, sky)
    deep_ms = median_ms(world, deep)
    shares = stage_shares(world, surface)
    fbm_ms = statistics.median(fastnoise_fbm_ms(c) for c in surface[:10])

    cpuinfo = pathlib.Path("/proc/cpuinfo")
    lines = cpuinfo.read_text().splitlines() if cpuinfo.exists() else []
    cpu = next(
        (line.split(":", 1)[1].strip() for line in lines if line.startswith("model name")),
        platform.processor(),
    )
    print(
        f"machine: {cpu}, {os.cpu_count()} cores; numba {numba.__version__}, numpy {np.__version__}"
    )
    print(f"one thread; median over chunks of the best of {REPEATS} runs each\n")
    print("| chunks | count | ms per chunk | vs fBm peer | target | |")
    print("|---|---:|---:|---:|---|---|")
    ratio = fbm_ms / surface_ms
    print(
        f"| surface (default, N=32) | {len(surface)} | {surface_ms:.3f} | {ratio:.2f}x faster | "
        f"<= {TARGET_SURFACE_MS} ms, >= {TARGET_RATIO}x | "
        f"{'met' if surface_ms <= TARGET_SURFACE_MS and ratio >= TARGET_RATIO else 'missed'} |"
    )
    print(
        f"| sky | {len(sky)} | {sky_ms:.4f} | | <= {TARGET_SKY_MS} ms | "
        f"{'met' if sky_ms <= TARGET_SKY_MS else 'missed'} |"
    )
    print(f"| deep underground (caves) | {len(deep)} | {deep_ms:.3f} | | | |")
    peer = "peer: pyfastnoiselite OpenSimplex2S fBm, 4 octaves, 33^3 points"
    print(f"| {peer} | 10 | {fbm_ms:.3f} | 1.00x | | |")
    total = sum(shares.values())
    print("\nsurface chunk stages (median chunk):\n")
    print("| stage | ms | share |")
    print("|---|---:|---:|")
    for name, ms in shares.items():
        print(f"| {name} | {ms:.3f} | {ms / total:.0%} |")
    print(f"| rest (bounds, allocation, Python) | {max(surface_ms - total, 0.0):.3f} | |")
    lod_table(world, surface, surface_ms)


def lod_table(world: World, surface: list[tuple[int, int, int]], surface_ms: float) -> None:
    """The level-of-detail rows: cost per level against a LOD-0 surface chunk."""
    mesh_ms = median_ms(world, surface, work="mesh")
    columns0, points0 = (
        statistics.median(w)
        for w in zip(*(lattice_work(world, c, 0) for c in surface), strict=True)
    )
    print(
        f"\nlevels of detail: top-surface chunks per level, ratios to a LOD-0 surface chunk "
        f"({surface_ms:.3f} ms body, {mesh_ms:.3f} ms with its mesh)\n"
    )
    print(
        "| lod | chunks | body ms | x | +faces ms | x | body+mesh ms | x | columns | points "
        "| targets |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
    shares = {}
    for lod in range(MAX_LOD + 1):
        coords = surface if lod == 0 else lod_surface_chunks(world, lod, LOD_CHUNKS)
        body = median_ms(world, coords, lod=lod)
        faces = median_ms(world, coords, lod=lod, work="faces") if lod else body
        meshed = median_ms(world, coords, lod=lod, work="mesh")
        columns, points = (
            statistics.median(w)
            for w in zip(*(lattice_work(world, c, lod) for c in coords), strict=True)
        )
        met = body / surface_ms <= TARGET_LOD_BODY and faces / surface_ms <= TARGET_LOD_TRANSITIONS
        print(
            f"| {lod} | {len(coords)} | {body:.3f} | {body / surface_ms:.2f} | {faces:.3f} | "
            f"{faces / surface_ms:.2f} | {meshed:.3f} | {meshed / mesh_ms:.2f} | "
            f"{columns:.0f} ({columns / columns0:.1f}x) | {points:.0f} ({points / points0:.1f}x) | "
            f"{'met' if met else 'missed'} (density: body <= {TARGET_LOD_BODY}x, "
            f"faces <= {TARGET_LOD_TRANSITIONS}x) |"
        )
        if lod:
            shares[lod] = stage_shares(world, coords, lod=lod)
    print("\nLOD body stages, ms per chunk (median chunk):\n")
    print("| lod | " + " | ".join(SPARSE_STAGES) + " |")
    print("|---:|" + "---:|" * len(SPARSE_STAGES))
    for lod, values in shares.items():
        print(f"| {lod} | " + " | ".join(f"{v:.3f}" for v in values.values()) + " |")


if __name__ == "__main__":
    main()
