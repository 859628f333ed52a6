"""glTF 2.0 binary (GLB) encoding of a chunk mesh, written directly from numpy arrays.

A GLB is a 12-byte header, a JSON chunk and a BIN chunk, all little-endian::

    67 6C 54 46  02 00 00 00  <total length>         "glTF", version 2, file length
    <json length>  4A 53 4F 4E  {"accessors":...}    "JSON", padded with spaces to 4 bytes
    <bin length>   42 49 4E 00  <vertex and index data>  "BIN\\0", padded with zeros

The scene has one node whose ``translation`` is the chunk origin in world units; the mesh keeps
chunk-local positions. The primitive has POSITION (with min and max), NORMAL, COLOR_0 and
``_MATERIAL`` (when the mesh has colours and materials; a mesh without them simply has no such
attribute) and indices, uint16 below 65,536 vertices and uint32 from there. Each attribute has
its own buffer view, every element starting on a 4-byte boundary as the specification requires
(so a one-byte material takes four). A mesh with no triangles gives a node with no mesh and no
BIN chunk, which is still a valid GLB (a sky chunk).

``quantize=True`` uses KHR_mesh_quantization (required): positions become uint16 counts of
:data:`POSITION_STEP` grid units, restored by the node's uniform ``scale``, and normals
normalised int8. Because the step is a power of two, quantised positions are exact multiples
of it and chunk seams stay exact.

Output is deterministic: keys are sorted, no timestamps; ``asset.generator`` names the project
and ``GENERATOR_VERSION`` only, so bytes change exactly when the generator version does.
"""

from __future__ import annotations

import json
import math
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.mesh import Mesh
from worldgen.version import GENERATOR_VERSION

GENERATOR = f"worldgen (generator {GENERATOR_VERSION})"
QUANTIZATION_EXTENSION = "KHR_mesh_quantization"

POSITION_STEP = 2.0**-9
"""Grid units per step of a quantised position: 1/512. A power of two keeps dequantised
positions exact; 1/1024 would overflow uint16 at N = 64 (64 * 1024 = 65,536), 1/512 fits
chunks up to N = 127 and is finer than anyone sees (2 mm for 1 m voxels)."""
NORMAL_SCALE = 127  # normalised int8: -127..127 maps to -1..1

GLB_MAGIC = 0x46546C67  # "glTF"
GLB_VERSION = 2
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
ALIGNMENT = 4  # chunks, buffer views and vertex elements start on 4-byte boundaries
UINT16_VERTEX_LIMIT = 65_536  # uint16 indices below this many vertices (65,535 stays unused)

# glTF enumerations
BYTE, UNSIGNED_BYTE, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5123, 5125, 5126
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
TRIANGLES = 4


def encode_glb(mesh: Mesh, origin: Sequence[float], quantize: bool = False) -> bytes:
    """Encode ``mesh`` as GLB bytes, placed at ``origin``.

    Parameters
    ----------
    mesh : Mesh
        Chunk-local positions (grid units), unit normals, optional materials and colours.
    origin : sequence of 3 real numbers
        (x, y, z) of the chunk's first sample in world units: the node's translation.
    quantize : bool
        Write KHR_mesh_quantization: uint16 positions in steps of :data:`POSITION_STEP` with
        a node scale, and normalised int8 normals.

    Returns
    -------
    bytes
        A glTF 2.0 binary file.
    """
    translation = _as_origin(origin)
    node: dict[str, Any] = {"translation": translation}
    document: dict[str, Any] = {
        "asset": {"generator": GENERATOR, "version": "2.0"},
        "nodes": [node],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
    }
    if mesh.is_empty:
        return _glb(document, b"")
    writer = _BufferWriter()
    if quantize:
        document["extensionsRequired"] = [QUANTIZATION_EXTENSION]
        document["extensionsUsed"] = [QUANTIZATION_EXTENSION]
        node["scale"] = [POSITION_STEP] * 3
        positions = _quantized_positions(mesh.positions)
        attributes = {
            "POSITION": writer.vertices(positions, UNSIGNED_SHORT, "VEC3", with_bounds=True),
            "NORMAL": writer.vertices(
                _quantized_normals(mesh.normals), BYTE, "VEC3", normalized=True
            ),
        }
    else:
        attributes = {
            "POSITION": writer.vertices(mesh.positions, FLOAT, "VEC3", with_bounds=True),
            "NORMAL": writer.vertices(mesh.normals, FLOAT, "VEC3"),
        }
    if mesh.colors is not None:
        attributes["COLOR_0"] = writer.vertices(mesh.colors, UNSIGNED_BYTE, "VEC4", normalized=True)
    if mesh.materials is not None:
        attributes["_MATERIAL"] = writer.vertices(mesh.materials[:, None], UNSIGNED_BYTE, "SCALAR")
    node["mesh"] = 0
    indices = writer.indices(mesh.indices, mesh.vertex_count)
    document["meshes"] = [
        {"primitives": [{"attributes": attributes, "indices": indices, "mode": TRIANGLES}]}
    ]
    document["accessors"] = writer.accessors
    document["bufferViews"] = writer.buffer_views
    binary = b"".join(writer.blobs)
    document["buffers"] = [{"byteLength": len(binary)}]
    return _glb(document, binary)


