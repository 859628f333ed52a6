"""The registry of warm-up tasks: explicit compilation of every numba kernel the library uses.

Nothing is compiled at import. A module that defines kernels registers a task here when it is
imported (registering costs nothing); :func:`worldgen.warmup` imports every such module and
calls :func:`run`, so the first request a server answers never pays for compilation. With
numba's on-disk cache a warm-up after the first only loads machine code.

This module sits at the bottom of the library and names no other module: the package's face
(``worldgen/__init__.py``) imports the modules that register.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

_tasks: list[Callable[[], None]] = []
_lock = threading.Lock()


def register(task: Callable[[], None]) -> Callable[[], None]:
    """Add ``task`` (a function that compiles something by calling it) to the warm-up."""
    _tasks.append(task)
    return task


def run() -> None:
    """Run every registered task, once per call, one caller at a time."""
    with _lock:
        for task in list(_tasks):
            task()
