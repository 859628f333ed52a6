"""The circuit breaker's state machine, on a fake clock, and its log lines.

Every call is admitted with a permit (``allow``) and reported with it: only the permit of the
current probe moves the breaker out of open or half-open.
"""

from __future__ import annotations

import logging

import pytest

from worldgen.store import BreakerState, CircuitBreaker

THRESHOLD = 3
COOLDOWN = 5.0
FAILURE = ConnectionError("refused")


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture
def breaker(clock: FakeClock) -> CircuitBreaker:
    return CircuitBreaker(
        "redis", failure_threshold=THRESHOLD, cooldown_seconds=COOLDOWN, clock=clock
    )


def fail(breaker: CircuitBreaker) -> None:
    """One call admitted now that fails."""
    permit = breaker.allow()
    assert permit is not None
    breaker.record_failure(FAILURE, permit)


def succeed(breaker: CircuitBreaker) -> None:
    """One call admitted now that succeeds."""
    permit = breaker.allow()
    assert permit is not None
    breaker.record_success(permit)


def open_it(breaker: CircuitBreaker) -> None:
    for _ in range(THRESHOLD):
        fail(breaker)


def test_opens_after_k_consecutive_failures_only(breaker: CircuitBreaker) -> None:
    fail(breaker)
    fail(breaker)
    succeed(breaker)  # resets the count
    fail(breaker)
    fail(breaker)
    assert breaker.state is BreakerState.CLOSED
    fail(breaker)
    assert breaker.state is BreakerState.OPEN
    assert breaker.allow() is None
    assert breaker.stats() == {
        "breaker_state": "open",
        "breaker_opens": 1,
        "breaker_rejections": 1,
        "breaker_failures": 5,
    }


def test_one_probe_after_the_cooldown(breaker: CircuitBreaker, clock: FakeClock) -> None:
    open_it(breaker)
    clock.now += COOLDOWN - 0.01
    assert breaker.allow() is None
    clock.now += 0.01
    permit = breaker.allow()
    assert permit is not None
    assert permit.probe
    assert breaker.state is BreakerState.HALF_OPEN
    assert breaker.allow() is None  # the probe is in flight


@pytest.mark.parametrize(
    ("probe_succeeds", "final_state"),
    [(True, BreakerState.CLOSED), (False, BreakerState.OPEN)],
)
def test_probe_outcome_decides(
    breaker: CircuitBreaker, clock: FakeClock, probe_succeeds: bool, final_state: BreakerState
) -> None:
    open_it(breaker)
    clock.now += COOLDOWN
    probe = breaker.allow()
    assert probe is not None
    if probe_succeeds:
        breaker.record_success(probe)
    else:
        breaker.record_failure(FAILURE, probe)  # one failure is enough in half-open
    assert breaker.state is final_state
    assert (breaker.allow() is not None) is probe_succeeds


def test_a_probe_that_never_reports_is_replaced(breaker: CircuitBreaker, clock: FakeClock) -> None:
    open_it(breaker)
    clock.now += COOLDOWN
    lost = breaker.allow()
    clock.now += COOLDOWN
    replacement = breaker.allow()
    assert lost is not None
    assert replacement is not None
    breaker.record_success(lost)  # the replaced probe reports late: it decides nothing
    assert breaker.state is BreakerState.HALF_OPEN
    breaker.record_success(replacement)
    assert breaker.state is BreakerState.CLOSED


def test_a_late_success_does_not_close_an_open_breaker(breaker: CircuitBreaker) -> None:
    slow = breaker.allow()  # admitted while closed, answers after the circuit opened
    assert slow is not None
    open_it(breaker)
    breaker.record_success(slow)
    assert breaker.state is BreakerState.OPEN
    assert breaker.allow() is None


def test_a_late_failure_neither_reopens_nor_counts_after_recovery(
    breaker: CircuitBreaker, clock: FakeClock
) -> None:
    stragglers = [breaker.allow() for _ in range(THRESHOLD)]  # admitted before the outage
    open_it(breaker)
    clock.now += COOLDOWN
    succeed(breaker)  # the probe closes it
    for permit in stragglers:  # they time out only now
        assert permit is not None
        breaker.record_failure(FAILURE, permit)
    assert breaker.state is BreakerState.CLOSED
    fail(breaker)
    fail(breaker)
    assert breaker.state is BreakerState.CLOSED  # two fresh failures, not five
    assert breaker.stats()["breaker_failures"] == 2 * THRESHOLD + 2


def test_logs_once_per_change_of_state(
    breaker: CircuitBreaker, clock: FakeClock, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO, logger="worldgen.store"):
        late = breaker.allow()
        open_it(breaker)
        assert late is not None
        breaker.record_failure(FAILURE, late)  # already open: no new line
        for _ in range(3):
            breaker.allow()  # refused: no line
        clock.now += COOLDOWN
        succeed(breaker)
        succeed(breaker)
    assert [(r.levelno, r.getMessage().split(" (")[0]) for r in caplog.records] == [
        (logging.WARNING, "store tier redis: circuit open"),
        (logging.INFO, "store tier redis: circuit half_open"),
        (logging.INFO, "store tier redis: circuit closed"),
    ]


@pytest.mark.parametrize(
    ("threshold", "cooldown"), [(0, COOLDOWN), (THRESHOLD, 0.0), (THRESHOLD, float("nan"))]
)
def test_invalid_settings_are_refused(threshold: int, cooldown: float) -> None:
    with pytest.raises(ValueError, match="must be"):
        CircuitBreaker("x", failure_threshold=threshold, cooldown_seconds=cooldown)
