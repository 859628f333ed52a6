"""Liveness, readiness and metrics for operators and load balancers."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request, Response
from fastapi.responses import JSONResponse
from prometheus_client import CONTENT_TYPE_LATEST

from app.errors import PROBLEM_RESPONSE, problem_response
from app.routing import StrictQueryRoute, add_get_and_head

router = APIRouter(tags=["operations"], route_class=StrictQueryRoute)


async def healthz() -> dict[str, str]:
    """Always 200 while the process runs."""
    return {"status": "ok"}


add_get_and_head(
    router,
    "/healthz",
    healthz,
    name="healthz",
    summary="Liveness: the process answers",
)


async def readyz(request: Request) -> JSONResponse:
    """200 once warm-up is done and the local tiers answered a probe; the body lists each
    tier's breaker state and the local tiers' latest probe (``app.main.Readiness``: probed
    again in the background every few seconds; this answers at once with the latest). A
    Redis outage, or a local disk failing after start-up, shows here but keeps 200: taking
    replicas out of the load balancer for a cache that fails would turn a cache outage into
    a full outage."""
    state = request.app.state.readiness
    state.refresh()
    service = request.app.state.service
    tiers: dict[str, Any] = {
        name: service.store.breaker_state(name).value for name in service.store.tier_names
    }
    body = {
        "ready": state.ready,
        "warmup": state.warmup,
        "local_store": state.local_store,
        "tiers": tiers,
    }
    if state.ready:
        return JSONResponse(body)
    return problem_response(
        503,
        "NotReady",
        f"not ready: warm-up {state.warmup}, local store {state.local_store}",
        request=request,
        extra=body,
    )


add_get_and_head(
    router,
    "/readyz",
    readyz,
    name="readyz",
    summary="Readiness: kernels compiled and the local store works",
    responses={
        503: {
            "description": (
                "Not ready yet (warming up) or the local store is broken: a problem document "
                "with the readiness fields (ready, warmup, local_store, tiers) as members."
            ),
            **PROBLEM_RESPONSE,
        }
    },
)


async def metrics(request: Request) -> Response:
    """Requests and latency by route and status, generation time by stage, hits per tier,
    queue depth, overload rejections, tier errors."""
    return Response(request.app.state.metrics.render(), media_type=CONTENT_TYPE_LATEST)


add_get_and_head(
    router,
    "/metrics",
    metrics,
    name="metrics",
    summary="Prometheus metrics",
    response_class=Response,
)
