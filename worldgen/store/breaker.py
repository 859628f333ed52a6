"""A circuit breaker: stop calling a failing tier for a while, then probe it.

States::

    closed  --K consecutive failures-->  open  --cool-down elapsed-->  half_open
      ^                                   ^                               |
      |                                   +-------- probe fails ----------+
      +------------------------------- probe succeeds --------------------+

Every call asks :meth:`CircuitBreaker.allow` for a :class:`Permit` and reports its outcome
with it. While open, ``allow`` says no (None) and the caller bypasses the tier. Once the
cool-down has elapsed one call is let through as a probe; further calls are refused until it
reports, or until another cool-down has passed (so a probe that never reports, say a cancelled
request, cannot leave the breaker stuck: the next probe replaces it).

Only the current probe moves the breaker out of open or half-open. Each change of state starts
a new epoch, and a report counts only if its permit belongs to the current epoch: a call
admitted before the circuit opened that succeeds after it (a slow reply from a server that has
since stalled) cannot close it, and one that fails after recovery does not count against the
tier's new, closed epoch. One breaker watches one kind of operation (the tiered store gives
each tier one for reads and one for writes), so its failures are of that kind alone.

Each change of state is logged once on the ``worldgen.store`` logger: a warning when the
circuit opens, info when it probes or closes.
"""

from __future__ import annotations

import dataclasses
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


@dataclasses.dataclass(frozen=True, slots=True)
class Permit:
    """Leave to make one call, from :meth:`CircuitBreaker.allow`; hand it back with the outcome.

    ``epoch`` is the breaker's epoch when the call was admitted; ``probe`` says whether the call
    is the probe of an open circuit.
    """

    epoch: int
    probe: bool


class CircuitBreaker:
    """Counts consecutive failures of one kind of call to one tier and decides whether to call.

    Parameters
    ----------
    name : str
        The tier's name (and kind of call), used in log messages.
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
        self._epoch = 0
        self._consecutive_failures = 0
        self._next_probe_at = 0.0
        self._opens = 0
        self._rejections = 0
        self._failures = 0

    @property
    def state(self) -> BreakerState:
        """The current state (an open circuit whose cool-down has elapsed still reads open)."""
        return self._state

    def allow(self) -> Permit | None:
        """A permit to call the tier now, or None (counted) while the circuit is open."""
        with self._lock:
            if self._state is BreakerState.CLOSED:
                return Permit(self._epoch, probe=False)
            now = self._clock()
            if now >= self._next_probe_at:
                self._next_probe_at = now + self._cooldown
                self._epoch += 1  # a probe that never reported is replaced by this one
                self._set_state(BreakerState.HALF_OPEN, "probing")
                return Permit(self._epoch, probe=True)
            self._rejections += 1
            return None

    def record_success(self, permit: Permit) -> None:
        """Report a call that worked: its probe closes the circuit; in the closed state the
        failure count restarts; a call of an earlier epoch changes nothing."""
        with self._lock:
            if permit.epoch != self._epoch:
                return
            self._consecutive_failures = 0
            if self._state is BreakerState.HALF_OPEN and permit.probe:
                self._epoch += 1
                self._set_state(BreakerState.CLOSED, "recovered")

    def record_failure(self, error: BaseException, permit: Permit) -> None:
        """Report a failed call; the K-th consecutive one, or a failed probe, opens the circuit.

        Every failure is counted in ``breaker_failures``; one of an earlier epoch (admitted
        before the last change of state) changes nothing else.
        """
        with self._lock:
            self._failures += 1
            if permit.epoch != self._epoch:
                return
            self._consecutive_failures += 1
            probe_failed = self._state is BreakerState.HALF_OPEN and permit.probe
            threshold_reached = (
                self._state is BreakerState.CLOSED and self._consecutive_failures >= self._threshold
            )
            if probe_failed or threshold_reached:
                self._next_probe_at = self._clock() + self._cooldown
                self._epoch += 1
                self._opens += 1
                self._set_state(
                    BreakerState.OPEN,
                    f"{self._consecutive_failures} consecutive failures, last: {error!r}; "
                    f"bypassed for {self._cooldown:g} s",
                )

    def stats(self) -> Stats:
        """The state, how often the circuit opened, how many calls it refused and how many
        admitted calls failed."""
        return {
            "breaker_state": self._state.value,
            "breaker_opens": self._opens,
            "breaker_rejections": self._rejections,
            "breaker_failures": self._failures,
        }

    def _set_state(self, state: BreakerState, reason: str) -> None:
        if state is self._state:
            return
        self._state = state
        level = logging.WARNING if state is BreakerState.OPEN else logging.INFO
        logger.log(level, "store tier %s: circuit %s (%s)", self.name, state.value, reason)
