"""Conditional requests (``If-None-Match``) and content-coding negotiation (``Accept-Encoding``)."""

from __future__ import annotations

from worldgen.formats import compression


def _opaque(tag: str) -> str:
    tag = tag.strip()
    return tag[2:] if tag.startswith("W/") else tag


def none_match(header: str | None, etag: str) -> bool:
    """Whether ``If-None-Match`` matches ``etag`` (RFC 9110: weak comparison, ``*`` matches)."""
    if not header:
        return False
    if header.strip() == "*":
        return True
    ours = _opaque(etag)
    return any(_opaque(candidate) == ours for candidate in header.split(","))


def choose_encoding(header: str | None) -> str:
    """The content coding to send for an ``Accept-Encoding`` header.

    The highest-q coding this process can produce (ties: zstd, br, gzip), or ``identity`` when
    the client accepts none of them (or sent no header).
    """
    if not header:
        return compression.IDENTITY
    weights: dict[str, float] = {}
    for item in header.split(","):
        name, _, parameters = item.strip().partition(";")
        q = 1.0
        for parameter in parameters.split(";"):
            key, _, value = parameter.strip().partition("=")
            if key.strip() == "q":
                try:
                    q = float(value)
                except ValueError:
                    q = 0.0
        weights[name.strip().lower()] = q
    best = compression.IDENTITY
    best_q = 0.0
    for name in compression.available_encodings():
        q = weights.get(name, weights.get("*", 0.0))
        if q > best_q:
            best, best_q = name, q
    return best
