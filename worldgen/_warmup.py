"""Explicit compilation of every numba kernel the service uses.

Nothing is compiled at import. Modules register a task here (registering costs nothing);
:func:`warmup` imports every module that registers and runs the tasks, so the first request a
server answers never pays for compilation. With numba's on-disk cache a warm-up after the first
only loads machine code.
"""

from __future__ import annotations

import importlib
import threading
from collections.abc import Callable

# Modules whose import registers warm-up tasks; later layers append theirs.
_MODULES = (
    "worldgen.noise.opensimplex",
    "worldgen.noise.opensimplex2f",
    "worldgen.noise.opensimplex2s",
    "worldgen.noise.fractal",
    "worldgen.mesh.marching_cubes",
    "worldgen.terrain.world",
    "worldgen.map",
)

_tasks: list[Callable[[], None]] = []
_lock = threading.Lock()


def register(task: Callable[[], None]) -> Callable[[], None]:
    """Add ``task`` (a function that compiles something by calling it) to the warm-up."""
    _tasks.append(task)
    return task


def warmup() -> None:
    """Compile (or load from numba's cache) every kernel the library registers."""
    with _lock:
        for name in _MODULES:
            importlib.import_module(name)
        for task in list(_tasks):
            task()
