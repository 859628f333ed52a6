"""The one primitive that shares and admits work: single flight, cost-weighted lanes, waiting
in line, cancellation of work nobody waits for, and the lanes' thread priorities."""

from __future__ import annotations

import asyncio
import os
import threading
import time
from collections.abc import AsyncIterator, Callable, Coroutine
from typing import Any

import pytest

from worldgen.errors import Overloaded
from worldgen.service.work import Cost, CostModel, Lane, Runner, Slots, WorkBoard

pytestmark = pytest.mark.anyio

BUDGET_MS = 100.0
EXPENSIVE = Cost("tile", "z0", prior_ms=80.0)
CHEAP = Cost("chunk", "lod0", prior_ms=2.0)

Produce = Callable[[Runner | None], Coroutine[Any, Any, str]]


@pytest.fixture
async def lane() -> AsyncIterator[Lane]:
    lane = Lane("test", threads=2, max_items=8, budget_ms=BUDGET_MS, retry_after=3.0)
    yield lane
    lane.shutdown()


def _sleeper(seconds: float, answer: str = "done") -> Produce:
    """``produce`` for the board: its CPU part sleeps ``seconds`` on a lane thread."""

    async def produce(runner: Runner | None) -> str:
        assert runner is not None
        await runner.run(time.sleep, seconds)
        return answer

    return produce


def _occupy(board: WorkBoard, lane: Lane, count: int, seconds: float) -> list[asyncio.Task[str]]:
    """``count`` distinct pieces of cheap work, each holding a thread of ``lane`` (or its room)
    for ``seconds``."""
    return [
        asyncio.create_task(board.share(f"busy{i}", _sleeper(seconds), lane=lane, cost=CHEAP))
        for i in range(count)
    ]


async def test_identical_work_in_flight_is_done_once() -> None:
    board = WorkBoard()
    calls = 0

    async def produce(runner: Runner | None) -> int:
        nonlocal calls
        calls += 1
        await asyncio.sleep(0.05)
        return 7

    answers = await asyncio.gather(*(board.share("k", produce) for _ in range(10)))
    assert answers == [7] * 10
    assert calls == 1
    assert (board.counters.started, board.counters.joined) == (1, 9)
    assert len(board) == 0  # the key is free again: a later caller starts afresh


async def test_what_the_store_has_is_answered_without_work() -> None:
    board = WorkBoard()

    async def found() -> str:
        return "stored"

    async def produce(runner: Runner | None) -> str:
        raise AssertionError("nothing to produce: the store had it")

    assert await board.share("k", produce, lookup=found) == "stored"
    assert board.counters.started == 0


async def test_admission_is_weighted_by_cost(lane: Lane) -> None:
    board = WorkBoard()
    first = asyncio.create_task(board.share("a", _sleeper(0.3), lane=lane, cost=EXPENSIVE))
    await asyncio.sleep(0)
    # A second expensive piece would pass the budget (80 + 80 > 100): refused, counted once.
    with pytest.raises(Overloaded) as refused:
        await board.share("b", _sleeper(0.3), lane=lane, cost=EXPENSIVE, what="tile b")
    assert refused.value.retry_after == 3.0
    assert "tile b" in str(refused.value)
    assert "test lane is full" in str(refused.value)
    assert lane.counters.refused == 1
    # Cheap work still fits beside it (80 + 2 + 2 <= 100) ...
    cheap = [
        asyncio.create_task(board.share(f"c{i}", _sleeper(0.01), lane=lane, cost=CHEAP))
        for i in range(2)
    ]
    assert await asyncio.gather(*cheap) == ["done", "done"]
    assert await first == "done"
    assert (lane.items, lane.cost_ms) == (0, 0.0)  # every admitted piece gave its room back


async def test_an_empty_lane_admits_work_costlier_than_its_budget(lane: Lane) -> None:
    board = WorkBoard()
    huge = Cost("map", "4096px", prior_ms=10 * BUDGET_MS)
    assert await board.share("m", _sleeper(0.01), lane=lane, cost=huge) == "done"


def _spin(seconds: float) -> None:
    """Use ``seconds`` of this thread's CPU time."""
    began = time.thread_time()
    while time.thread_time() - began < seconds:
        pass


