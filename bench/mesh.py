"""Marching cubes and GLB encoding against skimage, PyMCubes and trimesh, side by side.

Run ``python bench/mesh.py`` (it sets ``NUMBA_NUM_THREADS=1``: one thread, as the service's
workers run). Compilation is excluded (one call first); each figure is the median of
:data:`REPEATS` runs, in CPU time of the calling thread (``time.thread_time``: every peer and
codec here runs in that thread), so other processes on a shared machine do not inflate it.
Grids: densities of ``default`` surface chunks (33^3, what the service meshes) and smooth
random fields of 33^3, 65^3 and 129^3.

A second table measures what the service actually serves for default surface chunks (dry land
and coasts, materials and water included): ``chunk.mesh()`` and the GLB layout
(:mod:`worldgen.formats.chunk_mesh`), in bytes per triangle plain, quantized and meshopt, each
also after gzip, brotli and zstd at the service's levels; ``gltfpack -cc`` (npm, from
``tests/node_modules``: ``cd tests && npm ci``) on the same geometry (the plain GLB) and the
ratio of our meshopt bytes to it; and the encode time of each variant (layout + GLB, one
thread). A shared vertex set is compared with one vertex set per material. A third table
measures bytes against CPU for every content coding level on each format, to pick the levels.
"""

from __future__ import annotations

import os

os.environ["NUMBA_NUM_THREADS"] = "1"  # before numba is imported

import functools
import math
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import mcubes
import numpy as np
import numpy.typing as npt
import skimage.measure
import trimesh

from worldgen import World
from worldgen.formats import compression, voxels
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.formats.chunk_mesh import chunk_groups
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
        start = time.thread_time()
        function()
        times.append(time.thread_time() - start)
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
COAST_CHUNKS = ((-4, -1, 0), (-6, -1, 2), (-8, -1, 0), (-4, -1, -4))
"""Surface chunks of seed 77 at the sea (y = 0 is sea level): ground, beaches and water."""
GLTFPACK = Path(__file__).resolve().parents[1] / "tests" / "node_modules" / "gltfpack" / "cli.js"
VARIANTS = {"plain": (False, "none"), "quantized": (True, "none"), "meshopt": (True, "meshopt")}
CODINGS = ("gzip", "br", "zstd")
TARGETS_SERVED = "targets: meshopt <= 4.5 B/tri, <= 1.1x gltfpack -cc, encode <= 1 ms per chunk"
LEVELS = {"gzip": (1, 6, 9), "br": (1, 4, 5, 6, 9, 11), "zstd": (1, 3, 9, 15, 19)}
"""Levels of each content coding that the level table tries."""
LEVEL_REPEATS = 3  # medians of 3 for the level table: its slow levels take tens of ms


def gltfpack_bytes(glb: bytes) -> int:
    """Size of ``gltfpack -cc`` output for ``glb`` (NaN-free: raises if gltfpack is missing)."""
    with tempfile.TemporaryDirectory() as folder:
        source, target = Path(folder) / "in.glb", Path(folder) / "out.glb"
        source.write_bytes(glb)
        subprocess.run(
            ["node", str(GLTFPACK), "-cc", "-i", str(source), "-o", str(target)],
            check=True,
            capture_output=True,
        )
        return len(target.read_bytes())


def served(world: World, coords: Sequence[tuple[int, int, int]]) -> None:
    """What a chunk request weighs and costs, per variant, against gltfpack -cc."""
    print("\nserved chunk GLBs (default, seed 77): materials and water included; B/tri")
    columns = [f"{v[:5]}{'+' + c if c else ''}" for v in VARIANTS for c in ("", *CODINGS)]
    print(
        f"{'chunk':<12}{'tris':>6}"
        + "".join(f"{c:>11}" for c in columns)
        + f"{'gltfpack':>9}{'x gp':>6}{'sep':>6}{'ms pl':>7}{'ms q':>6}{'ms mo':>6}"
    )
    totals: dict[str, float] = {}
    for c in coords:
        chunk = world.chunk(*c)
        mesh = chunk.mesh()
        groups = chunk_groups(chunk, mesh)
        triangles = sum(g.mesh.triangle_count for g in groups)
        row = {"tris": float(triangles)}
        for name, (quantize, method) in VARIANTS.items():
            body = encode_glb(groups, chunk.origin, quantize, method)
            row[name] = len(body)
            for coding in CODINGS:
                row[f"{name}+{coding}"] = len(compression.compress(body, coding, "glb"))
            row[f"ms {name}"] = median_ms(functools.partial(_encode, chunk, mesh, quantize, method))
        row["gltfpack"] = gltfpack_bytes(encode_glb(groups, chunk.origin))
        separate = chunk_groups(chunk, mesh, shared=False)
        row["separate"] = len(encode_glb(separate, chunk.origin, compression="meshopt"))
        for key, value in row.items():
            totals[key] = totals.get(key, 0.0) + value
        _served_row(",".join(map(str, c)), row)
    for key in ("ms plain", "ms quantized", "ms meshopt"):
        totals[key] /= len(coords)  # the "all" row shows mean milliseconds per chunk
    _served_row("all", totals)
    print(TARGETS_SERVED + "; sep: meshopt with one vertex set per material, B/tri")


