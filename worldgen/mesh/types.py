"""The triangle mesh that marching cubes produces and the encoders consume."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentValue

RGBA = 4  # colour channels per vertex


@dataclass(frozen=True)
class Mesh:
    """An indexed triangle mesh with per-vertex attributes.

    Parameters
    ----------
    positions : (V, 3) float32
        Vertex positions as (x, y, z) in grid units (chunk-local for chunk meshes).
    normals : (V, 3) float32
        Unit normals pointing from solid into air.
    indices : (F, 3) uint32
        Vertex indices of each triangle, counter-clockwise seen from the air side.
    materials : (V,) uint8 or None
        Material id of the solid sample each vertex belongs to, when the caller asked for it.
    colors : (V, 4) uint8 or None
        RGBA colour of each vertex (0..255, read as normalised), when the caller adds it.
    uvs : (V, 2) float32 or None
        Texture coordinates (glTF ``TEXCOORD_0``: s right, t down the image), when the mesh
        is textured.
    """

    positions: npt.NDArray[np.float32]
    normals: npt.NDArray[np.float32]
    indices: npt.NDArray[np.uint32]
    materials: npt.NDArray[np.uint8] | None = None
    colors: npt.NDArray[np.uint8] | None = None
    uvs: npt.NDArray[np.float32] | None = None

    def __post_init__(self) -> None:
        vertices = len(self.positions)
        _check(self.positions, "positions", np.float32, (vertices, 3))
        _check(self.normals, "normals", np.float32, (vertices, 3))
        _check(self.indices, "indices", np.uint32, (len(self.indices), 3))
        if self.materials is not None:
            _check(self.materials, "materials", np.uint8, (vertices,))
        if self.colors is not None:
            _check(self.colors, "colors", np.uint8, (vertices, RGBA))
        if self.uvs is not None:
            _check(self.uvs, "uvs", np.float32, (vertices, 2))

    @classmethod
    def empty(cls) -> Mesh:
        """A mesh with no vertices and no triangles (a chunk of only air or only solid)."""
        return cls(
            positions=np.zeros((0, 3), dtype=np.float32),
            normals=np.zeros((0, 3), dtype=np.float32),
            indices=np.zeros((0, 3), dtype=np.uint32),
        )

    @property
    def vertex_count(self) -> int:
        """Number of vertices, V."""
        return len(self.positions)

    @property
    def triangle_count(self) -> int:
        """Number of triangles, F."""
        return len(self.indices)

    @property
    def is_empty(self) -> bool:
        """Whether the mesh has no triangles."""
        return self.triangle_count == 0


def _check(array: np.ndarray, name: str, dtype: type, shape: tuple[int, ...]) -> None:
    """Raise ``InvalidArgumentValue`` unless ``array`` has exactly ``dtype`` and ``shape``."""
    if array.dtype != dtype or array.shape != shape:
        raise InvalidArgumentValue(
            f"Mesh.{name} must be {np.dtype(dtype).name} of shape {shape}, "
            f"got {array.dtype} of shape {array.shape}",
            parameter=name,
        )