async def test_the_cost_is_the_cpu_time_the_work_measured(lane: Lane) -> None:
    board = WorkBoard()
    guess = Cost("texture", "256x4", prior_ms=1.0, scope="world-a")

    async def spin(runner: Runner | None) -> str:
        assert runner is not None
        await runner.run(_spin, 0.05)
        await runner.run(time.sleep, 0.2)  # waiting costs no CPU: not counted
        return "done"

    await board.share("t1", spin, lane=lane, cost=guess)
    measured = board.model.estimate(guess)
    assert 50.0 <= measured <= 80.0  # 50 ms of CPU (a first measurement counts whole)
    # Another world's first texture of that kind starts from the mean over every world.
    other_world = Cost("texture", "256x4", prior_ms=1.0, scope="world-b")
    assert board.model.estimate(other_world) == measured
    # ... and now a piece that costs that much takes that much of the budget.
    running = asyncio.create_task(board.share("t2", _sleeper(0.2), lane=lane, cost=guess))
    await asyncio.sleep(0.01)
    assert lane.cost_ms == pytest.approx(measured)
    await running


def test_the_cost_model_follows_new_measurements_and_forgets_old_classes() -> None:
    model = CostModel(max_classes=4, weight=0.5)
    cost = Cost("chunk", "lod0", prior_ms=2.0, scope="w")
    model.record(cost, 10.0)
    model.record(cost, 20.0)
    assert model.estimate(cost) == 15.0  # halfway: the weight of a new measurement
    for scope in "abcd":  # four classes more (each counted in its world and in its kind's)
        model.record(Cost("tile", scope, prior_ms=1.0, scope=scope), 5.0)
    assert model.estimate(cost) == 2.0  # forgotten: the prior again


async def test_work_nobody_waits_for_is_cancelled_before_it_starts(lane: Lane) -> None:
    board = WorkBoard()
    blockers = _occupy(board, lane, lane.threads, 0.3)
    await asyncio.sleep(0.05)  # every thread is busy: the next piece waits for one
    queued = asyncio.create_task(board.share("queued", _sleeper(0.3), lane=lane, cost=CHEAP))
    await asyncio.sleep(0.01)
    assert lane.items == lane.threads + 1
    queued.cancel()
    with pytest.raises(asyncio.CancelledError):
        await queued
    await asyncio.sleep(0.01)  # the task's cancellation and its done callback
    assert board.counters.cancelled == 1
    assert lane.counters.cancelled == 1
    assert lane.items == lane.threads  # its room is free at once, not when a thread is
    assert "queued" not in board._flights
    await asyncio.gather(*blockers)


async def test_started_work_finishes_for_nobody(lane: Lane) -> None:
    board = WorkBoard()
    finished = threading.Event()

    def work() -> None:
        time.sleep(0.1)
        finished.set()

    async def produce(runner: Runner | None) -> None:
        assert runner is not None
        await runner.run(work)

    caller = asyncio.create_task(board.share("k", produce, lane=lane, cost=CHEAP))
    await asyncio.sleep(0.05)  # its CPU part has started
    caller.cancel()
    with pytest.raises(asyncio.CancelledError):
        await caller
    await board.drain()
    assert finished.is_set()
    assert board.counters.cancelled == 0


async def test_one_caller_leaving_does_not_cancel_the_work_for_the_others(lane: Lane) -> None:
    board = WorkBoard()
    blockers = _occupy(board, lane, lane.threads, 0.2)
    await asyncio.sleep(0.05)
    leaving = asyncio.create_task(board.share("k", _sleeper(0.01), lane=lane, cost=CHEAP))
    staying = asyncio.create_task(board.share("k", _sleeper(0.01), lane=lane, cost=CHEAP))
    await asyncio.sleep(0.01)
    leaving.cancel()
    assert await staying == "done"
    assert board.counters.cancelled == 0
    await asyncio.gather(*blockers)


