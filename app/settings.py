"""Service settings, read from ``WORLDGEN_*`` environment variables (pydantic-settings).

One ``Settings`` object is built at start and handed to ``create_app(settings)``; routes get it
through a dependency, never from a module global.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from app.world_settings import WorldSettings
from worldgen.service import usable_cores
from worldgen.store.disk import default_cache_dir

MAX_WORKERS = 64
"""Worker processes at most: each holds its own memory tier and warm-up; a bigger host is
better used by more replicas than by more processes behind one port."""


def default_workers() -> int:
    """One worker process per usable core (affinity and CPU quota), at most ``MAX_WORKERS``."""
    return min(usable_cores(), MAX_WORKERS)


class Settings(WorldSettings, BaseSettings):
    """Every knob of the service; each maps to ``WORLDGEN_<NAME>`` (e.g. ``WORLDGEN_PORT``)."""

    model_config = SettingsConfigDict(env_prefix="WORLDGEN_", extra="ignore", frozen=True)

    host: str = Field("127.0.0.1", description="Address to listen on.")
    port: int = Field(8000, ge=1, le=65535, description="TCP port to listen on.")
    workers: int = Field(
        default_factory=default_workers,
        ge=1,
        le=MAX_WORKERS,
        description="Server worker processes (default: the usable cores, after any cgroup CPU "
        f"quota, at most {MAX_WORKERS}). They share the disk cache; each has its own memory "
        "tier, so memory_cache_mb is taken once per worker.",
    )
    cache_dir: Path = Field(
        default_factory=default_cache_dir, description="Directory of the embedded disk cache."
    )
    memory_cache_mb: int = Field(
        256,
        ge=0,
        le=65536,
        description="Memory cache per worker process, MiB (0: off); the server holds up to "
        "workers times this.",
    )
    disk_cache_mb: int = Field(
        2048, ge=0, le=1048576, description="Disk cache bound, MiB (0: off)."
    )
    redis_url: SecretStr | None = Field(
        None,
        description="Shared Redis cache, e.g. redis://redis:6379/0; a secret, as it may hold a "
        "password (shown as ********; worldgen.store.urls.redact for messages).",
    )
    redis_key_prefix: str = Field("", description="Prefix of every Redis key.")
    redis_ttl_seconds: int | None = Field(None, ge=1, description="Expiry of Redis entries.")
    postgres_url: SecretStr | None = Field(
        None,
        description="Durable shared store read after Redis, e.g. "
        "postgresql://worldgen@db:5432/worldgen; a secret, as it may hold a password.",
    )
    fleet_lock: bool = Field(True, description="Lock generation fleet-wide through Redis.")
    generation_threads: int | None = Field(
        None,
        ge=1,
        le=256,
        description="Generation threads per process (default: the cores divided among workers).",
    )
    queue_limit: int | None = Field(
        None,
        ge=1,
        le=100_000,
        description="Pieces of work each lane (chunks; tiles, maps, textures and batches) "
        "admits at once before 503 (default: 32 per thread); each lane also bounds the "
        "measured milliseconds of what it admits.",
    )
    batch_max_chunks: int = Field(256, ge=1, le=4096, description="Most chunks in one batch.")
    batch_max_concurrent: int = Field(
        8,
        ge=1,
        le=1024,
        description="Batches one process streams at once (503 beyond). Each keeps two chunks "
        "per generation thread in flight, so 8 use at most half of the default queue.",
    )
    batch_send_timeout_seconds: float = Field(
        10.0,
        gt=0,
        le=3600,
        description="Seconds a batch frame may wait for the client to read it; past that the "
        "stream ends and frees its batch slot (a client that stopped reading).",
    )
    cors_origins: Annotated[list[str], NoDecode] = Field(
        default_factory=list, description="Origins allowed by CORS, comma-separated (empty: off)."
    )
    trusted_proxies: Annotated[list[str], NoDecode] = Field(
        default_factory=list,
        description="Addresses or networks (comma-separated, e.g. `172.30.0.10` or "
        "`10.0.0.0/8`) of the proxies in front of the server whose X-Forwarded-For and "
        "X-Forwarded-Proto headers are believed: a request from one of them counts as from "
        "the address it forwards (the rightmost not itself a trusted proxy), for the rate "
        "limit. Empty (the default): no proxy is trusted and the peer address counts, so no "
        "client can spell its own. `worldgen serve` hands this to uvicorn; another server "
        "must be configured so itself.",
    )
    log_level: Literal["critical", "error", "warning", "info", "debug"] = Field(
        "info", description="Log level."
    )
    warmup: bool = Field(True, description="Compile the kernels at start (readiness waits).")
    fast_path: bool = Field(
        True,
        description="Answer canonical chunk GETs before FastAPI (app.fastpath): the same "
        "responses at a fraction of the cost. Off: every request goes through the routes "
        "(to compare the two, or to rule the fast path out).",
    )
    public_url: str | None = Field(
        None,
        description="The service's public base URL (`https://worlds.example.com`, no trailing "
        "slash): where documents that must hold absolute URLs (TileJSON) point. Unset: they "
        "hold root-relative ones. Never taken from the Host header, which any client spells.",
        pattern=r"^https?://[A-Za-z0-9.-]+(:[0-9]{1,5})?(/[A-Za-z0-9._~%-]+)*$",
        max_length=512,
    )

    @field_validator("trusted_proxies", mode="before")
    @classmethod
    def _split_proxies(cls, value: object) -> object:
        if isinstance(value, str):
            return [proxy.strip() for proxy in value.split(",") if proxy.strip()]
        return value

    @field_validator("trusted_proxies")
    @classmethod
    def _check_proxies(cls, proxies: list[str]) -> list[str]:
        for proxy in proxies:
            try:
                ipaddress.ip_network(proxy, strict=False)
            except ValueError:
                raise ValueError(
                    f"{proxy[:60]!r} is neither an IP address nor a network (CIDR)"
                ) from None
        return proxies

    @field_validator("cors_origins", mode="before")
    @classmethod
    def _split_origins(cls, value: object) -> object:
        if isinstance(value, str):
            return [origin.strip() for origin in value.split(",") if origin.strip()]
        return value
