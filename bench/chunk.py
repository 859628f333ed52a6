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

SEED = 42
SURFACE_CHUNKS = 120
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


def median_ms(world: World, coords: list[tuple[int, int, int]]) -> float:
    """Median over the chunks of the best of REPEATS generations of each."""
    per_chunk = []
    for c in coords:
        best = min(_time(functools.partial(world.chunk, *c)) for _ in range(REPEATS))
        per_chunk.append(best)
    return statistics.median(per_chunk) * 1000.0


def _time(run: Callable[[], Any]) -> float:
    started = time.perf_counter()
    run()
    return time.perf_counter() - started


def stage_shares(world: World, coords: list[tuple[int, int, int]]) -> dict[str, float]:
    """Milliseconds per chunk spent in each stage (median chunk), by wrapping the stages."""
    spent: dict[str, list[float]] = {name: [] for name in STAGES}
    originals = {name: getattr(module, attr) for name, (module, attr) in STAGES.items()}

    def timed(name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def wrapper(*args: Any) -> Any:
            started = time.perf_counter()
            result = function(*args)
            spent[name][-1] += time.perf_counter() - started
            return result

        return wrapper

    try:
        for name, (module, attr) in STAGES.items():
            setattr(module, attr, timed(name, originals[name]))
        for c in coords:
            for name in STAGES:
                spent[name].append(0.0)
            world.chunk(*c)
    finally:
        for name, (module, attr) in STAGES.items():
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


if __name__ == "__main__":
    main()
