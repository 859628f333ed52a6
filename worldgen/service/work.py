"""One way to share and admit work: single flight, cost-weighted lanes, cancellation.

Everything the service computes (chunks, LOD chunks, column indexes, height tiles, regions,
column batches, map tiles, maps, noise textures) and every world lookup goes the same path,
:meth:`WorkBoard.share`::

    join      the key is in flight in this process: await that work (single flight)
    look up   the store has it: answered, no work
    join      it started while the store was asked: await that
    admit     its lane has room for its estimated cost: start it; else, if the lane keeps a
              line and the line's budget has room for it, wait in line (waiting, it is work
              in flight: joined, or cancelled when nobody waits for it any more); else
              ``Overloaded`` (503, Retry-After), counted once
    run       a task of its own; its CPU part on the lane's threads (:meth:`Runner.run`)
    share     every caller awaits it shielded: a caller that goes away does not cancel it
              for the others; when the last caller has gone before its CPU part started,
              nobody waits for it any more and it is cancelled (its place in the lane
              freed); once started it finishes and is stored (it is paid for)

Lanes (:class:`Lane`) keep cheap work from waiting behind expensive work. Each has threads of
its own and a budget: at most ``max_items`` pieces of work, and at most ``budget_ms`` of their
estimated thread time, admitted at once (a lane with nothing admitted always admits one, so no
single piece is too costly to run). The service has two: ``chunks`` (chunks, LOD chunks,
column indexes, height tiles: milliseconds each) and ``background`` (tiles, maps, textures,
regions, column batches: tens of milliseconds to seconds). The background lane's threads run
at a lower scheduling priority (``nice``), so on busy cores the chunk threads come first
(Linux schedules each thread by its own nice value; threads they start inherit it).

Cost (:class:`CostModel`): what a piece of work is expected to take is the mean of the CPU
time its lane thread spent on it, measured for its class (its kind and detail, in its world),
exponentially weighted so it follows a changing machine; a class never measured in its world
takes its mean over every world, and before any measurement a prior stated where the work is
described (:class:`Cost`). CPU time, not wall time: on cores shared with other processes (or
with the background threads) a chunk's wall time grows with the contention, and a budget of
wall time would refuse the players' chunks just when a neighbour is busy, though their work
is no more than before.
"""

from __future__ import annotations

import asyncio
import collections
import concurrent.futures
import contextlib
import dataclasses
import functools
import logging
import os
import threading
import time
from collections.abc import Awaitable, Callable, Coroutine
from typing import Any, Generic, ParamSpec, TypeVar

from worldgen.errors import Overloaded, WorldgenError

log = logging.getLogger("worldgen.service")

T = TypeVar("T")
R = TypeVar("R")
P = ParamSpec("P")

COST_CLASSES = 4096
"""Cost classes remembered (least recently used forgotten): ~100 bytes each."""
COST_WEIGHT = 0.25
"""Weight of a new measurement in its class's mean: the last ~4 measurements count most."""
BACKGROUND_NICENESS = 10
"""The background threads' nice value: under CFS a nice-10 thread gets about a tenth of the
CPU a nice-0 thread competing with it gets."""


@dataclasses.dataclass(frozen=True)
class Cost:
    """A piece of work's cost class and its prior.

    Attributes
    ----------
    kind : str
        What it is (``chunk``, ``tile``, ``texture``, ...).
    detail : str
        What within the kind sets its cost (``lod2``, ``z3:terrain``, ``1024:16``).
    prior_ms : float
        Its expected milliseconds before any of its kind and detail was measured.
    scope : str
        The world it belongs to (a config digest), or ``""``: each world is measured apart.
    """

    kind: str
    detail: str
    prior_ms: float
    scope: str = ""


class CostModel:
    """Measured milliseconds per cost class (module docstring); single-threaded (the event
    loop's)."""

    def __init__(self, max_classes: int = COST_CLASSES, weight: float = COST_WEIGHT) -> None:
        self.max_classes = max_classes
        self.weight = weight
        self._means: collections.OrderedDict[tuple[str, str, str], float] = (
            collections.OrderedDict()
        )

    def estimate(self, cost: Cost) -> float:
        """Expected milliseconds of ``cost``'s class: its world's mean, else its kind's, else
        its prior."""
        for key in ((cost.kind, cost.detail, cost.scope), (cost.kind, cost.detail, "")):
            mean = self._means.get(key)
            if mean is not None:
                self._means.move_to_end(key)
                return mean
        return cost.prior_ms

    def record(self, cost: Cost, elapsed_ms: float) -> None:
        """Count a measurement of ``cost``'s class (in its world's mean and its kind's)."""
        keys = {(cost.kind, cost.detail, cost.scope), (cost.kind, cost.detail, "")}
        for key in keys:
            mean = self._means.pop(key, None)
            self._means[key] = (
                elapsed_ms if mean is None else mean + self.weight * (elapsed_ms - mean)
            )
        while len(self._means) > self.max_classes:
            self._means.popitem(last=False)


