"""Rivers: valleys carved into the surface height along the zero set of a 2D noise.

Why a noise valley and not a simulated drainage network: every column's height must be a pure
function of its own (x, z) (chunks, LOD samples, maps and height tiles compute it
independently and must agree bit for bit), so a river cannot be traced from a source. The
zero set of a smooth 2D field is a set of continuous curves that never end in the open (they
close or leave the region), so a channel along it is continuous by construction, and it is
the same curve in every chunk. Tying the channel to the continentalness C makes it read as a
river system: the channel's half-width ``width(C)`` grows toward the coast (low C), its bed
``bed(C)`` sinks below sea level on the way there, so the lower course holds water (the
ordinary rule: open air below sea level is water) and opens into the sea as an estuary,
while inland, where ``width(C)`` falls to 0 and ``bed(C)`` rises above sea level, the valley
narrows to a dry gully: the river's source. Water is always at sea level, so a river never
floats: its surface is the sea's, and its banks rise above it.

The carving, per column, with r the river noise and h the terrain height:

- ``distance = max(|r| - width(C), 0)`` noise units outside the channel;
- ``bank = bank + bank_slope * (h - bed)``: high land gets wider valleys (gentler walls);
- ``h' = bed + (h - bed) * smoothstep(distance / bank)`` where ``h > bed``, else ``h``;
- ``valley = 1 - smoothstep(distance / bank0)`` in [0, 1] (1 in the channel): the overhang
  amplitude is scaled by ``1 - valley`` (no overhang over the water) and the river biome is
  where the valley is high.

Every step is continuous, and the river only lowers the surface.
"""

from __future__ import annotations

import numba


@numba.njit(cache=True, nogil=True)
def smoothstep(t: float) -> float:
    """3t^2 - 2t^3 of t clamped to [0, 1]."""
    u = min(max(t, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


@numba.njit(cache=True, nogil=True)
def channel(river: float, width: float, bank: float) -> tuple[float, float]:
    """(distance outside the channel, valley in [0, 1]) of a column.

    river : the river noise r there; width : ``width(C)``; bank : ``RiverConfig.bank``, all
    in noise units.
    """
    distance = max(abs(river) - width, 0.0)
    return distance, 1.0 - smoothstep(distance / bank)


@numba.njit(cache=True, nogil=True)
def carve(height: float, bed: float, distance: float, bank: float, bank_slope: float) -> float:
    """The surface height ``height`` after a river valley ``distance`` away, bed at ``bed``."""
    if height <= bed:
        return height
    carved = bed + (height - bed) * smoothstep(distance / (bank + bank_slope * (height - bed)))
    return min(carved, height)  # bed + (height - bed) may round an ulp above height
