"""One measured run (:class:`Load`), its percentiles and medians, and the CPU time it cost."""

from __future__ import annotations

import asyncio
import dataclasses
import os
import statistics
from collections.abc import Coroutine, Sequence
from importlib import util
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Load:
    """One measured run.

    requests_per_s : completed requests (or chunks) per second in the window.
    p50_ms, p99_ms : latency percentiles, ms.
    bad : responses with an unexpected status (e.g. 503 overload) or X-Cache, or errors.
    client_cpu : CPU seconds of the load generator per second of the window.
    server_cpu_us : CPU microseconds of the server's process tree per request.
    """

    requests_per_s: float
    p50_ms: float
    p99_ms: float
    bad: int
    client_cpu: float
    server_cpu_us: float


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ascending ``sorted_values`` (nearest rank)."""
    if not sorted_values:
        return float("nan")
    rank = min(len(sorted_values) - 1, max(0, round(q * len(sorted_values)) - 1))
    return sorted_values[rank]


def median_load(runs: Sequence[Load]) -> Load:
    """Each field's median over ``runs`` (``bad`` is summed: any is worth seeing)."""
    return Load(
        requests_per_s=statistics.median(r.requests_per_s for r in runs),
        p50_ms=statistics.median(r.p50_ms for r in runs),
        p99_ms=statistics.median(r.p99_ms for r in runs),
        bad=sum(r.bad for r in runs),
        client_cpu=statistics.median(r.client_cpu for r in runs),
        server_cpu_us=statistics.median(r.server_cpu_us for r in runs),
    )


CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def tree_cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` and its live descendants (Linux /proc)."""
    total = 0.0
    pending = [pid]
    while pending:
        current = pending.pop()
        try:
            stat = Path(f"/proc/{current}/stat").read_text()
            # Fields after the parenthesised command name; utime and stime are the 12th, 13th.
            fields = stat.rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
            for task in Path(f"/proc/{current}/task").iterdir():
                pending.extend(int(child) for child in (task / "children").read_text().split())
        except (FileNotFoundError, ProcessLookupError):
            continue  # exited meanwhile
    return total


def run_async(coroutine: Coroutine[Any, Any, T]) -> T:
    """Run ``coroutine`` on uvloop when installed (as uvicorn does), else asyncio's loop."""
    if util.find_spec("uvloop") is not None:
        import uvloop

        with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
            return runner.run(coroutine)
    return asyncio.run(coroutine)
