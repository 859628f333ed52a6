"""The capacity model: docs/capacity.md is what the committed benchmark results give, and the
model's arithmetic is the stated one."""

from __future__ import annotations

import math
from typing import Any

import pytest
from conftest import load_script


def synthetic() -> dict[str, Any]:
    """Round numbers whose consequences can be worked out by hand."""
    figures = {"chunks_per_s_per_core": 100.0, "mean_body_bytes": 1000.0}
    return {
        "capacity": {
            "cores": 2,
            "sample_chunks": 1,
            "generation": {
                f"{fmt} {coding}": {**figures, "mean_envelope_bytes": 1100.0}
                for fmt in ("glb", "voxels")
                for coding in ("identity", "gzip")
            },
            "player": {
                "radius": 1,
                "requests_per_s": {"glb new": 2.0, "voxels new": 1.0, "glb revalidations": 7.0},
            },
            "redis_bytes_per_glb_chunk": 2200.0,
            "postgres_bytes_per_glb_chunk": 1500.0,
        },
        "edge": {"connections": 1, "median_requests_per_s": {"edge": 7000.0, "replica": 700.0}},
        "pregen": {"chunks_per_run": 1, "format": "glb", "chunks_per_s": {"local": 1.0}},
    }


def test_the_document_is_what_the_committed_results_give() -> None:
    assert load_script("capacity").main(["--check"]) == 0


def test_the_model_is_the_stated_arithmetic() -> None:
    capacity = load_script("capacity")
    need = capacity.plan(1000, synthetic())
    utilisation = capacity.TARGET_UTILISATION
    hits = capacity.EDGE_HIT_RATIO
    assert need["requests_per_s"] == pytest.approx(10_000)  # 10 requests/s a player
    assert need["edge_cores"] == pytest.approx(10_000 * hits / 7000 / utilisation)
    assert need["replica_cores"] == pytest.approx(10_000 * (1 - hits) / 700 / utilisation)
    assert need["generation_cores"] == pytest.approx(3000 / 100 / utilisation)
    # a view of radius 1 is 3 x 3 columns of 3 rows; Redis keeps 2200 B for an 1100 B envelope
    assert need["redis_working_set_bytes"] == pytest.approx(1000 * 27 * 2200)
    per_player = 3 * 1000 + 10 * capacity.RESPONSE_HEADER_BYTES
    assert need["egress_bits_per_s"] == pytest.approx(1000 * per_player * 8)
    assert need["origin_bits_per_s"] == pytest.approx(need["egress_bits_per_s"] * (1 - hits))
    assert math.isclose(capacity.view_chunks(2), 75)
