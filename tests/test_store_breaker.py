"""The circuit breaker's state machine, on a fake clock, and its log lines."""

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


def open_it(breaker: CircuitBreaker) -> None:
    for _ in range(THRESHOLD):
        breaker.record_failure(FAILURE)


def test_opens_after_k_consecutive_failures_only(breaker: CircuitBreaker) -> None:
    breaker.record_failure(FAILURE)
    breaker.record_failure(FAILURE)
    breaker.record_success()  # resets the count
    breaker.record_failure(FAILURE)
    breaker.record_failure(FAILURE)
    assert breaker.state is BreakerState.CLOSED
    breaker.record_failure(FAILURE)
    assert breaker.state is BreakerState.OPEN
    assert not breaker.allow()
    assert breaker.stats() == {
        "breaker_state": "open",
        "breaker_opens": 1,
        "breaker_rejections": 1,
    }


def test_one_probe_after_the_cooldown(breaker: CircuitBreaker, clock: FakeClock) -> None:
    open_it(breaker)
    clock.now += COOLDOWN - 0.01
    assert not breaker.allow()
    clock.now += 0.01
    assert breaker.allow()
    assert breaker.state is BreakerState.HALF_OPEN
    assert not breaker.allow()  # the probe is in flight


@pytest.mark.parametrize(
    ("probe_succeeds", "final_state"),
    [(True, BreakerState.CLOSED), (False, BreakerState.OPEN)],
)
def test_probe_outcome_decides(
    breaker: CircuitBreaker, clock: FakeClock, probe_succeeds: bool, final_state: BreakerState
) -> None:
    open_it(breaker)
    clock.now += COOLDOWN
    assert breaker.allow()
    if probe_succeeds:
        breaker.record_success()
    else:
        breaker.record_failure(FAILURE)  # one failure is enough in half-open
    assert breaker.state is final_state
    assert breaker.allow() is probe_succeeds


def test_a_probe_that_never_reports_is_replaced(breaker: CircuitBreaker, clock: FakeClock) -> None:
    open_it(breaker)
    clock.now += COOLDOWN
    assert breaker.allow()
    clock.now += COOLDOWN
    assert breaker.allow()


def test_logs_once_per_change_of_state(
    breaker: CircuitBreaker, clock: FakeClock, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO, logger="worldgen.store"):
        open_it(breaker)
        breaker.record_failure(FAILURE)  # already open: no new line
        for _ in range(3):
            breaker.allow()  # refused: no line
        clock.now += COOLDOWN
        breaker.allow()
        breaker.record_success()
        breaker.record_success()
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
