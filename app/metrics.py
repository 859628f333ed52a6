"""Prometheus metrics of one app: HTTP traffic, generation stages, tiers, queue, overload.

Each app has its own registry (tests build many apps in one process). Counters the library
keeps (store tiers, the facade) are read at scrape time by a collector, so the hot path pays
nothing for them. With several worker processes each scrape answers for the process that
serves it; when ``PROMETHEUS_MULTIPROC_DIR`` is set (``worldgen serve`` sets it for more
than one worker), the HTTP and generation metrics are aggregated over all workers.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Mapping

from prometheus_client import CollectorRegistry, Counter, Histogram, generate_latest
from prometheus_client.core import CounterMetricFamily, GaugeMetricFamily
from prometheus_client.multiprocess import MultiProcessCollector
from prometheus_client.registry import Collector
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from worldgen.service import ChunkService

LATENCY_BUCKETS = (0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 10.0)
"""Seconds: from a memory hit (tens of microseconds) to a batch of a few hundred chunks."""
STAGE_BUCKETS = (0.0001, 0.00025, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.025, 0.05, 0.1)
"""Seconds per generation stage (a surface chunk takes about a millisecond)."""
KNOWN_METHODS = frozenset({"GET", "HEAD", "POST", "PUT", "DELETE", "PATCH", "OPTIONS"})
"""Methods counted by name in the metrics; anything else counts as ``other``."""


class _ServiceCollector(Collector):
    """Reads the facade's and the store's counters at scrape time."""

    def __init__(self, service: ChunkService) -> None:
        self._service = service

    def collect(self) -> Iterator[CounterMetricFamily | GaugeMetricFamily]:
        stats = self._service.stats()
        queue = GaugeMetricFamily("worldgen_queue_depth", "Generations queued or running.")
        queue.add_metric([], float(self._service.queue_depth))
        yield queue
        overloads = CounterMetricFamily(
            "worldgen_overload_rejections", "Requests refused with 503 because the queue was full."
        )
        overloads.add_metric([], float(self._service.overloaded))
        yield overloads
        generations = CounterMetricFamily("worldgen_generations", "Chunks generated.")
        generations.add_metric([], float(self._service.counters.generations))
        yield generations
        counters = self._service.counters
        fleet_lock = CounterMetricFamily(
            "worldgen_fleet_lock",
            "Misses by what they did about the fleet lock: waited for another replica "
            "(then served from the store or timed out), failed to reach it, or skipped it "
            "while the store's Redis reads fail.",
            labels=["outcome"],
        )
        for outcome, count in (
            ("waited", counters.lock_waits),
            ("served", counters.lock_served),
            ("timed_out", counters.lock_timeouts),
            ("failed", counters.lock_errors),
            ("skipped", counters.lock_skipped),
        ):
            fleet_lock.add_metric([outcome], float(count))
        yield fleet_lock
        yield from _lane_metrics(self._service)
        yield from _board_metrics(self._service)
        store = stats["store"]
        assert isinstance(store, dict)
        answers = CounterMetricFamily(
            "worldgen_cache_answers", "Lookups by answering tier.", labels=["tier"]
        )
        for tier, count in store.get("answered", {}).items():
            answers.add_metric([tier], float(count))
        yield answers
        tier_errors = CounterMetricFamily(
            "worldgen_store_errors", "Failed tier calls.", labels=["tier"]
        )
        corrupt = CounterMetricFamily(
            "worldgen_store_corrupt", "Corrupt entries found and dropped.", labels=["tier"]
        )
        breaker = GaugeMetricFamily(
            "worldgen_store_breaker_open", "1 while a tier is bypassed.", labels=["tier"]
        )
        for tier, tier_stats in store.items():
            if tier == "answered":
                continue
            tier_errors.add_metric([tier], float(tier_stats.get("errors", 0)))
            corrupt.add_metric([tier], float(tier_stats.get("corrupt", 0)))
            breaker.add_metric([tier], 0.0 if tier_stats.get("breaker_state") == "closed" else 1.0)
        yield tier_errors
        yield corrupt
        yield breaker


def _lane_metrics(service: ChunkService) -> Iterator[CounterMetricFamily | GaugeMetricFamily]:
    """Each lane's admitted work now, its estimated milliseconds, and what it refused and made
    wait (``worldgen.service.work.Lane``)."""
    families: dict[str, CounterMetricFamily | GaugeMetricFamily] = {
        "items": GaugeMetricFamily(
            "worldgen_lane_items", "Work admitted (queued or running) now.", labels=["lane"]
        ),
        "cost_ms": GaugeMetricFamily(
            "worldgen_lane_cost_ms",
            "Estimated milliseconds of the work admitted now.",
            labels=["lane"],
        ),
        "refused": CounterMetricFamily(
            "worldgen_lane_refused",
            "Work refused (503) because the lane was full.",
            labels=["lane"],
        ),
        "waited": CounterMetricFamily(
            "worldgen_lane_waited",
            "Work of batches that waited in line for room.",
            labels=["lane"],
        ),
        "cancelled": CounterMetricFamily(
            "worldgen_lane_cancelled",
            "Work cancelled before it started: nobody waited for it.",
            labels=["lane"],
        ),
    }
    for lane in service.lanes:
        stats = lane.stats()
        for name, family in families.items():
            value = stats[name]
            assert isinstance(value, int | float)
            family.add_metric([lane.name], float(value))
    yield from families.values()


def _board_metrics(service: ChunkService) -> Iterator[CounterMetricFamily]:
    """Work started and joined (single flight) by the service's board."""
    counters = service.board.counters
    started = CounterMetricFamily("worldgen_work_started", "Work started (not joined).")
    started.add_metric([], float(counters.started))
    joined = CounterMetricFamily(
        "worldgen_work_joined", "Requests that joined identical work already in flight."
    )
    joined.add_metric([], float(counters.joined))
    yield started
    yield joined


