"""The settings of custom worlds (``POST /v1/worlds``): a mixin of :class:`app.settings.Settings`.

Each field maps to ``WORLDGEN_<NAME>`` like every other setting (``WORLDGEN_API_KEYS``, ...).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, NoDecode

from worldgen.service.worlds import DEFAULT_MAX_WORLDS


class WorldSettings(BaseSettings):
    """Bounds on the one write a client can make: creating a world."""

    api_keys: Annotated[list[SecretStr], NoDecode] = Field(
        default_factory=list,
        description="API keys, comma-separated: when any is set, POST /v1/worlds needs "
        "`Authorization: Bearer <key>` with one of them (401 otherwise); reads stay open. "
        "Secrets: never shown or logged.",
    )
    worlds_max: int = Field(
        DEFAULT_MAX_WORLDS,
        ge=1,
        le=10_000_000,
        description="Custom world configs stored at most (fleet-wide with Redis, else per "
        "process); beyond it the least recently posted are evicted.",
    )
    worlds_posts_per_minute: float = Field(
        10.0,
        gt=0,
        le=60_000,
        description="POST /v1/worlds per client (API key, else address) and minute, on "
        "average, fleet-wide through Redis when there is one (else per process); 429 with "
        "Retry-After beyond. Wrong API keys count, refused bodies (413, 415, 422) do not.",
    )
    worlds_post_burst: int = Field(
        10, ge=1, le=10_000, description="POST /v1/worlds a client may make at once."
    )

    @field_validator("api_keys", mode="before")
    @classmethod
    def _split_keys(cls, value: object) -> object:
        if isinstance(value, str):
            return [key.strip() for key in value.split(",") if key.strip()]
        return value
