"""meshoptimizer's vertex and index codecs and vertex reordering, as the GLB writer uses them.

A thin layer over the ``meshopt`` package (PyPI; meshoptimizer 1.3's own C++ compiled into a
wheel, releasing the GIL). ``meshopt`` was chosen over ``meshoptimizer`` (PyPI): both wrap the
same codecs, but ``meshoptimizer`` 0.2.30a0 is an alpha source distribution of meshoptimizer
0.22 that needs a compiler, sets the vertex codec version process-wide
(``encode_vertex_version``, racy across threads) and has no filter encoders; ``meshopt``
takes the codec version per call and exposes the octahedral filter.

EXT_meshopt_compression reads vertex codec version 0 only (version 1 is KHR_meshopt_
compression's), so :func:`encode_attributes` always writes version 0.
"""

from __future__ import annotations

from collections.abc import Sequence

import meshopt
import numpy as np
import numpy.typing as npt

VERTEX_CODEC_VERSION = 0
"""The vertex codec version EXT_meshopt_compression decoders read."""
OCTAHEDRAL_BITS = 8
"""Bits per octahedral component in 4-byte rows: the most 4-byte rows hold, as int8 normals."""
_UNUSED = np.iinfo(np.uint32).max  # meshopt's remap value of a vertex no triangle uses


def reorder(
    indices: npt.NDArray[np.uint32], vertex_count: int, part_sizes: Sequence[int]
) -> tuple[npt.NDArray[np.uint32], npt.NDArray[np.int64]]:
    """Triangles in strip-friendly vertex-cache order within each part, vertices in order of
    first use: what makes the index and vertex codecs small (the strip order gives ~4 % fewer
    bytes than the plain cache order on terrain chunks, as gltfpack -cc also chooses).

    Parameters
    ----------
    indices : (F, 3) uint32
        Triangles, the parts' triangles consecutive (``part_sizes`` of them each).
    vertex_count : int
        V; every vertex must be used by a triangle.

    Returns
    -------
    (F, 3) uint32 indices into the new vertex order, and the (V,) int64 old index of each
    new vertex (``positions[order]`` are the new positions). Parts keep their place.
    """
    parts = []
    start = 0
    for size in part_sizes:
        triangles = indices[start : start + size].ravel()
        start += size
        renumbered, remap, used = meshopt.reorder_mesh(triangles, triangles=True, optsize=True)
        inverse = np.empty(used, dtype=np.uint32)  # every used vertex has one new index
        kept = remap != _UNUSED
        inverse[remap[kept]] = np.nonzero(kept)[0]
        parts.append(inverse[renumbered])
    cached = np.concatenate(parts) if parts else np.zeros(0, dtype=np.uint32)
    renumbered, remap, used = meshopt.reorder_mesh(cached, triangles=False, optsize=False)
    if used != vertex_count:
        raise ValueError(f"{vertex_count - used} vertices are used by no triangle")
    order = np.empty(vertex_count, dtype=np.int64)  # remap is a permutation here
    order[remap] = np.arange(vertex_count)
    return renumbered.reshape(-1, 3).astype(np.uint32), order


def encode_attributes(rows: npt.NDArray[np.uint8]) -> bytes:
    """(V, S) uint8 rows of one vertex attribute (S a multiple of 4) in the vertex codec."""
    return bytes(meshopt.encode_gltf_buffer(rows, "ATTRIBUTES", version=VERTEX_CODEC_VERSION))


def encode_triangles(indices: npt.NDArray[np.uint16] | npt.NDArray[np.uint32]) -> bytes:
    """A triangle list's indices (uint16 or uint32, a multiple of 3) in the index codec."""
    return bytes(meshopt.encode_gltf_buffer(indices.ravel(), "TRIANGLES"))


def octahedral_normals(normals: npt.NDArray[np.float32]) -> npt.NDArray[np.uint8]:
    """(V, 3) unit normals as (V, 4) rows of the OCTAHEDRAL filter (read as int8 x, y, z)."""
    padded = np.zeros((len(normals), 4), dtype=np.float32)
    padded[:, :3] = normals
    rows: npt.NDArray[np.uint8] = meshopt.encode_filter_oct(padded, 4, OCTAHEDRAL_BITS)
    return np.ascontiguousarray(rows, dtype=np.uint8)
