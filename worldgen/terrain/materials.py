"""The material palette: what each byte of a voxel chunk means.

Ids are stable across generator versions (a client may hard-code them); colours are the
linear-ish sRGB values the GLB writer puts into ``COLOR_0`` and the map draws with.

====  ==============  ================  ======================
 id   name            RGB               where
====  ==============  ================  ======================
  0   air             (0, 0, 0)
  1   stone           (125, 125, 125)
  2   dirt            (134, 96, 67)
  3   grass           (91, 135, 49)
  4   sand            (219, 207, 163)
  5   gravel          (136, 126, 126)
  6   snow            (240, 251, 251)
  7   water           (48, 92, 180)
  8   bedrock         (60, 60, 60)
  9   red_sand        (190, 102, 33)    desert-like badlands surface
 10   podzol          (106, 76, 38)     taiga floor
 11   mud             (70, 58, 52)      swamp floor
 12   dry_grass       (166, 158, 76)    savanna surface
 13   jungle_grass    (62, 148, 36)     jungle surface
 14   coal_ore        (52, 52, 52)      ore (issue 13)
 15   iron_ore        (176, 138, 112)   ore
 16   copper_ore      (184, 106, 72)    ore
 17   gold_ore        (232, 196, 60)    ore
 18   deepslate       (78, 78, 84)      stone below the deepslate level
 19   wood            (104, 80, 48)     broadleaf trunk
 20   leaves          (58, 110, 40)     broadleaf canopy
 21   conifer_wood    (72, 52, 32)      conifer trunk
 22   conifer_leaves  (38, 78, 52)      conifer needles
 23   palm_leaves     (96, 150, 56)     palm fronds (palms use ``wood`` trunks)
 24   cactus          (82, 128, 48)     desert plant
====  ==============  ================  ======================

Ids 0-8 are the first wave's; 9 and above came with biomes, ores and trees (issue 13) and
appear only in worlds whose config switches those features on (biome surfaces 9-13, ores
and deepslate 14-18, tree materials 19-24). A terrain voxel is solid (not air and not water)
exactly where the chunk's density is > 0.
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
RED_SAND = 9
PODZOL = 10
MUD = 11
DRY_GRASS = 12
JUNGLE_GRASS = 13
COAL_ORE = 14
IRON_ORE = 15
COPPER_ORE = 16
GOLD_ORE = 17
DEEPSLATE = 18
WOOD = 19
LEAVES = 20
CONIFER_WOOD = 21
CONIFER_LEAVES = 22
PALM_LEAVES = 23
CACTUS = 24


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
    Material(RED_SAND, "red_sand", (190, 102, 33)),
    Material(PODZOL, "podzol", (106, 76, 38)),
    Material(MUD, "mud", (70, 58, 52)),
    Material(DRY_GRASS, "dry_grass", (166, 158, 76)),
    Material(JUNGLE_GRASS, "jungle_grass", (62, 148, 36)),
    Material(COAL_ORE, "coal_ore", (52, 52, 52)),
    Material(IRON_ORE, "iron_ore", (176, 138, 112)),
    Material(COPPER_ORE, "copper_ore", (184, 106, 72)),
    Material(GOLD_ORE, "gold_ore", (232, 196, 60)),
    Material(DEEPSLATE, "deepslate", (78, 78, 84)),
    Material(WOOD, "wood", (104, 80, 48)),
    Material(LEAVES, "leaves", (58, 110, 40)),
    Material(CONIFER_WOOD, "conifer_wood", (72, 52, 32)),
    Material(CONIFER_LEAVES, "conifer_leaves", (38, 78, 52)),
    Material(PALM_LEAVES, "palm_leaves", (96, 150, 56)),
    Material(CACTUS, "cactus", (82, 128, 48)),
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