@dataclasses.dataclass
class LaneCounters:
    """What a lane admitted, refused, made wait and cancelled, since it started."""

    admitted: int = 0
    refused: int = 0
    waited: int = 0
    cancelled: int = 0


class Lane:
    """Threads and a budget for one class of work (module docstring).

    Parameters
    ----------
    name : str
        Its name in stats, metrics and messages.
    threads : int
        Threads running its CPU work.
    max_items : int
        Pieces of work admitted (queued or running) at most.
    budget_ms : float
        Their estimated milliseconds at most.
    retry_after : float
        Seconds a refused caller is asked to wait (``Overloaded.retry_after``).
    line_budget_ms : float
        Estimated milliseconds of the work waiting in line for room at most; 0: the lane
        keeps no line, and work that does not fit is refused at once.
    niceness : int
        Added to its threads' nice value (0: the process's priority).
    """

    def __init__(
        self,
        name: str,
        *,
        threads: int,
        max_items: int,
        budget_ms: float,
        retry_after: float,
        line_budget_ms: float = 0.0,
        niceness: int = 0,
    ) -> None:
        if threads < 1 or max_items < 1 or not budget_ms > 0 or line_budget_ms < 0:
            raise ValueError(
                f"lane {name}: need threads, max_items >= 1, budget_ms > 0, line_budget_ms >= 0"
            )
        self.name = name
        self.threads = threads
        self.max_items = max_items
        self.budget_ms = budget_ms
        self.retry_after = retry_after
        self.line_budget_ms = line_budget_ms
        self.niceness = niceness
        self.items = 0
        self.cost_ms = 0.0
        self.line_cost_ms = 0.0
        self.counters = LaneCounters()
        self.pool = concurrent.futures.ThreadPoolExecutor(
            max_workers=threads,
            thread_name_prefix=f"worldgen-{name}",
            initializer=_lower_priority,
            initargs=(niceness,),
        )
        self._waiting: collections.deque[tuple[float, asyncio.Future[None]]] = collections.deque()

    def _fits(self, cost_ms: float) -> bool:
        if self.items == 0:
            return True
        return self.items < self.max_items and self.cost_ms + cost_ms <= self.budget_ms

    def try_take(self, cost_ms: float) -> bool:
        """Admit work of ``cost_ms`` now if it fits (and nobody waits in line before it)."""
        if self._waiting or not self._fits(cost_ms):
            return False
        self._take(cost_ms)
        return True

    def refuse(self, what: str, cost_ms: float) -> Overloaded:
        """Count a refusal of work estimated at ``cost_ms`` and return the error that says
        so."""
        self.counters.refused += 1
        line = ""
        if self.line_budget_ms:
            line = (
                f", and {len(self._waiting)} waiting, about {self.line_cost_ms:.0f} ms "
                f"(limit {self.line_budget_ms:.0f} ms)"
            )
        return Overloaded(
            f"{what} (about {cost_ms:.0f} ms): the {self.name} lane is full ({self.items} "
            f"admitted, about {self.cost_ms:.0f} ms of work; limits {self.max_items} and "
            f"{self.budget_ms:.0f} ms{line}); retry in a moment",
            retry_after=self.retry_after,
        )

    def can_wait(self, cost_ms: float) -> bool:
        """Whether work of ``cost_ms`` may wait in line: the lane keeps one and the line's
        estimated milliseconds stay within ``line_budget_ms`` (an empty line takes one piece,
        whatever its cost)."""
        if not self.line_budget_ms:
            return False
        return not self._waiting or self.line_cost_ms + cost_ms <= self.line_budget_ms

    def enter_line(self, cost_ms: float) -> asyncio.Future[None]:
        """Put work of ``cost_ms`` in line (the caller checked :meth:`can_wait`); its turn is
        the future returned, to pass to :meth:`await_turn`."""
        self.counters.waited += 1
        turn = asyncio.get_running_loop().create_future()
        self._waiting.append((cost_ms, turn))
        self.line_cost_ms += cost_ms
        return turn

    async def await_turn(self, cost_ms: float, turn: asyncio.Future[None]) -> None:
        """Wait until the work in line with ``turn`` is admitted (first come, first admitted);
        cancelled, it leaves the line (or, admitted as it was cancelled, passes the room on)."""
        try:
            await turn
        except asyncio.CancelledError:
            if turn.done() and not turn.cancelled():
                self.give_back(cost_ms)
            else:
                self._waiting.remove((cost_ms, turn))
                self._left_line(cost_ms)
                self._admit_waiting()
            raise

    def _left_line(self, cost_ms: float) -> None:
        self.line_cost_ms = max(0.0, self.line_cost_ms - cost_ms) if self._waiting else 0.0

    def give_back(self, cost_ms: float) -> None:
        """Work admitted with ``cost_ms`` has ended; admit who waits, in order, while it fits."""
        self.items -= 1
        self.cost_ms = max(0.0, self.cost_ms - cost_ms) if self.items else 0.0
        self._admit_waiting()

    def _admit_waiting(self) -> None:
        while self._waiting and self._fits(self._waiting[0][0]):
            cost_ms, turn = self._waiting.popleft()
            self._left_line(cost_ms)
            if not turn.done():
                self._take(cost_ms)
                turn.set_result(None)

    def _take(self, cost_ms: float) -> None:
        self.items += 1
        self.cost_ms += cost_ms
        self.counters.admitted += 1

    def stats(self) -> dict[str, object]:
        """Its counters, what it holds now and its limits."""
        return {
            **dataclasses.asdict(self.counters),
            "items": self.items,
            "cost_ms": round(self.cost_ms, 3),
            "waiting": len(self._waiting),
            "line_cost_ms": round(self.line_cost_ms, 3),
            "max_items": self.max_items,
            "budget_ms": self.budget_ms,
            "line_budget_ms": self.line_budget_ms,
            "threads": self.threads,
        }

    def shutdown(self) -> None:
        """Stop its threads once their work is done."""
        self.pool.shutdown(wait=True)


