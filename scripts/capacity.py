"""The capacity model: docs/capacity.md, computed from the benchmarks' output files.

Run ``python scripts/capacity.py`` after the benchmarks have written their results::

    python bench/capacity.py --out bench/results/capacity.json   # generation, bytes, player
    python bench/edge.py --out bench/results/edge.json           # edge vs replica hits
    python bench/pregen.py --out bench/results/pregen.json       # local and Dask pregen

Every figure in the document is one of those measurements or arithmetic on them with the
named assumptions below; ``--check`` exits 1 if docs/capacity.md is not what the results give
(the test suite runs it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "bench" / "results"
DOCUMENT = REPO / "docs" / "capacity.md"

PLAYERS = (1_000, 100_000)
EDGE_HIT_RATIO = 0.9
"""Stated, not measured: the share of requests the edge answers. Chunks are immutable and
players near each other ask for the same ones, so a CDN keeps most; a world nobody has walked
yet starts at 0 and climbs as it is explored."""
CODING = "gzip"
"""What the load test's client accepts (httpx sends gzip, deflate); zstd and br are smaller."""
TARGET_UTILISATION = 0.7
"""Cores are sized to run at 70% busy: headroom for bursts (a player teleporting) and for one
replica failing."""
RESPONSE_HEADER_BYTES = 400
"""Stated, not measured: status line and headers of one response (ETag, Cache-Control, Vary,
X-Cache, Content-*), the whole of a 304."""
FRESH_WORLD_SHARE = 1.0
"""Share of a player's first sight of a chunk that is the world's first (a generation): 1.0 is
the upper bound of players who never share ground; pre-generating the play area makes it 0."""
MILLION = 1_000_000


def load(name: str) -> Any:
    return json.loads((RESULTS / f"{name}.json").read_text())


def player_rates(capacity: dict[str, Any]) -> dict[str, float]:
    """Requests/s of one walking player: new GLB and voxel chunks, revalidations, total."""
    rates = capacity["player"]["requests_per_s"]
    new_glb = rates.get("glb new", 0.0)
    new_voxels = rates.get("voxels new", 0.0)
    revalidations = rates.get("glb revalidations", 0.0) + rates.get("voxels revalidations", 0.0)
    return {
        "new_glb": new_glb,
        "new_voxels": new_voxels,
        "revalidations": revalidations,
        "total": new_glb + new_voxels + revalidations,
    }


def player_bytes_per_s(capacity: dict[str, Any]) -> float:
    """Bytes/s one player downloads: bodies of new chunks, headers of every response."""
    rates = player_rates(capacity)
    generation = capacity["generation"]
    bodies = float(
        rates["new_glb"] * generation[f"glb {CODING}"]["mean_body_bytes"]
        + rates["new_voxels"] * generation[f"voxels {CODING}"]["mean_body_bytes"]
    )
    return bodies + rates["total"] * RESPONSE_HEADER_BYTES


def cores(load_per_s: float, per_core_per_s: float) -> float:
    """Cores that serve ``load_per_s`` at the target utilisation."""
    return load_per_s / per_core_per_s / TARGET_UTILISATION


def plan(players: int, inputs: dict[str, Any]) -> dict[str, float]:
    """What ``players`` concurrent walking players need."""
    capacity, edge = inputs["capacity"], inputs["edge"]["median_requests_per_s"]
    generation = capacity["generation"]
    rates = player_rates(capacity)
    requests = players * rates["total"]
    generations_glb = players * rates["new_glb"] * FRESH_WORLD_SHARE
    generations_voxels = players * rates["new_voxels"] * FRESH_WORLD_SHARE
    generation_cores = (
        generations_glb / generation[f"glb {CODING}"]["chunks_per_s_per_core"]
        + generations_voxels / generation[f"voxels {CODING}"]["chunks_per_s_per_core"]
    ) / TARGET_UTILISATION
    view = view_chunks(capacity["player"]["radius"])
    working_set = players * view * generation[f"glb {CODING}"]["mean_envelope_bytes"]
    egress = players * player_bytes_per_s(capacity)
    return {
        "requests_per_s": requests,
        "edge_cores": cores(requests * EDGE_HIT_RATIO, edge["edge"]),
        "replica_cores": cores(requests * (1 - EDGE_HIT_RATIO), edge["replica"]),
        "generation_cores": generation_cores,
        "redis_working_set_bytes": working_set
        * capacity["redis_bytes_per_glb_chunk"]
        / generation[f"glb {CODING}"]["mean_envelope_bytes"],
        "egress_bits_per_s": egress * 8,
        "origin_bits_per_s": egress * (1 - EDGE_HIT_RATIO) * 8,
    }


def view_chunks(radius: int) -> int:
    """GLB chunks in one player's view: (2r+1)^2 columns of the load test's three rows."""
    return (2 * radius + 1) ** 2 * 3


def human_bytes(value: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("KB", 1e3)):
        if value >= size:
            return f"{value / size:.1f} {unit}"
    return f"{value:.0f} B"


def human_bits(value: float) -> str:
    for unit, size in (("Tbit/s", 1e12), ("Gbit/s", 1e9), ("Mbit/s", 1e6), ("kbit/s", 1e3)):
        if value >= size:
            return f"{value / size:.1f} {unit}"
    return f"{value:.0f} bit/s"