class _BufferWriter:
    """Collects buffer views (one per attribute) and accessors for one binary buffer."""

    def __init__(self) -> None:
        self.accessors: list[dict[str, Any]] = []
        self.buffer_views: list[dict[str, Any]] = []
        self.blobs: list[bytes] = []
        self.offset = 0

    def vertices(
        self,
        values: npt.NDArray[Any],
        component_type: int,
        kind: str,
        *,
        normalized: bool = False,
        with_bounds: bool = False,
    ) -> int:
        """Add a (V, C) vertex attribute, each element padded to 4 bytes; return its accessor."""
        count, width = values.shape
        element = values.dtype.itemsize * width
        stride = -(-element // ALIGNMENT) * ALIGNMENT
        if stride == element:
            data = np.ascontiguousarray(values).tobytes()
        else:
            padded = np.zeros((count, stride), dtype=np.uint8)
            padded[:, :element] = np.ascontiguousarray(values).view(np.uint8).reshape(count, -1)
            data = padded.tobytes()
        view: dict[str, Any] = {"byteStride": stride, "target": ARRAY_BUFFER}
        accessor: dict[str, Any] = {"componentType": component_type, "count": count, "type": kind}
        if normalized:
            accessor["normalized"] = True
        if with_bounds:
            accessor["min"] = [_json_number(v) for v in values.min(axis=0)]
            accessor["max"] = [_json_number(v) for v in values.max(axis=0)]
        return self._add(data, view, accessor)

    def indices(self, triangles: npt.NDArray[np.uint32], vertex_count: int) -> int:
        """Add the (F, 3) triangle indices, as uint16 when they fit; return their accessor."""
        small = vertex_count < UINT16_VERTEX_LIMIT
        values = triangles.astype(np.uint16) if small else triangles
        accessor = {
            "componentType": UNSIGNED_SHORT if small else UNSIGNED_INT,
            "count": triangles.size,
            "type": "SCALAR",
        }
        return self._add(values.tobytes(), {"target": ELEMENT_ARRAY_BUFFER}, accessor)

    def _add(self, data: bytes, view: dict[str, Any], accessor: dict[str, Any]) -> int:
        """Append ``data`` as a new buffer view (padded to 4 bytes) read by ``accessor``."""
        view.update(buffer=0, byteOffset=self.offset, byteLength=len(data))
        accessor["bufferView"] = len(self.buffer_views)
        padding = -len(data) % ALIGNMENT
        self.blobs.append(data + b"\0" * padding)
        self.offset += len(data) + padding
        self.buffer_views.append(view)
        self.accessors.append(accessor)
        return len(self.accessors) - 1


def _glb(document: dict[str, Any], binary: bytes) -> bytes:
    """Assemble header, JSON chunk (space-padded) and BIN chunk (zero-padded, if any)."""
    text = json.dumps(document, separators=(",", ":"), sort_keys=True).encode()
    text += b" " * (-len(text) % ALIGNMENT)
    chunks = [struct.pack("<II", len(text), CHUNK_JSON), text]
    if binary:
        binary += b"\0" * (-len(binary) % ALIGNMENT)
        chunks += [struct.pack("<II", len(binary), CHUNK_BIN), binary]
    body = b"".join(chunks)
    return struct.pack("<III", GLB_MAGIC, GLB_VERSION, 12 + len(body)) + body


def _quantized_positions(positions: npt.NDArray[np.float32]) -> npt.NDArray[np.uint16]:
    """(V, 3) uint16 positions in steps of POSITION_STEP, or raise if one does not fit."""
    steps = np.rint(positions.astype(np.float64) / POSITION_STEP)
    if steps.size and (steps.min() < 0 or steps.max() > np.iinfo(np.uint16).max):
        raise InvalidArgumentValue(
            f"quantized positions must lie in [0, {np.iinfo(np.uint16).max * POSITION_STEP}] "
            f"grid units, got [{positions.min()}, {positions.max()}]",
            parameter="mesh",
        )
    return steps.astype(np.uint16)


def _quantized_normals(normals: npt.NDArray[np.float32]) -> npt.NDArray[np.int8]:
    """(V, 3) normalised int8 normals."""
    return np.rint(normals * NORMAL_SCALE).astype(np.int8)


def _json_number(value: np.generic) -> int | float:
    """A numpy scalar as the JSON number of exactly its value."""
    return int(value) if isinstance(value, np.integer) else float(value)


def _as_origin(origin: Sequence[float]) -> list[int | float]:
    """``origin`` as three finite JSON numbers (ints stay ints), or raise."""
    values = list(origin)
    if len(values) != 3:
        raise InvalidArgumentValue(
            f"origin must have 3 coordinates (x, y, z), got {len(values)}", parameter="origin"
        )
    result: list[int | float] = []
    for value in values:
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
            raise InvalidArgumentType(
                f"origin coordinates must be real numbers, got {type(value).__name__}",
                parameter="origin",
            )
        number = int(value) if isinstance(value, int | np.integer) else float(value)
        if not math.isfinite(number):
            raise InvalidArgumentValue("origin must be finite", parameter="origin")
        result.append(number)
    return result
