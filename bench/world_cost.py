"""What a custom world costs the server, per kind of work, against ``default@2``.

Run ``.venv/bin/python -m bench.world_cost``. One thread (``NUMBA_NUM_THREADS=1`` before
numba is imported), CPU time of this thread, kernels compiled before timing. For each config,
the CPU seconds of one piece of every kind of work a request asks for (:data:`KINDS`), each
piece timed :data:`REPEATS` times (the fastest counts: the others waited for a shared core),
the median over the pieces, the least of :data:`ROUNDS` such measurements (each round after
one of ``default@2``), and its ratio to ``default@2``'s measured in the same process:

- ``chunk``: a LOD-0 chunk with its mesh and GLB: the chunk holding the top solid voxel of
  :data:`COLUMNS` random columns, and the chunk below it (overhangs and caves);
- ``tile``: one pixel of a map tile at zoom 3 (8 blocks a pixel, at least a lattice cell),
  :data:`PATCHES` patches of :data:`TILE_SIDE` squared pixels;
- ``map``: one pixel of a map at one block a pixel (zoom 6), patches of :data:`MAP_SIDE`^2;
- ``heights``: a LOD-0 height tile (N x N columns of one chunk column).

The configs measured (:func:`candidates`): each cost-relevant field of :data:`PUSHES` pushed
from ``default@2``'s value as far as the service accepts, alone; and for each kind, the
accepted config of most model units of that kind (:func:`model_worst`: greedy ascent on
``worldgen.service.cost``'s model over all pushes, so the fields it combines are the ones the
limits trade against each other). The worst accepted config of a kind is the candidate that
measures costliest for it. Beside them the variant the old limit (3D octaves only) let
through, which the model refuses.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba is imported

import copy
import dataclasses
import functools
import random
import statistics
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from worldgen import World
from worldgen.errors import InvalidConfig
from worldgen.formats import chunk as chunk_formats
from worldgen.service.cost import config_cost
from worldgen.service.worlds import parse_config
from worldgen.terrain import columns, presets, topdown
from worldgen.terrain.config import WORLD_Y_MAX, WORLD_Y_MIN, WorldConfig

SEED = 42
COLUMNS = 6
"""Random columns whose surface chunks are timed (two chunks each)."""
SPAN = 4096
"""Columns and patch centres are drawn from [-SPAN, SPAN)^2."""
PATCHES = 3
"""Map patches timed per kind of map."""
TILE_SIDE = 24
"""Pixels per side of a zoom-3 patch (a tile is 256^2 of the same pixels)."""
MAP_SIDE = 48
"""Pixels per side of a zoom-6 (one block a pixel) patch."""
HEIGHT_TILES = 4
"""Height tiles timed."""
REPEATS = 3
"""Runs of each piece of work; the fastest counts."""
ROUNDS = 5
"""Measurements of every config (and of ``default@2`` before each round)."""
KINDS = ("chunk", "tile", "map", "heights")
MODEL_KINDS = {"chunk": "chunk", "tile": "tile_pixel", "map": "map_pixel", "heights": "height_tile"}
"""The model's name (``worldgen.service.cost.WorldCost``) of each kind."""

Seconds = dict[str, float]
Json = dict[str, Any]


def _cpu(run: Callable[[], object]) -> float:
    """The least CPU seconds of ``REPEATS`` runs of ``run`` (one-off loads stay out)."""
    spent = []
    for _ in range(REPEATS):
        started = time.thread_time()
        run()
        spent.append(time.thread_time() - started)
    return min(spent)