class _FastPathCollector(Collector):
    """Reads the fast path's count of answers at scrape time (this process's)."""

    def __init__(self, metrics: Metrics) -> None:
        self._metrics = metrics

    def collect(self) -> Iterator[CounterMetricFamily]:
        yield CounterMetricFamily(
            "worldgen_http_fast_path_responses",
            "Chunk requests answered by the fast path, without FastAPI (a part of the chunk "
            "route's requests, in this process).",
            value=float(self._metrics.fast_path_answers),
        )


class Metrics:
    """The registry and instruments of one app."""

    def __init__(self) -> None:
        self.registry = CollectorRegistry()
        self.requests = Counter(
            "worldgen_http_requests",
            "HTTP requests.",
            ["route", "method", "status"],
            registry=self.registry,
        )
        self.latency = Histogram(
            "worldgen_http_request_duration_seconds",
            "HTTP request latency.",
            ["route", "method"],
            buckets=LATENCY_BUCKETS,
            registry=self.registry,
        )
        self.stages = Histogram(
            "worldgen_generation_stage_seconds",
            "Time per generation stage (generate, mesh, encode, compress).",
            ["stage"],
            buckets=STAGE_BUCKETS,
            registry=self.registry,
        )
        self.fast_path_answers = 0
        """Chunk requests the fast path answered (``app.fastpath`` counts; a plain int, read
        at scrape time: a ``Counter`` would cost the hot path half a microsecond)."""
        self._fast_path_collector = _FastPathCollector(self)
        self.registry.register(self._fast_path_collector)
        self._service_collector: _ServiceCollector | None = None
        self._children: dict[tuple[str, str, int], tuple[Counter, Histogram]] = {}

    def record(self, route: str, method: str, status: int, seconds: float) -> None:
        """Count one request and its latency (labelled children are looked up once)."""
        key = (route, method, status)
        children = self._children.get(key)
        if children is None:
            children = (
                self.requests.labels(route, method, str(status)),
                self.latency.labels(route, method),
            )
            self._children[key] = children
        children[0].inc()
        children[1].observe(seconds)

    def observe_stages(self, timings: Mapping[str, float]) -> None:
        """Record one generation's stage times (milliseconds, as the facade reports them)."""
        for stage, milliseconds in timings.items():
            self.stages.labels(stage).observe(milliseconds / 1000.0)

    def watch(self, service: ChunkService) -> None:
        """Export ``service``'s counters (and its store's) from now on."""
        self._service_collector = _ServiceCollector(service)
        self.registry.register(self._service_collector)

    def render(self) -> bytes:
        """The text exposition of every metric."""
        if os.environ.get("PROMETHEUS_MULTIPROC_DIR"):
            merged = CollectorRegistry()
            MultiProcessCollector(merged)  # type: ignore[no-untyped-call]  # untyped upstream
            merged.register(self._fast_path_collector)
            if self._service_collector is not None:
                merged.register(self._service_collector)
            return generate_latest(merged)
        return generate_latest(self.registry)


class RequestMetrics:
    """Pure ASGI middleware counting requests by route template, method and status."""

    def __init__(self, app: ASGIApp, metrics: Metrics) -> None:
        self.app = app
        self.metrics = metrics

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = time.perf_counter()
        status = 500

        async def record_status(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, record_status)
        finally:
            # Labels are the route template and a known method, so the series stay bounded
            # whatever paths and methods clients send.
            route = getattr(scope.get("route"), "path", "unmatched")
            method = scope["method"] if scope["method"] in KNOWN_METHODS else "other"
            self.metrics.record(route, method, status, time.perf_counter() - started)
