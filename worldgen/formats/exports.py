"""OBJ, PLY and STL exports of one chunk or a group of chunks, through trimesh.

For people looking at chunks in Blender or MeshLab, not for the per-request path (the GLB
writer builds its bytes directly from numpy, several times faster than building a
``trimesh.Trimesh``). Positions are in world units (each chunk's mesh translated by its
origin), Y up; PLY keeps per-vertex colours, OBJ and STL carry geometry only. Meshes of
neighbouring chunks are concatenated, not welded: their seam vertices coincide exactly.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import cast

import numpy as np
import trimesh

from worldgen.errors import UnknownFormat
from worldgen.mesh import Mesh

EXPORT_FORMATS = ("obj", "ply", "stl")
"""The formats trimesh writes for us."""


def export_meshes(meshes: Iterable[tuple[Mesh, tuple[int, int, int]]], fmt: str) -> bytes:
    """The (mesh, origin) pairs as one mesh file of format ``fmt`` (``obj``, ``ply``, ``stl``)."""
    if fmt not in EXPORT_FORMATS:
        raise UnknownFormat(
            f"unknown export format {fmt!r}; exports are: {', '.join(EXPORT_FORMATS)}",
            parameter="format",
        )
    parts = [
        trimesh.Trimesh(
            vertices=mesh.positions.astype(np.float64) + np.asarray(origin, dtype=np.float64),
            faces=mesh.indices,
            vertex_normals=mesh.normals,
            vertex_colors=mesh.colors,
            process=False,
        )
        for mesh, origin in meshes
        if not mesh.is_empty
    ]
    combined = cast(
        trimesh.Trimesh, trimesh.util.concatenate(parts) if parts else trimesh.Trimesh()
    )
    data = combined.export(file_type=fmt)
    return data.encode() if isinstance(data, str) else bytes(data)
