"""A circuit breaker: stop calling a failing tier for a while, then probe it.

States::

    closed  --K consecutive failures-->  open  --cool-down elapsed-->  half_open
      ^                                   ^                               |
      |                                   +-------- probe fails ----------+
      +------------------------------- probe succeeds --------------------+

While open, :meth:`CircuitBreaker.allow` says no and the caller bypasses the tier. Once the
cool-down has elapsed one call is let through as a probe; further calls are refused until it
reports, or until another cool-down has passed (so a probe that never reports, say a cancelled
request, cannot leave the breaker stuck). Each change of state is logged once on the
``worldgen.store`` logger: a warning when the circuit opens, info when it probes or closes.
"""

from __future__ import annotations

import enum
import logging
import threading
import time
from collections.abc import Callable

from worldgen.store.base import Stats

logger = logging.getLogger("worldgen.store")

DEFAULT_FAILURE_THRESHOLD = 3
"""Consecutive failures that open the circuit: one timeout can be a hiccup, three are a pattern."""
DEFAULT_COOLDOWN_SECONDS = 5.0
"""Seconds between probes of an open tier: short enough that a restarted Redis is back in use
within seconds, long enough that a dead one costs at most one timed-out request per cool-down."""


class BreakerState(enum.Enum):
    """Where a breaker is in its cycle."""

    CLOSED = "closed"
    OPEN = "open"
    HALF_OPEN = "half_open"


class CircuitBreaker:
    """Counts consecutive failures of one tier and decides whether to call it.

    Parameters
    ----------
    name : str
        The tier's name, used in log messages.
    failure_threshold : int
        Consecutive failures that open the circuit (at least 1).
    cooldown_seconds : float
        Seconds an open circuit waits before letting a probe through (positive).
    clock : callable
        Monotonic time in seconds; tests pass a fake one.
    """

    def __init__(
        self,
        name: str,
        *,
        failure_threshold: int = DEFAULT_FAILURE_THRESHOLD,
        cooldown_seconds: float = DEFAULT_COOLDOWN_SECONDS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if failure_threshold < 1:
            raise ValueError(f"failure_threshold must be at least 1, got {failure_threshold}")
        if not cooldown_seconds > 0:
            raise ValueError(f"cooldown_seconds must be positive, got {cooldown_seconds}")
        self.name = name
        self._threshold = failure_threshold
        self._cooldown = cooldown_seconds
        self._clock = clock
        self._lock = threading.Lock()
        self._state = BreakerState.CLOSED
        self._consecutive_failures = 0
        self._next_probe_at = 0.0
        self._opens = 0
        self._rejections = 0

    @property
    def state(self) -> BreakerState:
        """The current state (an open circuit whose cool-down has elapsed still reads open)."""
        return self._state

    def allow(self) -> bool:
        """Return whether the caller may call the tier now; a refusal is counted."""
        with self._lock:
            if self._state is BreakerState.CLOSED:
                return True
            now = self._clock()
            if now >= self._next_probe_at:
                self._next_probe_at = now + self._cooldown
                self._set_state(BreakerState.HALF_OPEN, "probing")
                return True
            self._rejections += 1
            return False

    def record_success(self) -> None:
        """Report a call that worked: the circuit closes and the failure count restarts."""
        with self._lock:
            self._consecutive_failures = 0
            if self._state is not BreakerState.CLOSED:
                self._set_state(BreakerState.CLOSED, "recovered")

    def record_failure(self, error: BaseException) -> None:
        """Report a failed call; the K-th consecutive one, or a failed probe, opens the circuit."""
        with self._lock:
            self._consecutive_failures += 1
            probe_failed = self._state is BreakerState.HALF_OPEN
            threshold_reached = (
                self._state is BreakerState.CLOSED and self._consecutive_failures >= self._threshold
            )
            if probe_failed or threshold_reached:
                self._next_probe_at = self._clock() + self._cooldown
                self._opens += 1
                self._set_state(
                    BreakerState.OPEN,
                    f"{self._consecutive_failures} consecutive failures, last: {error!r}; "
                    f"bypassed for {self._cooldown:g} s",
                )

    def stats(self) -> Stats:
        """Return the state, how often the circuit opened and how many calls it refused."""
        return {
            "breaker_state": self._state.value,
            "breaker_opens": self._opens,
            "breaker_rejections": self._rejections,
        }

    def _set_state(self, state: BreakerState, reason: str) -> None:
        if state is self._state:
            return
        self._state = state
        level = logging.WARNING if state is BreakerState.OPEN else logging.INFO
        logger.log(level, "store tier %s: circuit %s (%s)", self.name, state.value, reason)