async def test_waiting_callers_are_admitted_in_order_as_room_frees() -> None:
    lane = Lane(
        "line", threads=1, max_items=1, budget_ms=BUDGET_MS, retry_after=1.0, line_budget_ms=10.0
    )
    board = WorkBoard()
    order: list[str] = []

    def produce_named(name: str) -> Produce:
        async def produce(runner: Runner | None) -> str:
            order.append(name)
            assert runner is not None
            await runner.run(time.sleep, 0.02)
            return name

        return produce

    tasks = [
        asyncio.create_task(board.share(name, produce_named(name), lane=lane, cost=CHEAP))
        for name in "abcd"
    ]
    await asyncio.sleep(0.005)
    tasks[2].cancel()  # "c" leaves the line before its turn
    results = await asyncio.gather(*tasks, return_exceptions=True)
    assert results[:2] + results[3:] == ["a", "b", "d"]
    assert isinstance(results[2], asyncio.CancelledError)
    assert order == ["a", "b", "d"]
    assert lane.counters.waited == 3
    assert (lane.items, lane.counters.refused) == (0, 0)
    lane.shutdown()


async def test_background_threads_run_at_a_lower_priority() -> None:
    own = os.getpriority(os.PRIO_PROCESS, 0)
    background = Lane(
        "bg", threads=1, max_items=1, budget_ms=BUDGET_MS, retry_after=1.0, niceness=10
    )
    plain = Lane("fg", threads=1, max_items=1, budget_ms=BUDGET_MS, retry_after=1.0)

    def niceness() -> int:
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    loop = asyncio.get_running_loop()
    assert await loop.run_in_executor(background.pool, niceness) == min(own + 10, 19)
    assert await loop.run_in_executor(plain.pool, niceness) == own
    assert os.getpriority(os.PRIO_PROCESS, 0) == own  # the process itself is untouched
    background.shutdown()
    plain.shutdown()


async def test_the_line_is_bounded_by_the_cost_of_what_waits() -> None:
    lane = Lane(
        "line", threads=1, max_items=1, budget_ms=BUDGET_MS, retry_after=2.0, line_budget_ms=100.0
    )
    board = WorkBoard()
    running = asyncio.create_task(board.share("run", _sleeper(0.2), lane=lane, cost=EXPENSIVE))
    await asyncio.sleep(0)
    waiting = asyncio.create_task(board.share("wait", _sleeper(0.01), lane=lane, cost=EXPENSIVE))
    await asyncio.sleep(0)  # both are in flight now, the second in line
    assert lane.line_cost_ms == EXPENSIVE.prior_ms
    # 80 + 80 ms would pass the line's 100: refused at once; 80 + 2 ms waits.
    with pytest.raises(Overloaded, match="line lane is full"):
        await board.share("over", _sleeper(0.01), lane=lane, cost=EXPENSIVE)
    cheap = asyncio.create_task(board.share("cheap", _sleeper(0.01), lane=lane, cost=CHEAP))
    # Identical work joins what waits in line, costing the line nothing more.
    joining = asyncio.create_task(board.share("wait", _sleeper(0.01), lane=lane, cost=EXPENSIVE))
    await asyncio.sleep(0)
    assert lane.line_cost_ms == EXPENSIVE.prior_ms + CHEAP.prior_ms
    assert await asyncio.gather(running, waiting, cheap, joining) == ["done"] * 4
    assert (board.counters.joined, lane.counters.refused, lane.line_cost_ms) == (1, 1, 0.0)
    lane.shutdown()


async def test_a_lane_without_a_line_refuses_what_does_not_fit(lane: Lane) -> None:
    board = WorkBoard()
    running = _occupy(board, lane, lane.max_items, 0.1)
    await asyncio.sleep(0)
    with pytest.raises(Overloaded):
        await board.share("more", _sleeper(0.01), lane=lane, cost=CHEAP)
    await asyncio.gather(*running)


def test_slots_refuse_past_their_limit_and_count_what_is_given_back() -> None:
    slots = Slots("column batches", 2, retry_after=2.0)
    slots.take()
    slots.take()
    with pytest.raises(Overloaded, match=r"2 column batches at once \(limit 2\)") as refused:
        slots.take()
    assert refused.value.retry_after == 2.0
    slots.give_back()
    slots.take()
    assert slots.active == 2


def test_a_lane_needs_threads_and_a_budget() -> None:
    with pytest.raises(ValueError, match="lane empty"):
        Lane("empty", threads=0, max_items=1, budget_ms=1.0, retry_after=1.0)
    with pytest.raises(ValueError, match="lane free"):
        Lane("free", threads=1, max_items=1, budget_ms=0.0, retry_after=1.0)
