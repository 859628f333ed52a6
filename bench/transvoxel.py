"""Milliseconds to mesh a LOD chunk: body alone against body + the six transition parts.

Run ``python bench/transvoxel.py``. One thread (``NUMBA_NUM_THREADS=1`` before numba is
imported), kernels compiled before timing. For each level k = 1..6, up to 12 surface chunks of
``default@1`` (seed 1234, N = 32) from a scan of columns around the origin; their density and
face density are generated before the clock starts. Reported per level (medians over chunks of
the median of 5 runs, thread CPU time):

- **body**: ``marching_cubes_with_halo`` on the chunk's samples (what a LOD-0 chunk costs);
- **lod_mesh**: :func:`worldgen.mesh.lod_mesh`, i.e. the body, its six morph-target shifts and
  the six transition parts;
- the ratio, and the triangle counts of the body and of all six transition parts;
- for context, **chunk ms** and **faces ms**: ``World.chunk(..., lod=k)`` and its
  ``face_density`` (owner: the terrain), and a row for LOD 0 (``World.chunk`` and
  ``marching_cubes_with_halo``), against which the issue's "at most 2x a LOD-0 surface chunk,
  generation and meshing" is judged.

Target (lead's brief): the transition parts for all six faces cost at most as much as the
body's meshing (ratio <= 2).
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported

import functools
import statistics
import time
from collections.abc import Callable
from typing import Any

import worldgen
from worldgen import World
from worldgen.errors import ChunkOutOfBounds
from worldgen.mesh import lod_mesh, marching_cubes_with_halo

REPEATS = 5
CHUNKS = 12
SEED = 1234
SCAN = 6  # columns scanned per axis around the origin


def median_ms(function: Callable[[], Any]) -> float:
    """Median thread CPU time of ``function`` in milliseconds, after one untimed call."""
    function()
    times = []
    for _ in range(REPEATS):
        start = time.thread_time()
        function()
        times.append(time.thread_time() - start)
    return statistics.median(times) * 1e3


def surface_chunks(world: World, level: int) -> list[Any]:
    """Up to :data:`CHUNKS` LOD-``level`` chunks holding both solid and air."""
    found = []
    for cx in range(-SCAN // 2, SCAN // 2):
        for cz in range(-SCAN // 2, SCAN // 2):
            for cy in range(-4, 4):
                try:
                    chunk = world.chunk(cx, cy, cz, lod=level)
                except ChunkOutOfBounds:
                    continue
                solid = chunk.density > 0
                if solid.any() and not solid.all():
                    if level:
                        assert chunk.face_density is not None  # generated off the clock
                    found.append(chunk)
                if len(found) == CHUNKS:
                    return found
    return found


def generation_ms(world: World, chunk: Any) -> tuple[float, float]:
    """Median ms of regenerating ``chunk`` and of computing its face density (0 at LOD 0)."""
    (cx, cy, cz), level = chunk.coords, chunk.lod
    made = median_ms(functools.partial(world.chunk, cx, cy, cz, lod=level))
    if level == 0:
        return made, 0.0
    faces = median_ms(lambda: world.chunk(cx, cy, cz, lod=level).face_density)
    return made, faces - made


def main() -> None:
    worldgen.warmup()
    world = World(SEED, "default@1")  # docs/far-terrain.md's cost table: the first-wave terrain
    print(
        "level  chunks  chunk ms  faces ms  body ms  lod_mesh ms  ratio  body tris  transition tris"
    )
    for level in range(7):
        chunks = surface_chunks(world, level)
        made = [generation_ms(world, chunk) for chunk in chunks]
        chunk_ms = statistics.median(m[0] for m in made)
        faces_ms = statistics.median(m[1] for m in made)
        body_ms, full_ms, body_tris, transition_tris = [], [], [], []
        for chunk in chunks:
            if level == 0:
                body_ms.append(
                    median_ms(
                        functools.partial(
                            marching_cubes_with_halo,
                            chunk.density_halo,
                            materials=chunk.materials_halo,
                        )
                    )
                )
                continue
            faces = chunk.face_density
            body_ms.append(
                median_ms(
                    functools.partial(
                        marching_cubes_with_halo, chunk.density_halo, materials=chunk.materials_halo
                    )
                )
            )
            full_ms.append(
                median_ms(
                    functools.partial(
                        lod_mesh, chunk.density_halo, chunk.materials_halo, faces, chunk.spacing
                    )
                )
            )
            mesh = lod_mesh(chunk.density_halo, chunk.materials_halo, faces, chunk.spacing)
            body_tris.append(mesh.body.triangle_count)
            transition_tris.append(sum(part.triangle_count for part in mesh.transitions))
        body = statistics.median(body_ms)
        head = f"{level:5d}  {len(chunks):6d}  {chunk_ms:8.2f}  {faces_ms:8.2f}  {body:7.2f}"
        if level == 0:
            print(head)
            continue
        full = statistics.median(full_ms)
        print(
            f"{head}  {full:11.2f}  {full / body:5.2f}"
            f"  {statistics.median(body_tris):9.0f}  {statistics.median(transition_tris):15.0f}"
        )


if __name__ == "__main__":
    main()
