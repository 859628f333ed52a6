"""Marching cubes and GLB encoding against skimage, PyMCubes and trimesh, side by side.

Run ``python bench/mesh.py`` (it sets ``NUMBA_NUM_THREADS=1``: one thread, as the service's
workers run). Compilation is excluded (one call first); each figure is the median of
:data:`REPEATS` runs. Grids: densities of ``default`` surface chunks (33^3, what the service
meshes) and smooth random fields of 33^3, 65^3 and 129^3.

A second table measures what the service actually serves for those chunks: ``chunk.mesh()``
(the halo path: central-difference normals, per-vertex material and colour) and its GLB,
plain and quantized, in bytes per triangle.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported

import functools
import math
import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

import mcubes
import numpy as np
import numpy.typing as npt
import skimage.measure
import trimesh

from worldgen import World
from worldgen.formats.gltf import POSITION_STEP, encode_glb
from worldgen.mesh import marching_cubes

REPEATS = 9  # medians of 9 runs: at least the 7 the comparison needs
SIZES = (33, 65, 129)  # a default chunk's samples per axis, then 2x and 4x
WAVES = 6  # plane waves summed into the smooth test field
MAX_WAVENUMBER = 0.35  # radians per sample: features of a few samples, like terrain
SEED = 20240613
ORIGIN = (0, 0, 0)
QUANTIZED_LIMIT = np.iinfo(np.uint16).max * POSITION_STEP  # 129^3 grids exceed it (n/a)
TARGETS = "targets: >= 2.5x skimage at 33^3, GLB >= 4x trimesh, quantized <= 13 B/triangle"


def smooth_field(size: int, seed: int = SEED) -> npt.NDArray[np.float32]:
    """(size,)*3 float32: a sum of random plane waves, [y, z, x]."""
    rng = np.random.default_rng(seed)
    y, z, x = np.indices((size,) * 3, dtype=np.float64)
    value = np.zeros((size,) * 3)
    for _ in range(WAVES):
        kx, ky, kz = rng.uniform(-MAX_WAVENUMBER, MAX_WAVENUMBER, 3)
        value += np.sin(kx * x + ky * y + kz * z + rng.uniform(0, 2 * np.pi))
    return value.astype(np.float32)


def median_ms(function: Callable[[], Any]) -> float:
    """Median wall time of ``function`` in milliseconds, after one untimed call."""
    function()
    times = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return statistics.median(times) * 1e3


def measure(density: npt.NDArray[np.float32]) -> dict[str, float]:
    """Timings (ms) and sizes (bytes per triangle) for one density grid."""
    mesh = marching_cubes(density)
    triangles = max(mesh.triangle_count, 1)
    quantizable = mesh.is_empty or float(mesh.positions.max()) <= QUANTIZED_LIMIT

    def quantized_glb() -> bytes:
        return encode_glb(mesh, ORIGIN, quantize=True)

    def trimesh_glb() -> bytes:
        solid = trimesh.Trimesh(
            mesh.positions, mesh.indices, vertex_normals=mesh.normals, process=False
        )
        glb = solid.export(file_type="glb")
        assert isinstance(glb, bytes)
        return glb

    return {
        "triangles": mesh.triangle_count,
        "worldgen": median_ms(lambda: marching_cubes(density)),
        "skimage": median_ms(lambda: skimage.measure.marching_cubes(density, 0.0)),
        "mcubes": median_ms(lambda: mcubes.marching_cubes(density, 0.0)),
        "glb": median_ms(lambda: encode_glb(mesh, ORIGIN)),
        "glb quantized": median_ms(quantized_glb) if quantizable else math.nan,
        "trimesh glb": median_ms(trimesh_glb),
        "bytes/tri": len(encode_glb(mesh, ORIGIN)) / triangles,
        "bytes/tri quantized": len(quantized_glb()) / triangles if quantizable else math.nan,
    }


def run(grids: Sequence[tuple[str, npt.NDArray[np.float32]]]) -> None:
    """Print one row per grid: timings, sizes and the ratios against the peers."""
    header = (
        f"{'grid':<16}{'tris':>8}{'ours ms':>9}{'skimage':>9}{'mcubes':>8}{'x sk':>6}"
        f"{'x mc':>6}{'glb ms':>8}{'q ms':>7}{'trimesh':>9}{'x tm':>6}{'B/tri':>7}{'q B/tri':>8}"
    )
    print(header)
    for name, density in grids:
        r = measure(density)
        print(
            f"{name:<16}{r['triangles']:>8.0f}{r['worldgen']:>9.3f}{r['skimage']:>9.3f}"
            f"{r['mcubes']:>8.3f}{r['skimage'] / r['worldgen']:>6.1f}"
            f"{r['mcubes'] / r['worldgen']:>6.1f}{r['glb']:>8.3f}{r['glb quantized']:>7.3f}"
            f"{r['trimesh glb']:>9.3f}{r['trimesh glb'] / r['glb']:>6.1f}"
            f"{r['bytes/tri']:>7.2f}{r['bytes/tri quantized']:>8.2f}"
        )
    print(TARGETS)


SURFACE_CHUNKS = ((0, 0, 0), (3, 0, -2), (-5, 0, 7), (6, 0, 3), (2, -1, 4))


def served(world: World, coords: Sequence[tuple[int, int, int]]) -> None:
    """What a chunk request costs and weighs: chunk.mesh() and its GLB, with attributes."""
    print("\nserved chunk meshes (default, seed 77): materials and colours included")
    print(f"{'chunk':<16}{'tris':>8}{'mesh ms':>9}{'glb ms':>8}{'B/tri':>7}{'q B/tri':>8}")
    for c in coords:
        chunk = world.chunk(*c)
        mesh = chunk.mesh()
        triangles = max(mesh.triangle_count, 1)
        plain = len(encode_glb(mesh, chunk.origin)) / triangles
        quantized = len(encode_glb(mesh, chunk.origin, quantize=True)) / triangles
        print(
            f"{','.join(map(str, c)):<16}{mesh.triangle_count:>8}{median_ms(chunk.mesh):>9.3f}"
            f"{median_ms(functools.partial(encode_glb, mesh, chunk.origin)):>8.3f}"
            f"{plain:>7.2f}{quantized:>8.2f}"
        )


if __name__ == "__main__":
    world = World(77, "default")
    chunk_grids = [
        (f"default {c[0]},{c[1]},{c[2]}", world.chunk(*c).density) for c in SURFACE_CHUNKS
    ]
    run([*chunk_grids, *((f"waves {size}^3", smooth_field(size)) for size in SIZES)])
    served(world, SURFACE_CHUNKS)
