"""Block meshes of ``default@2`` surface chunks: time, triangles against naive faces, bytes.

Run ``.venv/bin/python -m bench.blocks`` (one thread: ``NUMBA_NUM_THREADS=1`` before numba is
imported). Chunks: the top chunk with faces of :data:`COLUMNS` random chunk columns at seed
42 (dry land, coasts, forests, sea). For each, in CPU time of this thread, the median of
:data:`REPEATS` runs after one untimed call:

- ``block mesh``: :func:`worldgen.formats.block_glb.chunk_block_mesh` (apron, AO, greedy
  merge, vertices), against a naive per-face mesher in numpy (:func:`naive_faces`: every
  exposed face a quad, no AO, no merging), the only other way to get faces from our voxels;
- triangles: the block mesh's against the naive mesh's (two a face), and a lower bound for
  any merge: the connected regions of faces alike (one plane, kind, material and AO), each
  needing at least one rectangle (:func:`region_bound`);
- bytes per triangle of the GLB (:func:`worldgen.formats.block_glb.encode`, textures
  referenced): plain, quantized, meshopt (what ``?mesh=blocks`` serves).

Targets (issue: block worlds): block mesh <= 0.5 ms a surface chunk, at least 5x fewer
triangles than naive, meshopt <= 2.5 bytes a triangle.
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")  # before numba is imported

import functools
import json
import random
import statistics
import struct
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import scipy.ndimage

from worldgen import World, warmup
from worldgen.formats import block_glb
from worldgen.formats.block_glb import chunk_block_mesh
from worldgen.mesh.blocks import BlockMesh
from worldgen.terrain import Chunk, materials

COLUMNS = 24
REPEATS = 15
SEED = 42
SOLID_FREE = (materials.AIR, materials.WATER)


def cpu_ms(work: Callable[[], object]) -> float:
    """The median CPU time of ``work`` on this thread, in ms (one untimed call first)."""
    work()
    times = []
    for _ in range(REPEATS):
        started = time.thread_time()
        work()
        times.append((time.thread_time() - started) * 1000.0)
    return statistics.median(times)


def surface_chunks(world: World) -> list[Chunk]:
    """The top chunk with a face of each of :data:`COLUMNS` random chunk columns."""
    rng = random.Random(SEED)
    span = world.chunk_size
    levels = range(-(-world.config.max_y // span) - 1, world.config.min_y // span - 1, -1)
    found: list[Chunk] = []
    while len(found) < COLUMNS:
        cx, cz = rng.randrange(-300, 300), rng.randrange(-300, 300)
        for cy in levels:
            chunk = world.chunk(cx, cy, cz)
            if chunk_block_mesh(chunk).quad_count:
                found.append(chunk)
                break
    return found


def naive_faces(halo: npt.NDArray[np.uint8]) -> int:
    """The faces of a naive mesher: each exposed face of a solid voxel, and each water face
    open to air, a quad of its own (positions built, as a mesher must)."""
    solid = ~np.isin(halo, SOLID_FREE)
    water = halo == materials.WATER
    air = halo == materials.AIR
    inner = (slice(1, -1),) * 3
    faces = 0
    for axis in range(3):
        for sign in (-1, 1):
            beyond = tuple(
                slice(1 + sign, len(halo) - 1 + sign) if a == axis else slice(1, -1)
                for a in range(3)
            )
            exposed = (solid[inner] & ~solid[beyond]) | (water[inner] & air[beyond])
            corners = np.argwhere(exposed).astype(np.float32)
            quads = np.repeat(corners[:, None, :], 4, axis=1)
            quads[:, 1:3, (axis + 1) % 3] += 1.0
            faces += len(quads)
    return faces


def region_bound(blocks: BlockMesh, n: int) -> int:
    """Connected regions of alike faces (see the module): a lower bound on the rectangles of
    any exact merge."""
    mesh = blocks.mesh
    regions = 0
    quads = [np.unique(mesh.indices[2 * q : 2 * q + 2]) for q in range(blocks.quad_count)]
    keys = []
    for vertices in quads:
        normal = mesh.normals[vertices[0]]
        axis = int(np.flatnonzero(normal)[0])
        keys.append((tuple(normal), float(mesh.positions[vertices[0], axis])))
    for plane in set(keys):
        members = [q for q in range(blocks.quad_count) if keys[q] == plane]
        axis = int(np.flatnonzero(np.array(plane[0]))[0])
        in_plane = [a for a in range(3) if a != axis]
        kinds: dict[tuple[int, int], npt.NDArray[np.bool_]] = {}
        for q in members:
            corners = mesh.positions[quads[q]][:, in_plane]
            low, high = corners.min(axis=0).astype(int), corners.max(axis=0).astype(int)
            # the corners' AO in the order of their place in the plane: (u, v) 00, 01, 10, 11
            shade = blocks.ao[quads[q]][np.lexsort((corners[:, 1], corners[:, 0]))]
            key = (int(blocks.quad_materials[q]), int(shade @ [1, 4, 16, 64]))
            grid = kinds.setdefault(key, np.zeros((n, n), np.bool_))
            grid[low[0] : high[0], low[1] : high[1]] = True
        regions += sum(scipy.ndimage.label(grid)[1] for grid in kinds.values())
    return regions


def meshopt_shares(glb: bytes) -> dict[str, int]:
    """Bytes of a meshopt GLB by what they hold: ``JSON`` (the chunk, padded), each attribute's
    compressed buffer view, ``indices`` (every part's) and the GLB's headers."""
    (json_length,) = struct.unpack_from("<I", glb, 12)
    document = json.loads(glb[20 : 20 + json_length])
    compressed = [
        view["extensions"]["EXT_meshopt_compression"]["byteLength"]
        for view in document["bufferViews"]
    ]
    primitive = document["meshes"][0]["primitives"][0]
    shares = {"JSON": json_length}
    for name, accessor in sorted(primitive["attributes"].items()):
        shares[name] = compressed[document["accessors"][accessor]["bufferView"]]
    shares["indices"] = compressed[document["accessors"][primitive["indices"]]["bufferView"]]
    shares["headers and padding"] = len(glb) - sum(shares.values())
    return shares


def main() -> None:
    warmup()
    world = World(SEED, preset="default@2")
    chunks = surface_chunks(world)
    rows = []
    shares: list[dict[str, float]] = []  # per chunk, meshopt bytes per triangle by content
    for chunk in chunks:
        blocks = chunk_block_mesh(chunk)
        sizes = {
            name: len(block_glb.encode(blocks, chunk, quantize=q, compression=c))
            for name, q, c in (
                ("plain", False, "none"),
                ("quantized", True, "none"),
                ("meshopt", True, "meshopt"),
            )
        }
        meshopt = block_glb.encode(blocks, chunk, quantize=True, compression="meshopt")
        count = blocks.mesh.triangle_count
        shares.append({name: size / count for name, size in meshopt_shares(meshopt).items()})
        halo = chunk.materials_halo
        rows.append(
            {
                "ours": cpu_ms(functools.partial(chunk_block_mesh, chunk)),
                "naive": cpu_ms(functools.partial(naive_faces, halo)),
                "faces": naive_faces(chunk.materials_halo),
                "triangles": blocks.mesh.triangle_count,
                "bound": region_bound(blocks, chunk.size),
                **{name: size / blocks.mesh.triangle_count for name, size in sizes.items()},
            }
        )

    def median(name: str) -> float:
        return statistics.median(row[name] for row in rows)

    faces = sum(row["faces"] for row in rows)
    triangles = sum(row["triangles"] for row in rows)
    bound = sum(row["bound"] for row in rows)
    print(f"{len(rows)} default@2 surface chunks at seed {SEED}, one thread, CPU medians\n")
    print("| figure | value | target |")
    print("|---|---:|---|")
    print(f"| block mesh ms (apron, AO, greedy, vertices) | {median('ours'):.3f} | <= 0.5 |")
    print(f"| naive numpy faces ms (no AO, no merge) | {median('naive'):.3f} | |")
    print(f"| ours / naive time | {median('ours') / median('naive'):.2f}x | |")
    print(f"| naive triangles / ours (all chunks) | {2 * faces / triangles:.2f}x | >= 5x |")
    print(
        f"| naive triangles / region bound (best any exact merge could do) | "
        f"{faces / bound:.2f}x | |"
    )
    print(f"| our quads / region bound | {triangles / 2 / bound:.2f}x | |")
    for name in ("plain", "quantized", "meshopt"):
        target = "<= 2.5" if name == "meshopt" else ""
        print(f"| GLB {name} bytes per triangle (median) | {median(name):.2f} | {target} |")
    print("\n| meshopt GLB: bytes per triangle in | median |")
    print("|---|---:|")
    for name in shares[0]:
        print(f"| {name} | {statistics.median(chunk[name] for chunk in shares):.2f} |")


if __name__ == "__main__":
    main()