def _lower_priority(niceness: int) -> None:
    """Thread initializer: add ``niceness`` to this thread's nice value (Linux: per thread)."""
    if niceness:
        with contextlib.suppress(OSError, AttributeError):  # not Linux: the process's priority
            tid = threading.get_native_id()
            os.setpriority(os.PRIO_PROCESS, tid, os.getpriority(os.PRIO_PROCESS, tid) + niceness)


class Slots:
    """At most ``limit`` of something at once (batches being worked on); single-threaded (the
    event loop's)."""

    def __init__(self, what: str, limit: int, retry_after: float) -> None:
        if limit < 1:
            raise ValueError(f"{what}: need a limit of at least 1, got {limit}")
        self.what = what
        self.limit = limit
        self.retry_after = retry_after
        self.active = 0
        self.refused = 0

    def take(self) -> None:
        """Count one more, or raise ``Overloaded`` (503, Retry-After) at the limit (counted in
        ``refused``)."""
        if self.active >= self.limit:
            self.refused += 1
            raise Overloaded(
                f"{self.active} {self.what} at once (limit {self.limit}); retry shortly",
                retry_after=self.retry_after,
            )
        self.active += 1

    def give_back(self) -> None:
        """One has ended (done, failed or abandoned)."""
        self.active -= 1


class Runner:
    """What a piece of work runs its CPU part with: its lane's threads, measured."""

    def __init__(self, lane: Lane) -> None:
        self._lane = lane
        self.started = False
        self.spent_ms = 0.0
        """CPU milliseconds its lane threads spent on it so far."""

    async def run(self, function: Callable[P, R], *args: P.args, **kwargs: P.kwargs) -> R:
        """``function(*args, **kwargs)`` on a thread of the lane, its CPU time counted in
        ``spent_ms`` (the work of this service starts no threads of its own: numba's kernels
        run on the calling one). What a piece of work spent in all is recorded as a
        measurement of its cost class when it ends."""

        def measured() -> tuple[R, float]:
            self.started = True
            began = time.thread_time()
            result = function(*args, **kwargs)
            return result, (time.thread_time() - began) * 1000.0

        loop = asyncio.get_running_loop()
        result, spent_ms = await loop.run_in_executor(self._lane.pool, measured)
        self.spent_ms += spent_ms
        return result


@dataclasses.dataclass
class _Flight(Generic[T]):
    """Work in flight: its runner (None: no CPU part), whether its lane admitted it, its
    callers now, and its task."""

    runner: Runner | None
    admitted: bool  # False while it waits in line for its lane's room
    callers: int = 0
    task: asyncio.Task[T] = dataclasses.field(init=False)


@dataclasses.dataclass
class BoardCounters:
    """What the board did: work started, joined, and cancelled with nobody waiting."""

    started: int = 0
    joined: int = 0
    cancelled: int = 0