def render(inputs: dict[str, Any]) -> str:
    """docs/capacity.md from the results."""
    capacity, edge, pregen = inputs["capacity"], inputs["edge"], inputs["pregen"]
    generation = capacity["generation"]
    rates = player_rates(capacity)
    medians = edge["median_requests_per_s"]
    lines = [
        "# Capacity model",
        "",
        "Generated by `scripts/capacity.py` from `bench/results/*.json` (written by",
        "`bench/capacity.py`, `bench/edge.py` and `bench/pregen.py`); do not edit by hand. Every",
        "figure is a measurement on the development machine "
        f"({capacity['cores']} cores, shared with other work while measured) or arithmetic on",
        "measurements with the assumptions named under *Assumptions*.",
        "",
        "## Measured",
        "",
        "Generation on one core (one thread), by format and content coding, over "
        f"{capacity['sample_chunks']} distinct surface-row chunks (the project has no levels of "
        "detail: every chunk is full resolution):",
        "",
        "| format | coding | chunks/s per core | mean body | mean stored envelope |",
        "|---|---|---:|---:|---:|",
    ]
    for name, figures in generation.items():
        fmt, coding = name.split()
        lines.append(
            f"| {fmt} | {coding} | {figures['chunks_per_s_per_core']:.0f} | "
            f"{human_bytes(figures['mean_body_bytes'])} | "
            f"{human_bytes(figures['mean_envelope_bytes'])} |"
        )
    lines += [
        "",
        f"A walking player (`worldgen loadtest`'s walk, view radius {capacity['player']['radius']}"
        " columns, three rows):",
        "",
        "| requests/s | new GLB | new voxels | revalidations (304) | bytes/s |",
        "|---:|---:|---:|---:|---:|",
        f"| {rates['total']:.2f} | {rates['new_glb']:.2f} | {rates['new_voxels']:.2f} | "
        f"{rates['revalidations']:.2f} | {human_bytes(player_bytes_per_s(capacity))} |",
        "",
        f"Hits on loopback ({edge['connections']} connections, wrk): a replica's memory tier "
        f"{medians['replica']:.0f} requests/s, the nginx edge cache {medians['edge']:.0f} "
        f"requests/s ({medians['edge'] / medians['replica']:.1f}x).",
        "",
        "Stored bytes per GLB chunk (gzip body in its envelope): Redis "
        f"{capacity['redis_bytes_per_glb_chunk']:.0f} B of `used_memory` "
        f"({human_bytes(capacity['redis_bytes_per_glb_chunk'] * MILLION)} per million chunks),",
        f"PostgreSQL {capacity['postgres_bytes_per_glb_chunk']:.0f} B of table, TOAST and index "
        f"({human_bytes(capacity['postgres_bytes_per_glb_chunk'] * MILLION)} per million chunks).",
        "",
        "Pre-generation of "
        f"{pregen['chunks_per_run']} {pregen['format'].upper()} chunks into Redis (chunks/s):",
        "",
        "| run | chunks/s |",
        "|---|---:|",
    ]
    lines += [f"| {name} | {rate:.1f} |" for name, rate in pregen["chunks_per_s"].items()]
    lines += [
        "",
        "## What concurrent players need",
        "",
        f"Edge hit ratio {EDGE_HIT_RATIO:.0%} (stated), cores sized for "
        f"{TARGET_UTILISATION:.0%} utilisation, {CODING} bodies.",
        "",
        "| players | requests/s | edge cores | replica cores (hits) | generation cores "
        "(fresh world) | Redis working set | egress | origin egress |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for players in PLAYERS:
        need = plan(players, inputs)
        lines.append(
            f"| {players:,} | {need['requests_per_s']:,.0f} | {math.ceil(need['edge_cores'])} | "
            f"{math.ceil(need['replica_cores'])} | {math.ceil(need['generation_cores'])} | "
            f"{human_bytes(need['redis_working_set_bytes'])} | "
            f"{human_bits(need['egress_bits_per_s'])} | {human_bits(need['origin_bits_per_s'])} |"
        )
    lines += [
        "",
        "Generation cores are the upper bound of a world nobody has seen (every chunk a player "
        "sees",
        "first is generated): pre-generate the play area (`worldgen pregen --dask`) into Redis or",
        "PostgreSQL and they drop to what new ground costs. The Redis working set is every "
        "player's",
        "view held at once without any sharing: players near each other share chunks, so it is an",
        "upper bound too.",
        "",
        "## Assumptions",
        "",
        f"- Edge hit ratio {EDGE_HIT_RATIO:.0%}: stated, not measured (no production traffic yet).",
        f"- {RESPONSE_HEADER_BYTES} bytes of status line and headers per response: stated.",
        f"- Fresh-world share {FRESH_WORLD_SHARE:.0%}: the worst case.",
        f"- Cores at {TARGET_UTILISATION:.0%} utilisation.",
        "",
        "## Where the model is uncertain",
        "",
        "- The machine was shared while measuring (other builds and tests on the same 2 cores):",
        "  per-core rates are low and noisy; rerun the benchmarks on an idle host of the "
        "target kind.",
        "- Edge and replica rates come from one machine running the load generator too, on",
        "  loopback: a real edge is bound by TLS and the network, a replica by the same core "
        "it measured.",
        "- The walking player is the load test's random walk at a brisk run; teleports, flying and",
        "  larger view radii multiply the new-chunk rate (radius r costs about (2r+1)^2).",
        "- Chunk sizes are from the surface rows around one origin; mountains and caves are "
        "larger,",
        "  open ocean smaller.",
        "- Redis bytes are `used_memory` growth for about a thousand keys (allocator rounding "
        "included);",
        "  PostgreSQL bytes include TOAST and the primary-key index but not WAL or replicas.",
        "",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if the document is stale")
    args = parser.parse_args(argv)
    inputs = {name: load(name) for name in ("capacity", "edge", "pregen")}
    text = render(inputs)
    if args.check:
        if DOCUMENT.read_text() != text:
            sys.stderr.write(f"{DOCUMENT} is stale: run python scripts/capacity.py\n")
            return 1
        return 0
    DOCUMENT.write_text(text)
    print(f"wrote {DOCUMENT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
