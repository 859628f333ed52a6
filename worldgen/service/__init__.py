"""The service layer: requests in, bytes and metadata out, through the chunk store.

- :mod:`worldgen.service.request`: request types, validation, keys (no I/O).
- :mod:`worldgen.service.keys`: cache keys and ETags.
- :mod:`worldgen.service.chunks`: :class:`ChunkService`, the facade (store, single flight,
  bounded worker pool, fleet lock) that the HTTP service and the tools call.
- :mod:`worldgen.service.cores`: the cores this process may use.
"""

from worldgen.service.chunks import ChunkService, ServiceCounters
from worldgen.service.cores import usable_cores
from worldgen.service.request import (
    ChunkRequest,
    ChunkResult,
    MapRequest,
    PreparedMap,
    PreparedRequest,
    prepare_chunk,
    prepare_map,
)

__all__ = [
    "ChunkRequest",
    "ChunkResult",
    "ChunkService",
    "MapRequest",
    "PreparedMap",
    "PreparedRequest",
    "ServiceCounters",
    "prepare_chunk",
    "prepare_map",
    "usable_cores",
]
