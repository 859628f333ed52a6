"""The material palette: what each byte of a voxel chunk means.

Ids are stable across generator versions (a client may hard-code them); colours are the
linear-ish sRGB values the GLB writer puts into ``COLOR_0`` and the map draws with.

====  =========  ===============
 id   name       RGB
====  =========  ===============
  0   air        (0, 0, 0)
  1   stone      (125, 125, 125)
  2   dirt       (134, 96, 67)
  3   grass      (91, 135, 49)
  4   sand       (219, 207, 163)
  5   gravel     (136, 126, 126)
  6   snow       (240, 251, 251)
  7   water      (48, 92, 180)
  8   bedrock    (60, 60, 60)
====  =========  ===============

A voxel is solid (not air and not water) exactly where the chunk's density is > 0.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import numpy.typing as npt

AIR = 0
STONE = 1
DIRT = 2
GRASS = 3
SAND = 4
GRAVEL = 5
SNOW = 6
WATER = 7
BEDROCK = 8


@dataclass(frozen=True)
class Material:
    """One palette entry: its byte value in voxel arrays, a name and an sRGB colour."""

    id: int
    name: str
    color: tuple[int, int, int]

    def to_json(self) -> dict[str, object]:
        """As JSON: ``{"id": 3, "name": "grass", "color": [91, 135, 49]}``."""
        entry = asdict(self)
        entry["color"] = list(self.color)
        return entry


PALETTE: tuple[Material, ...] = (
    Material(AIR, "air", (0, 0, 0)),
    Material(STONE, "stone", (125, 125, 125)),
    Material(DIRT, "dirt", (134, 96, 67)),
    Material(GRASS, "grass", (91, 135, 49)),
    Material(SAND, "sand", (219, 207, 163)),
    Material(GRAVEL, "gravel", (136, 126, 126)),
    Material(SNOW, "snow", (240, 251, 251)),
    Material(WATER, "water", (48, 92, 180)),
    Material(BEDROCK, "bedrock", (60, 60, 60)),
)
"""Every material, indexed by id."""

SOLID_IDS = frozenset(m.id for m in PALETTE if m.id not in (AIR, WATER))


def _color_table() -> npt.NDArray[np.uint8]:
    table = np.full((256, 3), (255, 0, 255), dtype=np.uint8)  # unused ids show as magenta
    for material in PALETTE:
        table[material.id] = material.color
    table.setflags(write=False)
    return table


COLOR_TABLE = _color_table()
"""(256, 3) uint8 sRGB colour by material id (read-only); unused ids are magenta."""


def _rgba_table() -> npt.NDArray[np.uint8]:
    table = np.full((256, 4), 255, dtype=np.uint8)  # opaque
    table[:, :3] = COLOR_TABLE
    table.setflags(write=False)
    return table


COLOR_TABLE_RGBA = _rgba_table()
"""(256, 4) uint8 opaque RGBA colour by material id (read-only), as meshes carry it."""