class WorkBoard:
    """Work in flight by key, admitted to lanes (module docstring); single-threaded (the event
    loop's)."""

    def __init__(self, model: CostModel | None = None) -> None:
        self.model = model or CostModel()
        self.counters = BoardCounters()
        self._flights: dict[str, _Flight[object]] = {}

    def __len__(self) -> int:
        return len(self._flights)

    async def share(
        self,
        key: str,
        produce: Callable[[Runner | None], Coroutine[Any, Any, T]],
        *,
        lookup: Callable[[], Awaitable[T | None]] | None = None,
        lane: Lane | None = None,
        cost: Cost | None = None,
        what: str = "",
    ) -> T:
        """The answer for ``key``: joined if in flight, ``lookup``'s if it finds one, else
        ``produce(runner)`` started once (on ``lane``, admitted for ``cost``; without a lane
        it has no CPU part, gets None and is never refused).

        ``what`` names the work in the ``Overloaded`` of a full lane.
        """
        flight = self._flights.get(key)
        if flight is None and lookup is not None:
            found = await lookup()
            if found is not None:
                return found
            flight = self._flights.get(key)  # started while the store was asked
        if flight is None:
            flight = self._start(key, produce, lane, cost, what or key)
        else:
            self.counters.joined += 1
        return await self._await(key, flight)  # type: ignore[arg-type]

    def _start(
        self,
        key: str,
        produce: Callable[[Runner | None], Coroutine[Any, Any, T]],
        lane: Lane | None,
        cost: Cost | None,
        what: str,
    ) -> _Flight[T]:
        runner = None
        cost_ms = 0.0
        turn = None
        if lane is not None:
            if cost is None:
                raise ValueError("work on a lane needs its cost")
            cost_ms = self.model.estimate(cost)
            if not lane.try_take(cost_ms):
                if not lane.can_wait(cost_ms):
                    raise lane.refuse(what, cost_ms)
                turn = lane.enter_line(cost_ms)  # work in flight that others may join
            runner = Runner(lane)
        flight: _Flight[T] = _Flight(runner, turn is None)
        flight.task = asyncio.create_task(self._run(flight, produce, lane, cost_ms, turn))
        self._flights[key] = flight  # type: ignore[assignment]
        self.counters.started += 1
        flight.task.add_done_callback(
            functools.partial(self._finished, key, flight, lane, cost, cost_ms)
        )
        return flight

    @staticmethod
    async def _run(
        flight: _Flight[T],
        produce: Callable[[Runner | None], Coroutine[Any, Any, T]],
        lane: Lane | None,
        cost_ms: float,
        turn: asyncio.Future[None] | None,
    ) -> T:
        if lane is not None and turn is not None:
            await lane.await_turn(cost_ms, turn)
            flight.admitted = True
        return await produce(flight.runner)

    async def _await(self, key: str, flight: _Flight[T]) -> T:
        """Await ``flight`` shielded; the last caller to leave before its CPU part started
        cancels it."""
        flight.callers += 1
        try:
            return await asyncio.shield(flight.task)
        finally:
            flight.callers -= 1
            started = flight.runner is None or flight.runner.started
            if not flight.callers and not flight.task.done() and not started:
                if self._flights.get(key) is flight:
                    del self._flights[key]  # a caller coming now starts afresh
                flight.task.cancel()

    def _finished(
        self,
        key: str,
        flight: _Flight[T],
        lane: Lane | None,
        cost: Cost | None,
        cost_ms: float,
        task: asyncio.Task[T],
    ) -> None:
        """Done callback: free the key and the lane's room, record what the work spent; log,
        once, an unexpected failure nobody waits for (it runs before the callers wake, so
        ``callers`` still counts them)."""
        if self._flights.get(key) is flight:
            del self._flights[key]
        if lane is not None and flight.admitted:
            lane.give_back(cost_ms)
        if cost is not None and flight.runner is not None and flight.runner.started:
            self.model.record(cost, flight.runner.spent_ms)
        if task.cancelled():
            self.counters.cancelled += 1
            if lane is not None:
                lane.counters.cancelled += 1
            return
        error = task.exception()
        if error is None or isinstance(error, WorldgenError) or flight.callers:
            return  # a library error is an answer; a caller still waiting re-raises it
        log.error("computing %s failed with no caller left", key, exc_info=error)

    async def drain(self) -> None:
        """Wait until the work in flight now (and any it starts) has ended."""
        while self._flights:
            flights = [flight.task for flight in self._flights.values()]
            await asyncio.gather(*flights, return_exceptions=True)