def _encode(chunk: Any, mesh: Any, quantize: bool, method: str) -> bytes:
    """The GLB encoding step of a request: layout (parts, water, reordering) and writing."""
    return encode_glb(chunk_groups(chunk, mesh), chunk.origin, quantize, method)


def _served_row(name: str, row: dict[str, float]) -> None:
    triangles = max(row["tris"], 1.0)
    sizes = [
        row[f"{v}{'+' + c if c else ''}"] / triangles for v in VARIANTS for c in ("", *CODINGS)
    ]
    print(
        f"{name:<12}{row['tris']:>6.0f}"
        + "".join(f"{size:>11.2f}" for size in sizes)
        + f"{row['gltfpack'] / triangles:>9.2f}{row['meshopt'] / row['gltfpack']:>6.2f}"
        + f"{row['separate'] / triangles:>6.2f}"
        + f"{row['ms plain']:>7.2f}{row['ms quantized']:>6.2f}{row['ms meshopt']:>6.2f}"
    )


def levels(world: World, coords: Sequence[tuple[int, int, int]]) -> None:
    """Bytes against CPU of every coding level, per format, summed over ``coords``."""
    print("\ncontent coding levels: total KB and compress ms per chunk (median), per format")
    bodies: dict[str, list[bytes]] = {}
    for c in coords:
        chunk = world.chunk(*c)
        for name, (quantize, method) in VARIANTS.items():
            fmt = get_format("glb")
            data = encode_chunk(world, chunk, fmt, quantize=quantize, compression=method).data
            bodies.setdefault(f"glb {name}", []).append(data)
        bodies.setdefault("rle", []).append(voxels.encode_rle(chunk.materials))
        bodies.setdefault("voxels", []).append(voxels.encode_raw(chunk.materials))
    print(
        f"{'format':<15}{'raw KB':>8}  "
        + "  ".join(f"{c}-{lv}" for c in LEVELS for lv in LEVELS[c])
    )
    for name, items in bodies.items():
        cells = []
        for coding, coding_levels in LEVELS.items():
            for level in coding_levels:
                encoder = compression.LEVEL_ENCODERS[coding]
                size = sum(len(encoder(item, level)) for item in items) / 1024
                run = functools.partial(_compress_all, encoder, items, level)
                ms = statistics.median(_time_ms(run) for _ in range(LEVEL_REPEATS)) / len(items)
                cells.append(f"{size:.1f}/{ms:.2f}")
        raw = sum(map(len, items)) / 1024
        print(f"{name:<15}{raw:>8.1f}  " + "  ".join(cells))


def _compress_all(encoder: Callable[[bytes, int], bytes], items: list[bytes], level: int) -> None:
    for item in items:
        encoder(item, level)


def _time_ms(function: Callable[[], Any]) -> float:
    start = time.thread_time()
    function()
    return (time.thread_time() - start) * 1e3


if __name__ == "__main__":
    world = World(77, "default")
    chunk_grids = [
        (f"default {c[0]},{c[1]},{c[2]}", np.array(world.chunk(*c).density)) for c in SURFACE_CHUNKS
    ]
    run([*chunk_grids, *((f"waves {size}^3", smooth_field(size)) for size in SIZES)])
    served(world, (*SURFACE_CHUNKS, *COAST_CHUNKS))
    levels(world, (*SURFACE_CHUNKS, *COAST_CHUNKS))