def surface_chunks(world: World, count: int = COLUMNS) -> list[tuple[int, int, int]]:
    """The chunk holding the top solid voxel of ``count`` random columns, and the one below."""
    rng = random.Random(SEED)
    n = world.chunk_size
    xs = np.array([rng.randrange(-SPAN, SPAN) for _ in range(count)])
    zs = np.array([rng.randrange(-SPAN, SPAN) for _ in range(count)])
    tops = topdown.top_surface_at(world, xs, zs, decorated=False).height
    found = []
    low = world.config.min_y // n
    for x, z, top in zip(xs, zs, tops, strict=True):
        cy = max(int(top) // n, low + 1)
        found += [(int(x) // n, cy, int(z) // n), (int(x) // n, cy - 1, int(z) // n)]
    return found


def _encode(world: World, coords: tuple[int, int, int]) -> None:
    chunk_formats.encode_chunk(world, world.chunk(*coords), chunk_formats.FORMATS["glb"])


def chunk_seconds(world: World) -> list[float]:
    """CPU seconds of each surface chunk with its GLB (see the module docstring)."""
    return [_cpu(functools.partial(_encode, world, c)) for c in surface_chunks(world)]


def pixel_seconds(world: World, scale: int, side: int) -> list[float]:
    """CPU seconds per pixel of :data:`PATCHES` ``side`` x ``side`` map patches at ``scale``
    blocks a pixel."""
    rng = random.Random(SEED + scale)
    cell = world.config.cell_width
    spent = []
    for _ in range(PATCHES):
        x, z = rng.randrange(-SPAN, SPAN), rng.randrange(-SPAN, SPAN)
        xs = topdown.sample_blocks(x, side, scale, cell)
        zs = topdown.sample_blocks(z, side, scale, cell)
        run = functools.partial(topdown.top_surface, world, xs, zs, threads=1)
        spent.append(_cpu(run) / side**2)
    return spent


def height_tile_seconds(world: World) -> list[float]:
    """CPU seconds of each of :data:`HEIGHT_TILES` LOD-0 height tiles."""
    rng = random.Random(SEED + 1)
    n = world.chunk_size
    spent = []
    for _ in range(HEIGHT_TILES):
        cx, cz = rng.randrange(-SPAN, SPAN) // n, rng.randrange(-SPAN, SPAN) // n
        spent.append(_cpu(functools.partial(columns.height_tile, world, 0, cx, cz)))
    return spent


def measure(config: WorldConfig) -> Seconds:
    """Median CPU seconds of a piece of each of :data:`KINDS` for ``config`` (seed 42)."""
    world = World.from_config(config, SEED)
    # The world's and the encoder's one-off set-up stay out of the figures.
    _encode(world, surface_chunks(world, 1)[0])
    samples = {
        "chunk": chunk_seconds(world),
        "tile": pixel_seconds(world, 8, TILE_SIDE),
        "map": pixel_seconds(world, 1, MAP_SIDE),
        "heights": height_tile_seconds(world),
    }
    return {kind: statistics.median(values) for kind, values in samples.items()}


def reference_seconds() -> Seconds:
    """``default@2``'s :func:`measure`, the least of two (the first pays for loads)."""
    first, second = (measure(presets.get("default@2")) for _ in range(2))
    return _least(first, second)


def ratios(measured: Seconds, reference: Seconds) -> Seconds:
    """``measured / reference`` per kind."""
    return {kind: measured[kind] / reference[kind] for kind in KINDS}


# --- the accepted bounds ----------------------------------------------------------------------

Push = Callable[[Json, float], None]
"""Sets one cost-relevant field of a config's JSON to a value (t in [0, 1]: from
``default@2``'s value to the largest the validation allows)."""


def _set(path: str, low: float, high: float, *, whole: bool = False) -> Push:
    def push(data: Json, t: float) -> None:
        *parents, last = path.split(".")
        node = data
        for part in parents:
            node = node[part]
        value = low + t * (high - low)
        node[last] = round(value) if whole else value

    return push


def _amplitude(data: Json, t: float) -> None:
    data["overhangs"]["amplitude"] = {"points": [[0.0, 12.0 + t * 1788.0]]}


def _range(data: Json, t: float) -> None:
    n = data.get("chunk_size", 32)
    data["min_y"] = min(-((round(-WORLD_Y_MIN * t) // n) * n), data["min_y"])
    data["max_y"] = max((round(WORLD_Y_MAX * t) // n) * n, data["max_y"])


def _caves(data: Json, t: float) -> None:
    caves = data["caves"]
    caves["enabled"] = True
    caves["cheese"]["octaves"] = round(2 + 6 * t)
    caves["spaghetti"]["octaves"] = round(1 + 7 * t)


def _trees(data: Json, t: float) -> None:
    data["trees"] = {
        "spacing": max(2, round(8 - 6 * t)),
        "min_distance": 1,
        "max_slope": 16.0,
        "density": 1.0 + 15.0 * t,
    }


def _cells(data: Json, t: float) -> None:
    cell = 4 if t < 0.5 else 2
    data["cell_width"] = data["cell_height"] = cell


def _chunk_size(data: Json, t: float) -> None:
    size = 64 if t >= 0.5 else 32
    data["chunk_size"] = size
    for name in ("min_y", "max_y"):
        data[name] = (data[name] // size) * size


def _height_octaves(data: Json, t: float) -> None:
    for name in ("continentalness", "erosion", "ridges", "hills_noise"):
        data["height"][name]["octaves"] = max(data["height"][name]["octaves"], round(3 + 5 * t))


PUSHES: dict[str, Push] = {
    "vertical range": _range,
    "overhangs.amplitude": _amplitude,
    "overhangs.noise.octaves": _set("overhangs.noise.octaves", 2, 8, whole=True),
    "overhangs.noise.frequency": _set("overhangs.noise.frequency", 1 / 36, 1.0),
    "density_limit": _set("density_limit", 2.0, 64.0),
    "caves": _caves,
    "ores.noise.octaves": _set("ores.noise.octaves", 1, 8, whole=True),
    "trees": _trees,
    "cells": _cells,
    "chunk_size": _chunk_size,
    "height octaves": _height_octaves,
}
"""The fields that multiply work, each as a push from ``default@2``'s value (t = 0) to the
largest the validation allows (t = 1)."""
STEPS = (1.0, 0.75, 0.5, 0.35, 0.25, 0.15, 0.1, 0.05, 0.02)
"""The values of t a push is tried at, largest first."""


def accepted(data: Json) -> WorldConfig | None:
    """The config of ``data`` if the service accepts it (validation and cost), else None."""
    try:
        return parse_config(data)
    except InvalidConfig:
        return None


def pushed(data: Json, push: Push, t: float) -> Json:
    """A copy of ``data`` with ``push`` applied at ``t``."""
    result = copy.deepcopy(data)
    push(result, t)
    return result


def furthest(data: Json, push: Push) -> Json | None:
    """``data`` with ``push`` applied as far as the service accepts (bisection over t), or
    None if not even the smallest push is accepted."""
    if accepted(pushed(data, push, 1.0)) is not None:
        return pushed(data, push, 1.0)
    low, high = 0.0, 1.0
    for _ in range(12):
        middle = (low + high) / 2
        if accepted(pushed(data, push, middle)) is not None:
            low = middle
        else:
            high = middle
    return pushed(data, push, low) if low > 0.0 else None


def model_worst(base: Json, kind: str) -> Json:
    """The accepted config of most model units of ``kind`` reachable from ``base`` by pushes:
    greedy ascent, each step the push (at any of :data:`STEPS`) that adds the most units."""
    model_kind = MODEL_KINDS[kind]

    def units(data: Json) -> float:
        value: float = getattr(config_cost(WorldConfig.from_json(data)), model_kind)
        return value

    best, best_units = base, units(base)
    while True:
        step = None
        for push in PUSHES.values():
            for t in STEPS:
                data = pushed(best, push, t)
                if accepted(data) is None:
                    continue
                found = units(data)
                if found > best_units * (1 + 1e-9) and (step is None or found > step[1]):
                    step = (data, found)
                break  # the largest accepted t of this push
        if step is None:
            return best
        best, best_units = step


def candidates(singles: Iterable[str] = PUSHES) -> dict[str, Json]:
    """The configs the worst case is searched among (see the module docstring), by label:
    the pushes of ``singles`` alone, and the model's worst of each kind over all pushes."""
    base = presets.get("default@2").to_json()
    base["name"] = "worst"
    found: dict[str, Json] = {}
    for name in singles:
        data = furthest(base, PUSHES[name])
        if data is not None:
            found[name] = data
    for kind in KINDS:
        found[f"model's worst {kind}"] = model_worst(base, kind)
    return found


@dataclasses.dataclass(frozen=True)
class Worst:
    """The accepted config that measures costliest for one kind."""

    kind: str
    label: str
    config: WorldConfig
    seconds: Seconds
    ratios: Seconds


def worst_configs(
    singles: Iterable[str] = PUSHES,
    rounds: int = ROUNDS,
    log: Callable[[str], None] = lambda line: None,
) -> tuple[dict[str, Worst], Seconds]:
    """Per kind, the candidate (:func:`candidates` of ``singles``) that measures costliest
    against ``default@2``, and ``default@2``'s seconds. Every config is measured ``rounds``
    times, each round after ``default@2``'s, and every figure is the least of its
    measurements: a busy machine only ever adds time."""
    configs = {label: WorldConfig.from_json(data) for label, data in candidates(singles).items()}
    reference = reference_seconds()
    least: dict[str, Seconds] = {}
    for round_number in range(rounds):
        if round_number:
            reference = _least(reference, measure(presets.get("default@2")))
        for label, config in configs.items():
            measured = measure(config)
            least[label] = _least(least[label], measured) if label in least else measured
    worst: dict[str, Worst] = {}
    for label, seconds in least.items():
        found = ratios(seconds, reference)
        log(f"{label}: " + ", ".join(f"{kind} {found[kind]:.2f}x" for kind in KINDS))
        for kind in KINDS:
            if kind not in worst or found[kind] > worst[kind].ratios[kind]:
                worst[kind] = Worst(kind, label, configs[label], seconds, found)
    return worst, reference


def _least(a: Seconds, b: Seconds) -> Seconds:
    return {kind: min(a[kind], b[kind]) for kind in KINDS}


def old_limit_variant() -> WorldConfig:
    """``default@2`` over the whole vertical range with 8-octave overhangs at amplitude
    1,800: exactly at the old limit of 16 3D octaves per 4 x 4 x 4 blocks."""
    data = presets.get("default@2").to_json()
    data.update(name="tall", min_y=WORLD_Y_MIN, max_y=WORLD_Y_MAX)
    data["overhangs"]["noise"]["octaves"] = 8
    data["overhangs"]["amplitude"] = {"points": [[0.0, 1800.0]]}
    return WorldConfig.from_json(data)


UNITS = {"chunk": 1e3, "tile": 1e6, "map": 1e6, "heights": 1e3}
"""Each kind's figures are printed in ms (chunk, height tile) or us (a pixel)."""
UNIT_NAMES = {"chunk": "ms", "tile": "us", "map": "us", "heights": "ms"}


def main() -> None:
    import worldgen

    worldgen.warmup()
    log = functools.partial(print, "  measured", flush=True)
    worst, reference = worst_configs(log=log)
    tall = old_limit_variant()
    tall_seconds = measure(tall)
    print()
    print("| kind | default@2 median | worst accepted median | ratio | worst accepted is |")
    print("|---|---|---|---|---|")
    for kind in KINDS:
        found = worst[kind]
        scale, unit = UNITS[kind], UNIT_NAMES[kind]
        print(
            f"| {kind} | {reference[kind] * scale:.2f} {unit} | "
            f"{found.seconds[kind] * scale:.2f} {unit} | "
            f"{found.seconds[kind] / reference[kind]:.2f}x | {found.label} |"
        )
    refused = accepted(tall.to_json()) is None
    print()
    print(
        f"old-limit variant ({'refused' if refused else 'ACCEPTED'}): "
        + ", ".join(
            f"{kind} {tall_seconds[kind] * UNITS[kind]:.2f} {UNIT_NAMES[kind]} "
            f"({tall_seconds[kind] / reference[kind]:.1f}x)"
            for kind in KINDS
        )
    )
    for kind in KINDS:
        print(f"worst accepted {kind}:", worst[kind].config.canonical_json())


if __name__ == "__main__":
    main()
