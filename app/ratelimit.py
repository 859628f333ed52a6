"""A per-client token bucket, in process: ``rate`` requests a second on average, ``burst`` at
once; a refused request learns how long until its next token (``Retry-After``).

State is one (tokens, last time) pair per client, at most ``max_clients`` of them: past that the
least recently seen client is forgotten (it comes back with a full bucket, which is what an idle
client would have anyway after ``burst / rate`` seconds). Each process keeps its own buckets, so a
server of W worker processes behind one port allows a client up to W times the rate (and a fleet
of R such servers R * W times); the bound is on what one process spends.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable

DEFAULT_MAX_CLIENTS = 100_000
"""Clients remembered at most: ~100 bytes each, ~10 MB."""


class RateLimiter:
    """Token buckets by client key; ``clock`` is monotonic seconds (tests pass a fake one)."""

    def __init__(
        self,
        rate: float,
        burst: int,
        *,
        max_clients: int = DEFAULT_MAX_CLIENTS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (rate > 0 and math.isfinite(rate)) or burst < 1 or max_clients < 1:
            raise ValueError(f"need rate > 0, burst >= 1, max_clients >= 1: {rate}, {burst}")
        self.rate = rate
        self.burst = burst
        self.max_clients = max_clients
        self._clock = clock
        self._buckets: collections.OrderedDict[str, tuple[float, float]] = collections.OrderedDict()
        self._lock = threading.Lock()

    def take(self, client: str) -> float:
        """Spend one of ``client``'s tokens and return 0.0, or return the seconds until it has
        one (nothing spent)."""
        now = self._clock()
        with self._lock:
            tokens, then = self._buckets.pop(client, (float(self.burst), now))
            tokens = min(float(self.burst), tokens + (now - then) * self.rate)
            wait = 0.0
            if tokens >= 1.0:
                tokens -= 1.0
            else:
                wait = (1.0 - tokens) / self.rate
            self._buckets[client] = (tokens, now)
            while len(self._buckets) > self.max_clients:
                self._buckets.popitem(last=False)
            return wait
